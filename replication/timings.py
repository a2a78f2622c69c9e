"""`make timings`: wall times of the seed-k4 solves, which depend on the machine and its load, so
they are kept out of REPLICATION.md and written only by this explicit target.

Each timed solve runs ``TPC_TIMING_RUNS`` times (at least 3, default 3), interleaved round by
round so that a change of machine load touches every solve alike; every run is solved afresh (no
cache). The numbers are the median and the range. Claim 10 ("fly-hover-fly is computationally
more efficient than the benchmark") is decided here for both schemes, by the rule in
:func:`verdict`. Writes ``results/timings.json``, a copy in ``replication/timings.json`` and
``TIMINGS.md`` (from ``replication/TIMINGS.md.in``); ``tests/test_replication_doc.py`` checks that
TIMINGS.md is the rendering of that copy, and that it was measured on the solver code of the
checkout (the solver-source hash :func:`tpc.io.result_folder.solver_source_hash` recorded in timings.json).

The benchmark is timed twice, as the schemes are: with the package's accelerations (extrapolated
expansion points and the tail power polish, :data:`replication.run_seed.SETTINGS`) and bare
(:data:`replication.run_seed.BARE`, from the bare pipeline's own start), so that claim 10 compares
bare against bare and accelerated against accelerated (:data:`PAIRS`).
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any, Callable

from replication.common import REPO, RESULTS, seed_scenario
from replication.run_seed import BARE, SETTINGS
from tpc.schemes.pipeline import solve, solve_full_horizon
from tpc.io.result_folder import git_commit, solver_source_hash, versions
from tpc.core.durable import jsonable

TEMPLATE = REPO / "replication" / "TIMINGS.md.in"
COPY = REPO / "replication" / "timings.json"
OUTPUT = REPO / "TIMINGS.md"
#: Stages of the pipeline that produce the benchmark's start (it cannot run without one).
START_STAGES = ("hover", "fewest_slots", "init")
#: Claim 10's comparisons: (scheme case, benchmark case, label, what both sides run with). Each
#: side times from the scenario; bare against bare and accelerated against accelerated.
PAIRS = (
    ("pipeline-bare", "full-horizon-bare-from-scenario", "the seed's method, bare", "bare against bare"),
    ("pipeline", "full-horizon-from-scenario", "the seed's method", "accelerated against accelerated"),
    ("joint", "full-horizon-from-scenario", "the default scheme", "accelerated against accelerated"),
)


#: The fewest runs of each timed solve (``TPC_TIMING_RUNS`` may ask for more, never fewer).
MIN_RUNS = 3


def n_runs() -> int:
    return max(MIN_RUNS, int(os.environ.get("TPC_TIMING_RUNS", str(MIN_RUNS))))


def _machine() -> dict[str, Any]:
    info: dict[str, Any] = {"platform": platform.platform(), "python": platform.python_version(),
                            "cpu_count": os.cpu_count(), "processor": platform.processor() or None}
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                info["processor"] = line.split(":", 1)[1].strip()
                break
        for line in open("/proc/meminfo"):
            if line.startswith("MemTotal"):
                info["memory_gib"] = int(line.split()[1]) / 2**20
                break
    except OSError:
        pass
    return info


def _timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def one_round() -> dict[str, dict[str, float]]:
    """Every timed solve once: wall seconds from the call to the checked answer, and S-bar."""
    sc = seed_scenario()
    pipe, t_pipe = _timed(lambda: solve(sc, SETTINGS, scheme="pipeline"))
    start_s = sum(pipe.stages[s].wall_time_s for s in START_STAGES if s in pipe.stages)
    bench, t_bench = _timed(lambda: solve_full_horizon(sc, pipe.start_q, pipe.start_p, SETTINGS))
    joint, t_joint = _timed(lambda: solve(sc, SETTINGS, scheme="joint"))
    bare, t_bare = _timed(lambda: solve(sc, BARE, scheme="pipeline"))
    bare_start_s = sum(bare.stages[s].wall_time_s for s in START_STAGES if s in bare.stages)
    bare_bench, t_bare_bench = _timed(lambda: solve_full_horizon(sc, bare.start_q, bare.start_p, BARE))
    return {
        "pipeline": {"wall_s": t_pipe, "sbar": pipe.average_sum_rate_bps_hz},
        "full-horizon": {"wall_s": t_bench, "sbar": bench.average_sum_rate_bps_hz},
        "full-horizon-from-scenario": {"wall_s": t_bench + start_s, "sbar": bench.average_sum_rate_bps_hz},
        "joint": {"wall_s": t_joint, "sbar": joint.average_sum_rate_bps_hz},
        "pipeline-bare": {"wall_s": t_bare, "sbar": bare.average_sum_rate_bps_hz},
        "full-horizon-bare": {"wall_s": t_bare_bench, "sbar": bare_bench.average_sum_rate_bps_hz},
        "full-horizon-bare-from-scenario": {"wall_s": t_bare_bench + bare_start_s,
                                            "sbar": bare_bench.average_sum_rate_bps_hz},
    }


def verdict(scheme: list[float], benchmark: list[float]) -> str:
    """Claim 10's rule: reproduced when the scheme's slowest run is faster than the benchmark's
    fastest; not reproduced when its fastest is slower than the benchmark's slowest; otherwise
    the ranges overlap and the runs do not decide."""
    if max(scheme) < min(benchmark):
        return "reproduced"
    if min(scheme) > max(benchmark):
        return "not reproduced"
    return "undecided (the ranges overlap)"


def summarise(rounds: list[dict[str, dict[str, float]]]) -> dict[str, Any]:
    cases = {}
    for name in rounds[0]:
        walls = [r[name]["wall_s"] for r in rounds]
        sbars = [r[name]["sbar"] for r in rounds]
        cases[name] = {"runs": len(walls), "median_wall_s": statistics.median(walls), "min_wall_s": min(walls),
                       "max_wall_s": max(walls), "walls_s": walls, "sbar": sbars[0],
                       "sbar_same_every_run": bool(max(sbars) - min(sbars) <= 1e-9 * abs(sbars[0]))}
    claims = []
    for scheme, benchmark, label, pair in PAIRS:
        w, bench = cases[scheme]["walls_s"], cases[benchmark]["walls_s"]
        sca_only = benchmark.removesuffix("-from-scenario")
        claims.append({"scheme": scheme, "benchmark": benchmark, "label": label, "pair": pair,
                       "verdict": verdict(w, bench),
                       "median_ratio": statistics.median(bench) / statistics.median(w),
                       "median_ratio_sca_only": cases[sca_only]["median_wall_s"] / statistics.median(w)})
    return {"cases": cases, "claim10": claims}


def render_table(name: str, t: dict[str, Any]) -> str:
    if name == "cases":
        rows = ["| solve | runs | median wall (s) | range (s) | S-bar (bit/s/Hz) | same S-bar every run |",
                "|---|---|---|---|---|---|"]
        for k, c in t["cases"].items():
            rows.append(f"| {k} | {c['runs']} | {c['median_wall_s']:.2f} | {c['min_wall_s']:.2f} - {c['max_wall_s']:.2f} | "
                        f"{c['sbar']:.4f} | {'yes' if c['sbar_same_every_run'] else 'no'} |")
        return "\n".join(rows)
    if name == "claim10":
        rows = ["| scheme | against | pair | benchmark median / scheme median (from the scenario) | "
                "same, benchmark SCA only | verdict |",
                "|---|---|---|---|---|---|"]
        for c in t["claim10"]:
            rows.append(f"| {c['label']} (`{c['scheme']}`) | `{c['benchmark']}` | {c['pair']} | x{c['median_ratio']:.2f} | "
                        f"x{c['median_ratio_sca_only']:.2f} | **{c['verdict']}** |")
        return "\n".join(rows)
    if name == "machine":
        rows = ["| item | value |", "|---|---|"]
        rows += [f"| {k} | {v if not isinstance(v, float) else f'{v:.1f}'} |" for k, v in t["machine"].items()]
        return "\n".join(rows)
    if name == "versions":
        rows = ["| component | version |", "|---|---|"]
        rows += [f"| {k} | {v} |" for k, v in t["versions"].items()]
        return "\n".join(rows)
    if name == "replicate":
        r = t.get("last_replicate")
        if not r:
            return "_No `make replicate` has run in this checkout (results/runtime.json is missing)._"
        return (f"The last `make replicate` in this checkout took {r['replicate_wall_s']:.0f} s, solving "
                f"{r['runs_solved']} runs and taking {r['runs_cached']} from the cache (of {r['n_runs']}).")
    if name == "sweep":
        sw = t["sweep"]
        if not sw.get("available"):
            return "_No sweep table is cached._"
        rows = ["| sweep | scheme | rows | median wall (s) | quartiles (s) | commit |", "|---|---|---|---|---|---|"]
        for r in sw["schemes"]:
            rows.append(f"| {r['sweep']} | {r['scheme']} | {r['rows']} | {r['median_wall_s']:.2f} | "
                        f"{r['q25_wall_s']:.2f} - {r['q75_wall_s']:.2f} | {', '.join(c[:10] for c in r['git_commit'])} |")
        return "\n".join(rows)
    raise KeyError(f"TIMINGS.md.in: unknown table '{name}'")


def render(template: str, t: dict[str, Any]) -> str:
    from replication import report

    return report.render(template, t, table=render_table)


def main() -> None:
    from replication import sweep_numbers

    runs = n_runs()
    load_before = os.getloadavg() if hasattr(os, "getloadavg") else None
    rounds = []
    t0 = time.perf_counter()
    for i in range(runs):
        print(f"timings: round {i + 1} of {runs} ...", flush=True)
        rounds.append(one_round())
    total = time.perf_counter() - t0
    load_after = os.getloadavg() if hasattr(os, "getloadavg") else None
    machine = _machine()
    machine["load_average_1min_before"] = None if load_before is None else load_before[0]
    machine["load_average_1min_after"] = None if load_after is None else load_after[0]
    runtime = RESULTS / "runtime.json"
    t = {"commit": git_commit(), "solver_source_hash": solver_source_hash(), "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
         "runs": runs, "total_s": total, "machine": machine, "versions": versions(),
         "last_replicate": json.loads(runtime.read_text()) if runtime.is_file() else None,
         "sweep": sweep_numbers.timing(), **summarise(rounds)}
    t = jsonable(t)
    RESULTS.mkdir(exist_ok=True)
    text = json.dumps(t, indent=2, allow_nan=False) + "\n"
    (RESULTS / "timings.json").write_text(text)
    COPY.write_text(text)
    OUTPUT.write_text(render(TEMPLATE.read_text(), t))
    for c in t["claim10"]:
        print(f"  claim 10, {c['label']}: {c['verdict']} (x{c['median_ratio']:.2f})")
    print(f"timings: wrote {OUTPUT.relative_to(REPO)} and {COPY.relative_to(REPO)} in {total:.0f} s")


def measured_on_this_code(copy: Path = COPY) -> bool:
    """True when ``copy`` (timings.json) records the solver-source hash of the code in this
    checkout (:func:`tpc.io.result_folder.solver_source_hash`): the times were measured on this solver."""
    return json.loads(copy.read_text()).get("solver_source_hash") == solver_source_hash()


def rendered_matches() -> bool:
    """True when TIMINGS.md is exactly the template rendered with replication/timings.json."""
    return OUTPUT.read_text() == render(TEMPLATE.read_text(), json.loads(COPY.read_text()))


if __name__ == "__main__":
    main()
