"""Sweeps at scale (issue 6): many (scenario, scheme) tasks on dask.distributed, one Parquet table.

    tpc sweep SWEEP.toml --out DIR [--scheduler ADDRESS] [--workers N] [--retry-failed] [--rerun-stale]
    python -m tpc.sweep SWEEP.toml --out DIR ...            (the same, without the tpc CLI)

Sweep file (TOML)
-----------------
::

    [sweep]
    name = "monte-carlo-k4"                 # required; one line
    base = "../scenarios/seed-k4.toml"      # required; a scenario file, relative to this file
    schemes = ["pipeline", "full-horizon"]  # required; see SCHEMES
    draws = 100                             # optional, default 1; > 1 needs [draw]
    seed = 2024                             # optional, default 0 (integer >= 0)
    timeout_s = 900.0                       # optional, default 3600; per task, in its own process

    [grid]                                  # optional; the Cartesian product of these lists
    K = [2, 4]                              # number of UAV-BS pairs (needs [draw])
    p_max_w = [0.1, 1.0]                    # any scalar [scenario] field but name and
    slots = [161, 321]                      #   allow_slot_above_bound: slots, slot_s, d_min_m, ...

    [draw]                                  # optional: Monte-Carlo layouts instead of the base's
    bs_square_m = 800.0                     # required: BSs uniform in a square of this side (m),
    start_spacing_m = 30.0                  #   centred on the start grid; starts on a square grid
    # bs_center_m = [15.0, 15.0]            #   with this spacing (default 30 m) at altitude h_min

    [settings]                              # optional: tpc.model.settings.Settings(**table), over the
    sca_max_iter = 50                       #   base scenario file's own [settings], if it has one

Every field, its unit and rule: docs/scenario-and-sweep-files.md (a test keeps that page and this
parser in step). Every rule is checked at load, and a broken one is one :class:`SweepError` line naming the field
(``sweep.draws``, ``grid.p_max_w``, ``settings.sca_tol``, ...). Every scenario of the sweep is then
built with :class:`tpc.model.scenario.Scenario`, so each is validated before any task runs.

Layouts. Without ``[draw]`` every task uses the base scenario's starts and BSs (draw index 0,
``layout = "base"``). With ``[draw]``, draw ``d`` (0 <= d < draws) uses its own generator
``numpy.random.default_rng(numpy.random.SeedSequence([seed, d]))``: BS k is at
``centre + (u_k - 1/2) * bs_square_m`` with ``u_k`` uniform in [0, 1)^2 (z = 0), and UAV k starts at
``(k mod c, k div c) * start_spacing_m`` with c = ceil(sqrt(K)), at altitude h_min_m. The same draw
index gives the same layout at every grid point (paired comparisons across P_max, N, ...), and a
K-point's first BSs are drawn from the same stream for every K. The slot length follows the eq.
(6.2) bound of each grid point when the base scenario's ``slot_s`` is that bound (or omitted) and
the grid does not set ``slot_s``; otherwise the base's ``slot_s`` is kept.

Task ids. Each (scenario, scheme) task has the id :func:`task_id`: 16 hex digits of
:func:`tpc.core.durable.cache_key` over the sweep name, the scheme and the fields of the scenario and
of the settings that differ from their defaults (:func:`defining_fields`): stable across runs,
machines and grid re-orderings, and unchanged when a scenario field or a setting is added with a
default. Tables written before that rule are migrated by ``replication/migrate_task_ids.py``.

Schemes (:data:`SCHEMES`)
-------------------------
Every scheme of the one registry, :data:`tpc.schemes.registry.REGISTRY` (the same names ``tpc solve
--scheme`` takes; a record added there is a sweep scheme too, run through :func:`tpc.schemes.pipeline.solve`).

``pipeline``
    :func:`tpc.schemes.pipeline.solve`, fly-hover-fly.
``seed``
    the pipeline exactly as the seed report describes it (:data:`tpc.schemes.pipeline.SEED_EXACT`).
``joint``
    :func:`tpc.schemes.pipeline.solve` with the default scheme (:mod:`tpc.schemes.joint`): hover candidates judged
    end to end, per-slot power, refinement. Its own solve; set ``candidate_workers = 1`` in the
    sweep's [settings] so that each task uses one core (results do not depend on it).
``trajectory-only``, ``power-only``
    the ablations of :func:`tpc.schemes.pipeline.solve` (their own solve).
``full-horizon``
    :func:`tpc.schemes.pipeline.solve_full_horizon` from the pipeline's SCA start ``sol.start_q/start_p``
    (the seed's benchmark). Its wall time, solver time and iterations are those of the
    full-horizon SCA alone; the pipeline run that provides the start is not counted (it is in
    ``task_wall_time_s`` when it was computed in the task).
``initial``
    the layered initial trajectory at P_max, ``sol.initial_q/initial_p``, no optimisation. The
    layered path may violate the separation constraint; the row records the checker's verdict
    as it is (``status`` "ok" means the task ran, ``check_ok`` is the verdict). Times and
    iterations are those of the stages that produce it (hover, fewest_slots, init).
``orthogonal``
    round-robin TDMA along the PIPELINE'S OPTIMISED trajectory ``sol.q`` (its ``outcome`` is the
    pipeline's): in decision slot n
    (1..N) only UAV k = n mod K transmits, at P_max, the others are silent, so the active link
    has no interference and the whole band. This isolates the multiple-access choice from the
    trajectory; it is not a TDMA-optimised trajectory (a TDMA-aware trajectory would fly closer to
    each BS), so it lower-bounds optimised TDMA. Times and iterations are the pipeline's.
``ipopt``
    :func:`tpc.schemes.baselines.solve_ipopt` (CasADi; the extra ``baselines``, a sweep file listing it
    without the extra is refused) from the pipeline's SCA start; its own wall time; the row
    records the checker's verdict on IPOPT's point as it is, as for ``initial``.

The four pipeline-derived schemes (full-horizon, initial, orthogonal, ipopt) reuse the pipeline solution
of the same scenario, settings and ``tpc`` source code (:func:`source_hash`) from
``DIR/.pipeline-cache/<key>.npz`` when a worker has
written it (``pipeline`` tasks are submitted with a higher priority, so they usually run first);
otherwise they compute it and cache it. The column ``pipeline_source`` says which ("cache" or
"computed"). A pipeline that raised a deliberate ``TPCError`` is cached as that error, so its
derived tasks fail with the same message instead of solving it again. The cache is best-effort:
an unreadable or foreign entry is ignored, and every derived trajectory is checked anew.

Execution
---------
By default an embedded ``LocalCluster(n_workers=N (2), threads_per_worker=1, processes=True)``;
``--scheduler ADDRESS`` connects a ``Client(ADDRESS)`` to an existing cluster and leaves it as it
was (only the client is closed). The workers must import this same ``tpc``. Inside the worker,
each task runs in a process of its own, forked from the worker's warm process (one per worker
thread, started once with the task processes' environment; it has imported the solver, so a
task starts in milliseconds instead of the 0.2-0.4 s of a fresh interpreter; README, "Costs"),
and is killed when it exceeds ``timeout_s`` (counted from that process's start), so a hung
solver cannot block a worker; the row is then ``status = "timeout"``, ``error = "timeout after
X s"``. A crash or a hang ends that task's process only; the next task gets a new one. On Linux
the warm process dies with its worker and each task process with the warm process
(``PR_SET_PDEATHSIG``); elsewhere each task gets a fresh interpreter (``subprocess``). Any ``TPCError`` or unexpected
exception inside a task, a child that dies (signal, ``os._exit``) and a dask-level failure
(e.g. a killed worker) become ``status = "failed"`` rows with a one-line error; the sweep goes on.
Progress (done/total, failures, timeouts, ETA) is printed as tasks finish
(``distributed.as_completed``). A task whose client went away (the sweep was killed) still runs
on an external cluster until it finishes or times out; its result is simply not recorded.

Results
-------
``DIR/results.parquet``: one row per task (columns: :data:`COLUMNS`). Each finished task's row is
written at once as a one-row part file in ``DIR/.results-parts/`` (:func:`tpc.core.durable.write_atomic`:
a temporary file, fsync, ``os.replace``, fsync of the folder), so a sweep killed at any instant
loses no finished row and a row costs the same whatever the size of the table. The parts are
merged into ``results.parquet`` in one streamed atomic rewrite every 64 rows (no sooner than ten
times the last merge took), when the sweep ends or is interrupted, and when a folder with parts a
killed sweep left is opened; readers of ``results.parquet`` see the old or the new table, never a
torn one, and :func:`read_table` includes the parts not merged yet. Rerunning the
same command resumes: tasks whose id already has a row are skipped (``--retry-failed`` reruns the
failed and timed-out ones and replaces their rows, in place). A kept row computed with other
settings than the sweep runs today (an older default: an id leaves a setting at its default out,
so such a row keeps its id; a row older than a setting of
:data:`tpc.model.settings.FORMER_DEFAULTS` ran at its former value; :func:`tpc.sweep.driver.stale_settings`) is named in one note line,
and ``--rerun-stale`` re-solves it and replaces it. Rows of other sweeps in the same DIR are kept.
An existing table is checked when it is opened, before any task runs: a ``results.parquet`` this
package did not write (a column that is not one of :data:`COLUMNS`, a column of another type, no
``task_id`` or ``status``, a repeated task id, not a regular file) is refused (exit 2) and never
rewritten; a table of more than :data:`MAX_TABLE_ROWS` (1,000,000) rows is refused from its
footer; only the columns resuming needs (:data:`RESUME_COLUMNS`) are read back, streamed.
A lock (``flock`` on ``DIR/.lock``, released by the kernel even on SIGKILL) refuses a second
concurrent sweep on the same DIR.

Exit codes of :func:`run` (:mod:`tpc.core.exits`): 0 every task of the sweep has an "ok" row; 1 the
sweep completed but some rows are "failed" or "timeout" (they are in the table); 2 bad input
(sweep file, scenario, settings, output folder, --workers beyond 4 per core, a scheduler address
that is malformed, unreachable, silent for 10 s or not dask); 5 every row is "ok" but some are
degraded (``outcome`` column: a solver stage failed on the way); 70 an unexpected error; 130
interrupted (finished rows are kept).

Modules
-------
:mod:`tpc.sweep.spec`
    the sweep file: fields, validation, layouts, :class:`Sweep`, :class:`Task`, :func:`task_id`.
:mod:`tpc.sweep.tasks`
    one task in its process: the schemes (:func:`execute`) and the pipeline cache.
:mod:`tpc.sweep.isolation`
    the dask task :func:`run_task`: each task in a process of its own (forked from a warm process), killed at its timeout.
:mod:`tpc.sweep.table`
    the Parquet table (:class:`ResultTable`, :func:`read_table`, :data:`COLUMNS`).
:mod:`tpc.sweep.driver`
    the dask driver (:func:`run_sweep`): cluster, submission, progress, exit code.
:mod:`tpc.sweep.cli`
    ``tpc sweep`` and ``python -m tpc.sweep`` (:func:`add_parser`, :func:`run`, :func:`main`).
:mod:`tpc.sweep.report`
    ``tpc sweep-report DIR``: the per-scheme summary and the figures of a table (matplotlib and
    pandas; not imported by this package, so ``tpc`` starts without them).

More schemes (the tests' fault injection: ``tests/sweep_faults.py``) come from the modules named
by the environment variable ``TPC_SWEEP_SCHEME_MODULES`` (:data:`SCHEME_MODULES_ENV`), imported by
the client and by every task process: each has a dict ``SCHEMES`` of name -> function(spec) ->
result columns (docs/scenario-and-sweep-files.md, "Custom schemes", has a worked example).
"""

