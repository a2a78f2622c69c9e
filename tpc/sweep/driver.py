"""The dask driver: connect to (or start) a cluster, submit the tasks, record each row as it ends.

:func:`run_sweep` runs (or resumes) one sweep file into an output folder and returns the exit
code; :func:`run_tasks` submits the tasks still to do and writes their rows as they finish;
:func:`probe_scheduler` checks an address is a dask scheduler before distributed waits on it.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from tpc.run import schedulers
from tpc.core.exits import DEGRADED, OK, VIOLATION, safe_text
from tpc.sweep.isolation import run_task, worker_probe
from tpc.sweep.spec import DERIVED_SCHEMES, Sweep, SweepError, Task, load_sweep, one_line
from tpc.sweep.table import COLUMN_NAMES, RESULTS_FILE, ResultTable
from tpc.sweep.tasks import CACHE_DIR, error_line, source_hash

def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _spec(task: Task, sweep: Sweep, cache_dir: Path, sweep_source: str) -> dict[str, Any]:
    return {"task_id": task.task_id, "scheme": task.scheme, "objective": task.objective, "scenario": task.scenario,
            "settings": sweep.settings.to_dict(), "timeout_s": sweep.timeout_s,
            "cache_dir": str(cache_dir.resolve()), "source_hash": sweep_source}


def _row(task: Task, result: dict[str, Any], commit: str | None) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(COLUMN_NAMES)
    row.update(task_id=task.task_id, scheme=task.scheme, objective=task.objective, **task.meta, finished_at=_now(),
               git_commit=commit)
    row.update({k: v for k, v in result.items() if k in row})
    if row.get("status") not in ("ok", "failed", "timeout"):
        row["status"] = "failed"
    if row["status"] == "ok":
        row["error"] = None
    return row


def stale_settings(settings_json: str | None, current: dict[str, Any], K: int | None = None,
                   objective: str | None = None, scheme: str | None = None) -> list[str]:
    """The settings a row was computed with (its ``settings_json``) that differ from ``current``
    (the sweep's settings today, as JSON values): setting names, sorted. Only the settings that
    choose a result count (:func:`tpc.model.settings.result_fields`), and only those both know:
    a setting the row predates is left out, as task ids leave it out, unless it is one of
    :data:`tpc.model.settings.FORMER_DEFAULTS` and acts on the row (its ``objective`` one of the
    setting's, its ``scheme`` one that runs the objective stage; both given): then the row ran at
    the setting's former value. With the row's ``K``,
    ``hover_candidates`` is compared as scheme joint resolves it for K (0 is auto:
    :func:`tpc.model.settings.hover_candidates_for`); every other value as written. A task id omits every setting at its default, so a row computed under an older
    default keeps its id; this is how a resumed sweep tells such rows apart."""
    from tpc.model.settings import result_fields

    if not settings_json:
        return []
    try:
        old = json.loads(settings_json)
    except ValueError:
        return []
    if not isinstance(old, dict):
        return []
    old = {**_former(old, objective, scheme), **old}
    now = _as_run(result_fields(current), K)
    old = _as_run(result_fields(old), K)
    return sorted(k for k, v in old.items() if k in now and now[k] != v)


def _former(old: dict[str, Any], objective: str | None, scheme: str | None) -> dict[str, Any]:
    """The former values (:data:`tpc.model.settings.FORMER_DEFAULTS`) of the settings a row's
    ``old`` settings predate and that act on its objective under its scheme."""
    from tpc.model.settings import FORMER_DEFAULTS
    from tpc.schemes import registry

    if objective is None or scheme is None or scheme not in registry.REGISTRY or registry.get(scheme).own_objective:
        return {}
    return {k: v for k, (v, objectives) in FORMER_DEFAULTS.items() if k not in old and objective in objectives}


def _as_run(values: dict[str, Any], K: int | None) -> dict[str, Any]:
    """``values`` with ``hover_candidates`` resolved for ``K`` UAVs (unchanged without K)."""
    from types import SimpleNamespace

    from tpc.model.settings import hover_candidates_for

    hc, pm = values.get("hover_candidates"), values.get("parallel_min_k")
    if K is None or not isinstance(hc, int) or not isinstance(pm, int):
        return values
    return {**values, "hover_candidates": hover_candidates_for(SimpleNamespace(hover_candidates=hc, parallel_min_k=pm), K)}


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


#: Seconds to reach a scheduler and hear its handshake before the sweep gives up.
CONNECT_TIMEOUT_S = 10.0
#: --workers is capped at this many per CPU core (each worker also runs one task process).
MAX_WORKERS_PER_CORE = 4


def max_workers() -> int:
    """The largest --workers accepted on this machine."""
    return MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)


def probe_scheduler(address: str, timeout_s: float | None = None) -> None:
    """:func:`tpc.run.schedulers.probe_scheduler` for the ``--scheduler`` option: a :class:`SweepError`
    (one line) if ``address`` is malformed, unreachable, silent or not a dask scheduler."""
    try:
        schedulers.probe_scheduler(address, CONNECT_TIMEOUT_S if timeout_s is None else timeout_s)
    except schedulers.SchedulerError as exc:
        raise SweepError(str(exc)) from None

def _connect(scheduler: str | None, workers: int, say=None):
    """(client, cluster or None, description)."""
    import distributed

    if scheduler:
        if say is not None:
            say(f"connecting to the scheduler at {scheduler} (timeout {CONNECT_TIMEOUT_S:g} s) ...")
        probe_scheduler(scheduler)
        try:
            client = distributed.Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S:g}s")
        except (OSError, TimeoutError, ValueError, TypeError, MemoryError) as exc:
            raise SweepError(f"scheduler '{scheduler}': cannot connect ({one_line(str(exc))})") from None
        return client, None, f"the cluster at {scheduler}"
    # preload: each worker process dies with this driver, even on SIGKILL (tpc.sweep.preload);
    # its task processes die with it in turn (_set_pdeathsig)
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, preload=["tpc.sweep.preload"])
    client = distributed.Client(cluster)
    return client, cluster, f"an embedded LocalCluster ({workers} workers x 1 thread)"


def run_sweep(sweep_path: str | Path, out_dir: str | Path, *, scheduler: str | None = None, workers: int = 2,
              retry_failed: bool = False, rerun_stale: bool = False, stream=None) -> int:
    """Run (or resume) a sweep; returns the exit code (see the module docstring). A kept row
    computed with other settings than the sweep runs today (:func:`stale_settings`, e.g. an older
    default) is named in one note line; ``rerun_stale`` re-solves those rows and replaces them."""
    from tpc.io.result_folder import git_commit

    stream = stream or sys.stdout

    def say(text: str) -> None:
        print(safe_text(text), file=stream, flush=True)

    if not 1 <= workers <= max_workers():
        raise SweepError(f"option '--workers' = {workers}: must lie in [1, {max_workers()}] "
                         f"({MAX_WORKERS_PER_CORE} per CPU core on this machine)")
    sweep = load_sweep(sweep_path)
    tasks = sweep.tasks()
    current = json.loads(json.dumps(sweep.settings.to_dict()))
    with ResultTable(out_dir) as table:
        differ: dict[tuple, list[str]] = {}  # (settings_json, K) -> the settings it differs in
        stale = set()
        for t in tasks:
            row = table.row(t.task_id)
            if row is not None:
                key = (row["settings_json"], t.meta.get("K"), t.objective, t.scheme)
                if key not in differ:
                    differ[key] = stale_settings(key[0], current, *key[1:])
                if differ[key]:
                    stale.add(t.task_id)
        todo = [t for t in tasks if table.row(t.task_id) is None
                or (retry_failed and table.row(t.task_id)["status"] != "ok")
                or (rerun_stale and t.task_id in stale)]
        skipped = len(tasks) - len(todo)
        say(f"sweep '{sweep.name}': {len(tasks)} tasks ({len(sweep.scenarios)} scenarios x "
            f"{len(sweep.schemes)} schemes), {skipped} already in {table.path}, {len(todo)} to run")
        if stale:
            names = sorted({n for names in differ.values() for n in names})
            say(f"note: {len(stale)} of the rows were computed with other settings than this sweep runs today "
                f"({', '.join(names)}; an older default?): "
                + ("rerunning them (--rerun-stale)" if rerun_stale else "kept; --rerun-stale re-solves them"))
        if todo:
            run_tasks(sweep, todo, table, scheduler, workers, len(tasks), skipped, git_commit(), say)
        statuses = [table.row(t.task_id)["status"] for t in tasks]
        degraded = sum(1 for t in tasks if table.row(t.task_id).get("outcome") == "degraded")
    n_ok, n_fail, n_to = statuses.count("ok"), statuses.count("failed"), statuses.count("timeout")
    say(f"sweep '{sweep.name}': {len(tasks)}/{len(tasks)} rows in {Path(out_dir) / RESULTS_FILE}: "
        f"{n_ok} ok, {n_fail} failed, {n_to} timeout" + (f", {degraded} degraded (a solver stage failed)" if degraded else ""))
    if n_ok != len(tasks):
        return VIOLATION
    return DEGRADED if degraded else OK


def run_tasks(sweep: Sweep, todo: list[Task], table: ResultTable, scheduler: str | None, workers: int,
              total: int, skipped: int, commit: str | None, say) -> None:
    """Submit ``todo`` to the cluster (``scheduler``, or an embedded LocalCluster of ``workers``)
    and write each task's row into ``table`` as it finishes, with a progress line through
    ``say``; ``total`` and ``skipped`` count the sweep's tasks and those already in the table."""
    import distributed

    client, cluster, where = _connect(scheduler, workers, say)
    try:
        try:
            probes = client.run(worker_probe)
        except Exception as exc:  # noqa: BLE001
            raise SweepError(f"workers of {where} cannot run tpc.sweep ({one_line(exc)})") from None
        if not probes:
            client.wait_for_workers(1, timeout=60)
            probes = client.run(worker_probe)
        say(f"running on {where}: {len(probes)} worker(s)")
        cache_dir = table.dir / CACHE_DIR
        code = source_hash()
        by_key: dict[str, Task] = {}
        futures = []
        # The pipeline tasks first (submission order and priority), the schemes derived from the
        # pipeline's solution last, so that these usually find it in the cache.
        rank = {"pipeline": 0, **{s: 2 for s in DERIVED_SCHEMES}}
        for task in sorted(todo, key=lambda t: rank.get(t.scheme, 1)):
            key = f"tpc-sweep-{task.scheme}-{task.task_id}"
            fut = client.submit(run_task, _spec(task, sweep, cache_dir, code), key=key, pure=False,
                                priority=2 - rank.get(task.scheme, 1))
            by_key[fut.key] = task
            futures.append(fut)
        t0 = time.perf_counter()
        done, counts = 0, {"failed": 0, "timeout": 0}
        for fut in distributed.as_completed(futures):
            task = by_key[fut.key]
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: still a row
                result = {"status": "failed", "error": f"dask: {error_line(exc)}"}
            fut.release()
            row = _row(task, result, commit)
            table.put(row)
            done += 1
            if row["status"] in counts:
                counts[row["status"]] += 1
            elapsed = time.perf_counter() - t0
            eta = elapsed / done * (len(todo) - done)
            if row["status"] == "ok" and row["sbar_bps_hz"] is None:
                what = "no numbers (test scheme)"
            elif row["status"] == "ok":
                what = (f"S-bar {row['sbar_bps_hz']:.4f} bit/s/Hz, checker "
                        f"{'ok' if row['check_ok'] else 'VIOLATED'}, {row['wall_time_s']:.1f} s"
                        + (", DEGRADED (a solver stage failed)" if row.get("outcome") == "degraded" else ""))
            else:
                what = row["error"]
            say(f"[{skipped + done}/{total}] {row['status']:<7} {task.label()}: {what} | "
                f"{counts['failed']} failed, {counts['timeout']} timeout | elapsed {_duration(elapsed)}, "
                f"ETA {_duration(eta)}")
    except BaseException:
        if cluster is not None:  # interrupted: the embedded cluster's shutdown says nothing
            _quiet(client)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _silence_distributed() -> None:
    import logging

    logging.getLogger("distributed").setLevel(logging.CRITICAL)


def _quiet(client) -> None:
    """Silence dask's own logs in this process and the embedded cluster's workers before an
    interrupted sweep shuts it down (cancelled tasks and closed connections are dask's noise
    then, not the sweep's news: the sweep says "interrupted" in one line)."""
    _silence_distributed()
    try:
        client.run(_silence_distributed)
    except Exception:  # noqa: BLE001 - best effort: the workers may be going already
        pass


__all__ = ["CONNECT_TIMEOUT_S", "MAX_WORKERS_PER_CORE", "max_workers", "probe_scheduler", "run_sweep", "run_tasks",
           "stale_settings"]
