"""`python -m replication.costs`: what two conveniences cost, measured for README's "Costs" block.

1. ``tpc solve --record``: the cookbook's layout (README, "Solve your own layout") solved by the
   command line as a user runs it: ``--quiet``, ``--quiet --record FILE.rrd``, and without
   ``--quiet`` (progress printed: an observer, but no recording), ``TPC_COST_RUNS`` times each (at
   least 3, default 3), interleaved so that a change of machine load touches all alike; wall time
   of the whole command, and its CPU time (user + system, children's rusage). The Rerun SDK's
   import time is measured alone in a fresh interpreter.
2. A sweep task's own process (:func:`tpc.sweep.run_isolated`): a task that does nothing (scheme
   ``_cost-noop`` of this module, loaded as a sweep plug-in) measures the start-up alone;
   ``_cost-imports`` also imports what a solving task imports (:mod:`tpc.schemes.pipeline`: CVXPY,
   Clarabel) before it solves anything. Both ways: forked from the worker's warm process (the
   default since issue 27, item 7: ``warm_noop_s``, ``warm_imports_s``; the warm process's own
   start, paid once per worker, ``warm_start_s``) and in a fresh interpreter per task
   (``warm=False``, as before: ``noop_s``, ``imports_s``). dask's own scheduling is not included.

Writes ``replication/costs.json`` and the block between the ``costs`` markers of README.md
(:func:`render`; ``--render`` renders the block again from the costs.json there is); ``tests/test_docs.py`` checks that the block is the rendering of that file, so
no number in it is typed by hand. The times depend on the machine and its load (the block names
both). This module's top level imports only the standard library: the task processes import it
as a plug-in (``SCHEMES``).
"""

from __future__ import annotations

import json
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
COPY = REPO / "replication" / "costs.json"
BEGIN = "<!-- BEGIN costs: written by `python -m replication.costs` from replication/costs.json; do not edit -->"
END = "<!-- END costs -->"
MODULE = "replication.costs"


def _noop(spec: dict[str, Any]) -> dict[str, Any]:
    return {}


def _imports(spec: dict[str, Any]) -> dict[str, Any]:
    import tpc.schemes.pipeline  # noqa: F401  (what every solving task imports first)

    return {}


#: Sweep plug-in schemes (docs/scenario-and-sweep-files.md, "Custom schemes").
SCHEMES = {"_cost-noop": _noop, "_cost-imports": _imports}


def n_runs() -> int:
    return max(3, int(os.environ.get("TPC_COST_RUNS", "3")))


def cookbook_layout() -> str:
    """The TOML of README's cookbook layout (the first file a new user solves)."""
    cookbook = README.read_text().split("\n## Cookbook\n", 1)[1].split("\n## ", 1)[0]
    (layout,) = re.findall(r"```toml\n(.*?)```", cookbook, re.S)
    return layout


def _child_cpu_s() -> float:
    import resource

    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def _solve(scen: Path, out: Path, record: Path | None, quiet: bool = True) -> tuple[float, float]:
    import subprocess

    argv = [sys.executable, "-m", "tpc", "solve", str(scen), "--out", str(out), "--overwrite"] + (["--quiet"] * quiet)
    if record is not None:
        argv += ["--record", str(record), "--overwrite-record"]
    cpu0, t0 = _child_cpu_s(), time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=1800, cwd=REPO)
    wall, cpu = time.perf_counter() - t0, _child_cpu_s() - cpu0
    if proc.returncode != 0:
        raise RuntimeError(f"tpc solve exited {proc.returncode}: {proc.stderr[-500:]}")
    return wall, cpu