from tpc.sweep.cli import DESCRIPTION, EPILOG, add_parser, main, run
from tpc.sweep.driver import CONNECT_TIMEOUT_S, MAX_WORKERS_PER_CORE, max_workers, probe_scheduler, run_sweep, run_tasks
from tpc.sweep.isolation import child_main, run_isolated, run_task, set_pdeathsig, worker_probe
from tpc.sweep.spec import (DEFAULT_START_SPACING_M, DEFAULT_TIMEOUT_S, DERIVED_SCHEMES, DRAW_FIELDS, GRID_FIELDS,
                            MAX_DRAWS, MAX_TASKS, SCHEME_MODULES_ENV, SCHEMES, SWEEP_FIELDS, SWEEP_TABLES, Sweep,
                            SweepError, Task, defining_fields, draw_layout, extra_schemes, load_sweep, one_line,
                            start_grid_m, task_id)
from tpc.sweep.table import (COLUMN_NAMES, COLUMNS, LOCK_FILE, MAX_TABLE_ROWS, PARTS_DIR, RESULTS_FILE,
                             RESUME_COLUMNS, ResultTable, check_schema, read_table)
from tpc.sweep.tasks import (CACHE_DIR, PipelinePrerequisiteError, PipelineRecord, error_line, execute,
                             pipeline_cache_key, source_hash, tdma_power)
from tpc.model.settings import Settings  # the type of Sweep.settings, re-exported as before

__all__ = ["CACHE_DIR", "COLUMNS", "COLUMN_NAMES", "CONNECT_TIMEOUT_S", "DEFAULT_START_SPACING_M", "DEFAULT_TIMEOUT_S",
           "DERIVED_SCHEMES", "DESCRIPTION", "DRAW_FIELDS", "EPILOG", "GRID_FIELDS", "LOCK_FILE", "MAX_DRAWS",
           "MAX_TABLE_ROWS", "MAX_TASKS", "MAX_WORKERS_PER_CORE", "PARTS_DIR", "PipelinePrerequisiteError",
           "RESUME_COLUMNS", "check_schema", "PipelineRecord", "RESULTS_FILE",
           "ResultTable", "SCHEMES", "SCHEME_MODULES_ENV", "SWEEP_FIELDS", "SWEEP_TABLES", "Settings", "Sweep",
           "SweepError", "Task", "add_parser", "child_main", "defining_fields", "draw_layout", "error_line",
           "execute", "extra_schemes", "load_sweep", "main", "max_workers", "one_line", "pipeline_cache_key",
           "probe_scheduler", "read_table", "run", "run_isolated", "run_sweep", "run_task", "run_tasks",
           "set_pdeathsig", "source_hash", "start_grid_m", "task_id", "tdma_power", "worker_probe"]