def measure_record(runs: int, folder: Path) -> dict[str, Any]:
    scen = folder / "my-layout.toml"
    scen.write_text(cookbook_layout())
    variants = (("plain", None, True), ("record", folder / "run.rrd", True), ("progress", None, False))
    out: dict[str, Any] = {name: {"wall_s": [], "cpu_s": []} for name, _, _ in variants}
    rrd = folder / "run.rrd"
    _solve(scen, folder / "warm", None)  # first run: Python's bytecode caches, the file cache
    for _ in range(runs):
        for variant, record, quiet in variants:
            wall, cpu = _solve(scen, folder / variant, record, quiet)
            out[variant]["wall_s"].append(wall)
            out[variant]["cpu_s"].append(cpu)
    out["rrd_bytes"] = rrd.stat().st_size
    return out


def measure_task_start(runs: int) -> dict[str, Any]:
    from tpc.model.scenario import load_scenario
    from tpc.model.settings import Settings
    from tpc.sweep import SCHEME_MODULES_ENV, run_isolated
    from tpc.sweep.isolation import WarmServer

    os.environ[SCHEME_MODULES_ENV] = MODULE
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))
    spec = {"task_id": "cost", "scenario": load_scenario(REPO / "replication" / "scenarios" / "seed-k4.toml").to_dict(),
            "settings": Settings().to_dict(), "timeout_s": 300.0, "cache_dir": None, "objective": "sum"}
    out: dict[str, list[float]] = {"noop_s": [], "imports_s": [], "warm_noop_s": [], "warm_imports_s": [],
                                    "warm_start_s": []}
    for warm in (False, True):
        run_isolated({**spec, "scheme": "_cost-noop"}, 300.0, warm=warm)  # warm-up (and the warm process)
    for _ in range(runs):
        for key, scheme, warm in (("noop_s", "_cost-noop", False), ("imports_s", "_cost-imports", False),
                                  ("warm_noop_s", "_cost-noop", True), ("warm_imports_s", "_cost-imports", True)):
            t0 = time.perf_counter()  # the task's process from its start: interpreter and imports included
            row = run_isolated({**spec, "scheme": scheme}, 300.0, warm=warm)
            wall = time.perf_counter() - t0
            if row.get("status") != "ok":
                raise RuntimeError(f"task {scheme}: {row.get('error')}")
            out[key].append(wall)
    for _ in range(min(runs, 3)):
        t0 = time.perf_counter()  # a worker's warm process, from its start to ready (its imports)
        server = WarmServer()
        out["warm_start_s"].append(time.perf_counter() - t0)
        server.close()
        if server.error is not None:
            raise RuntimeError(f"the warm process could not be used: {server.error}")
    return out


def measure_rerun_import(runs: int) -> list[float]:
    """Seconds a fresh interpreter takes to import the Rerun SDK (what ``--record`` adds first)."""
    import subprocess

    code = "import time; t = time.perf_counter(); import rerun, rerun.blueprint; print(time.perf_counter() - t)"
    return [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                 timeout=300).stdout) for _ in range(runs)]


def measure() -> dict[str, Any]:
    from tpc.io.result_folder import git_commit

    runs = n_runs()
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="tpc-costs-") as tmp:
        record = measure_record(runs, Path(tmp))
    task = measure_task_start(max(5, runs))
    record["rerun_import_s"] = measure_rerun_import(runs)
    return {"commit": git_commit(), "date_utc": time.strftime("%Y-%m-%d", time.gmtime()), "runs": runs,
            "cpu_count": os.cpu_count(), "load_average_before": [round(v, 2) for v in load0],
            "load_average_after": [round(v, 2) for v in os.getloadavg()],
            "total_s": time.perf_counter() - t0, "record": record, "task_start": task}


def _med(values: list[float]) -> float:
    return statistics.median(values)


def _span(values: list[float]) -> str:
    return f"{min(values):.1f}-{max(values):.1f}"


def render(data: dict[str, Any]) -> list[str]:
    """The README block (markers included) for the measurements ``data`` (costs.json)."""
    from tpc.viz.recording import BUFFER_BYTES

    rec, task = data["record"], data["task_start"]
    plain_w, rec_w = _med(rec["plain"]["wall_s"]), _med(rec["record"]["wall_s"])
    plain_c, rec_c = _med(rec["plain"]["cpu_s"]), _med(rec["record"]["cpu_s"])
    noop, imports = _med(task["noop_s"]), _med(task["imports_s"])
    warm_noop, warm_imports = _med(task["warm_noop_s"]), _med(task["warm_imports_s"])
    commit = (data.get("commit") or "unknown")[:12]
    return [
        BEGIN,
        f"Measured {data['date_utc']} at commit `{commit}` on {data['cpu_count']} shared cores (load average "
        f"{data['load_average_before'][0]:g} before, {data['load_average_after'][0]:g} after), medians of "
        f"{data['runs']} interleaved runs (range in brackets):",
        "",
        f"- `tpc solve` of the cookbook's layout takes {plain_w:.1f} s ({_span(rec['plain']['wall_s'])}) and "
        f"{plain_c:.1f} s of CPU; with `--record` {rec_w:.1f} s ({_span(rec['record']['wall_s'])}), "
        f"{rec_w / plain_w:.2f} times as long, and {rec_c:.1f} s of CPU; the recording is "
        f"{rec['rrd_bytes'] / 2**20:.1f} MiB. Importing the Rerun SDK takes {_med(rec['rerun_import_s']):.1f} s "
        f"of that. The recorder holds the iterates in memory and writes them when the solve ends, one "
        f"`send_columns` batch per entity (up to {BUFFER_BYTES / 2**20:.0f} MiB held; more is written as it "
        f"comes), and imports "
        f"Rerun only then, so the joint scheme's candidate workers still start by a fork. (With Rerun "
        f"already loaded, e.g. by your own script, they start from a fork server instead, because forking "
        f"next to Rerun's threads can hang: `tpc/run/pool.py`, `start_method`.) Without `--quiet` "
        f"(progress printed) the same solve takes {_med(rec['progress']['wall_s']):.1f} s "
        f"({_span(rec['progress']['wall_s'])}).",
        f"- a sweep task runs in a process of its own (for its timeout and isolation), forked from its "
        f"worker's warm process, which imported the solver once ({_med(task['warm_start_s']):.1f} s per worker, "
        f"while an embedded cluster starts): {warm_noop:.3f} s from its start to a task that does nothing "
        f"({min(task['warm_noop_s']):.3f}-{max(task['warm_noop_s']):.3f} s over {len(task['warm_noop_s'])} "
        f"tasks), {warm_imports:.3f} s to one that imports the solver, as every solving task does first. "
        f"A fresh interpreter per task (`run_isolated(..., warm=False)`, how every task started before) takes "
        f"{noop:.2f} s ({_span(task['noop_s'])} s) and {imports:.2f} s ({_span(task['imports_s'])} s), "
        f"{imports / warm_imports:.0f} times as long. dask's scheduling comes on top (the table's "
        f"`task_wall_time_s` starts in the task's process).",
        END,
    ]


def block_of(readme: str) -> list[str] | None:
    """The costs block of ``readme`` as lines (markers included), or None."""
    if BEGIN not in readme or END not in readme:
        return None
    a, b = readme.index(BEGIN), readme.index(END) + len(END)
    return readme[a:b].split("\n")


def write_readme(data: dict[str, Any]) -> None:
    text = README.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"costs: README.md has no block between\n  {BEGIN}\n  {END}")
    a, b = text.index(BEGIN), text.index(END) + len(END)
    README.write_text(text[:a] + "\n".join(render(data)) + text[b:])


def main(argv: list[str] | None = None) -> int:
    """Measure, write costs.json and README's block; ``--render``: only render the block again from
    the costs.json there is (after a change of wording)."""
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--render"]:
        data = json.loads(COPY.read_text())
    else:
        data = measure()
        COPY.write_text(json.dumps(data, indent=2) + "\n")
    write_readme(data)
    print("\n".join(render(data)[1:-1]))
    done = ("rendered README.md's block again" if argv == ["--render"]
            else f"wrote {COPY.relative_to(REPO)} and README.md's block")
    print(f"costs: {done} (measured in {data['total_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
