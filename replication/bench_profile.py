"""Issue 26 item 1, "profile first": where the default scheme's time goes, stage by stage and solver
against Python, on seed-k4 and on one K = 8 layout, for the default scheme ``joint`` and the seed's
method ``pipeline``; written to results/bench/profile.json and rendered into BENCHMARKS.md's
"issue-26 profile" block.

    python -m replication.bench_profile [SECTION ...]   # all sections without arguments
    python -m replication.bench_profile render          # re-render the block from the JSON

Sections: ``seed_k4`` (replication/scenarios/seed-k4.toml) and ``k8`` (``random_scenario(8, 201,
9017)``, a K = 8 layout of the quality table). Each (case, scheme) runs in a fresh Python process
(so that its interpreter start and imports are its own):

1. the imports (``import tpc.schemes.pipeline``; which heavy modules it pulled in);
2. for ``joint``: one solve with the default settings and no observer, its wall (the hover
   candidates in worker processes: the "parallel wall");
3. one solve with ``candidate_workers = 1`` (every candidate in this process, one after the other)
   and an observer that timestamps every stage event as it happens: the stage-by-stage breakdown
   (hover, fewest slots, flight SCA, detour restarts, refinement, summed over all candidates) and,
   from the iteration records (:class:`tpc.core.records.IterationRecord`, the same numbers summary.json
   holds, here for every candidate and not only the chosen one), Clarabel's own solve time
   (``SolveInfo.solve_time_s``) and the program build time (``compile_time_s``);
   What the records do not reach is timed in that same solve by wrapping the functions (:class:`Timers`,
   :data:`TIMED`): the power pass (:func:`tpc.algorithms.power.allocate_power` and ``polish_power``),
   the silent-link detour search, the assembly (Lemmas 1-2) and the exact checks;
4. the same serial solve under cProfile: the functions with the most own time (cProfile slows
   Python more than the native solver, so its shares are shown as its own, not as seconds).

Each run is stored under the git commit it was measured at (with ``solver_source_hash``), so the
block shows "before and after": one column pair (joint, pipeline) per stored commit, at most the
first and the latest.
"""

from __future__ import annotations

import time

T_MODULE = time.time()  # a fresh child process: when this module started to run (after the interpreter)

import json  # noqa: E402 - after the timestamp
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from replication import blocks  # noqa: E402 - stdlib only

REPO = Path(__file__).resolve().parents[1]
OUT = blocks.DATA
JSON = OUT / "profile.json"
BEGIN = "<!-- issue-26 profile: begin (replication/bench_profile.py) -->"
END = "<!-- issue-26 profile: end -->"
CASES = ("seed_k4", "k8")
SCHEMES = ("joint", "pipeline")
K8_LAYOUT = (8, 201, 9017)  # random_scenario(K, N, seed): a K = 8 layout of the quality table
CHILD_TIMEOUT_S = 3600.0
#: Heavy modules whose presence after ``import tpc.schemes.pipeline`` is recorded.
HEAVY = ("numpy", "scipy", "clarabel", "cvxpy", "scs", "casadi", "matplotlib", "pandas", "dask")
#: Timed functions (what the records do not reach): label -> (module, function names). Each label's
#: time is that of its outermost calls, measured in the unprofiled serial solve by wrapping every
#: reference to the functions in the loaded tpc modules. The power pass also runs inside the detour
#: search (each detour's powers): it is counted in both rows.
TIMED = {
    "power pass": ("tpc.algorithms.power", ("allocate_power", "polish_power")),
    "detour search": ("tpc.algorithms.silent", ("best_detour",)),
    "assembly": ("tpc.algorithms.assembly", ("assemble", "assemble_at_p_max", "mirror_half")),
    "exact checks": ("tpc.model.checker", ("check",)),
}
#: The rows of :data:`TIMED` that run between stages (outside every stage's events).
BETWEEN_STAGES = ("detour search", "assembly", "exact checks")
#: Stage rows, in order: label -> a test on the stage name with its candidate prefix removed.
STAGE_KINDS = (
    ("hover", lambda s: s == "hover" or s.startswith("hover/")),
    ("fewest slots (FPP-SCA)", lambda s: s.startswith("fpp")),
    ("flight SCA", lambda s: s in ("flight", "flight-back") or s.startswith("flight/")),
    ("detour restarts (SCA)", lambda s: s.startswith("flight-detour")),
    ("refinement", lambda s: s == "refine"),
)


def scenario_for(case: str):
    """The scenario of ``case`` (:data:`CASES`)."""
    if case == "seed_k4":
        from replication.common import seed_scenario

        return seed_scenario()
    if case == "k8":
        from replication.bench import random_scenario

        return random_scenario(*K8_LAYOUT)
    raise ValueError(f"bench_profile: unknown case {case!r}; known: {', '.join(CASES)}")


def stage_kind(stage: str) -> str:
    """The row of a stage name: ``candidate-2/flight-detour-uav4`` -> ``detour restarts (SCA)``."""
    bare = stage.split("/", 1)[1] if stage.startswith("candidate-") and "/" in stage else stage
    for label, test in STAGE_KINDS:
        if test(bare):
            return label
    return bare


def _collector():
    """An observer that timestamps every stage event as it happens and keeps every iteration
    record (of every candidate: with ``shows_live`` the in-process candidates report live)."""
    from tpc.model.observe import Observer

    class Collector(Observer):
        shows_live = True

        def __init__(self):
            self.open: dict[str, float] = {}
            self.stages: list[tuple[str, float]] = []  # (stage, wall s), in the order they ended
            self.records: list = []  # (stage, IterationRecord)
            self.events: list[tuple[float, str]] = []  # (time, stage) of every event

        def stage_started(self, stage, info):
            self.open[stage] = time.perf_counter()
            self.events.append((self.open[stage], stage))

        def iteration(self, stage, record, q, p):
            self.records.append((stage, record))
            self.events.append((time.perf_counter(), stage))

        def stage_finished(self, stage, outcome, info):
            self.events.append((time.perf_counter(), stage))
            t0 = self.open.pop(stage, None)
            if t0 is not None:
                self.stages.append((stage, time.perf_counter() - t0))

    return Collector()


class Timers:
    """Wraps the functions of :data:`TIMED` in every loaded ``tpc`` module while active (a context
    manager); ``seconds[label]``: the time of their outermost calls."""

    def __init__(self, clock=None) -> None:
        self.seconds = {label: 0.0 for label in TIMED}
        self.clock = clock or time.perf_counter
        self._patched: list = []

    def __enter__(self) -> "Timers":
        import importlib

        for label, (modname, names) in TIMED.items():
            depth = [0]
            for name in names:
                orig = getattr(importlib.import_module(modname), name)
                wrapper = self._wrap(orig, label, depth)
                for mod in [m for n, m in sys.modules.items() if n == "tpc" or n.startswith("tpc.")]:
                    for attr, value in list(vars(mod).items()):
                        if value is orig:
                            setattr(mod, attr, wrapper)
                            self._patched.append((mod, attr, orig))
        return self

    def _wrap(self, fn, label: str, depth: list):
        def timed(*args, **kwargs):
            if depth[0]:
                return fn(*args, **kwargs)
            depth[0] += 1
            t0 = self.clock()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[label] += self.clock() - t0
                depth[0] -= 1

        return timed

    def __exit__(self, *exc) -> None:
        for mod, attr, orig in reversed(self._patched):
            setattr(mod, attr, orig)


def child(case: str, scheme: str, t_launch: float) -> dict:
    """One (case, scheme) in this fresh process (module docstring, steps 1-4)."""
    import cProfile
    import io
    import pstats

    out: dict = {"case": case, "scheme": scheme, "process_start_s": T_MODULE - t_launch}
    t0 = time.perf_counter()
    import tpc.schemes.pipeline  # noqa: F401 - what a solve needs first

    out["import_s"] = time.perf_counter() - t0
    out["heavy_modules"] = [m for m in HEAVY if m in sys.modules]
    from tpc.model.checker import check
    from tpc.model.observe import Observer
    from tpc.schemes.pipeline import solve
    from tpc.core.records import POWER_PASS
    from tpc.model.settings import Settings

    sc = scenario_for(case)
    if scheme == "joint":
        t0 = time.perf_counter()
        sol = solve(sc, Settings(), Observer(), scheme=scheme)
        out["parallel_wall_s"] = time.perf_counter() - t0
        out["parallel_workers"] = sol.stages["candidates"].info.workers
        out["parallel_sbar"] = sol.average_sum_rate_bps_hz
    serial = Settings(candidate_workers=1)
    obs = _collector()
    import tpc.algorithms.silent  # noqa: F401 - imported at its first use otherwise: wrapped from the start
    import tpc.schemes.joint  # noqa: F401

    with Timers() as timers:
        t0 = time.perf_counter()
        sol = solve(sc, serial, obs, scheme=scheme)
        t1 = time.perf_counter()
        wall = t1 - t0
    out["timed"] = timers.seconds
    stamps = [(t0, "start of the solve")] + obs.events + [(t1, "end of the solve")]
    gap, after = max((b[0] - a[0], b[1]) for a, b in zip(stamps, stamps[1:]))
    out["max_event_gap_s"], out["max_event_gap_before"] = gap, after  # the longest time without an event
    rep = check(sc, sol.q, sol.p)
    out.update(serial_wall_s=wall, sbar=sol.average_sum_rate_bps_hz, feasible=bool(rep.ok), m=sol.m)
    stages: dict[str, dict] = {}
    for stage, s in obs.stages:
        row = stages.setdefault(stage_kind(stage), {"wall_s": 0.0, "loops": 0})
        row["wall_s"] += s
        row["loops"] += 1
    steps = [r for _, r in obs.records if r.iteration > 0 and r.solver_status != POWER_PASS]
    for stage, r in obs.records:
        if r.iteration > 0 and r.solver_status != POWER_PASS:
            stages.setdefault(stage_kind(stage), {"wall_s": 0.0, "loops": 0})
            stages[stage_kind(stage)]["steps"] = stages[stage_kind(stage)].get("steps", 0) + 1
    out["stages"] = stages
    out["steps"] = len(steps)
    out["clarabel_solve_s"] = float(sum(r.solve_time_s for r in steps))
    out["program_build_s"] = float(sum(r.compile_time_s for r in steps))
    out["step_wall_s"] = float(sum(r.wall_time_s for r in steps))
    out["ipm_iterations"] = int(sum(r.solver_iterations or 0 for r in steps))
    out["max_step_wall_s"] = float(max((r.wall_time_s for r in steps), default=0.0))
    pr = cProfile.Profile()
    t0 = time.perf_counter()
    pr.enable()
    solve(sc, serial, Observer(), scheme=scheme)
    pr.disable()
    out["profiled_wall_s"] = time.perf_counter() - t0
    stats = pstats.Stats(pr)
    out["profiled_total_s"] = stats.total_tt
    out["profiled_clarabel_s"] = sum(v[2] for k, v in stats.stats.items() if k[0] == "~" and "DefaultSolver" in k[2])
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(12)
    short = [ln.strip().replace(str(REPO) + "/", "") for ln in buf.getvalue().splitlines() if ln.strip()][-13:]
    out["top_tottime"] = [ln.split("site-packages/")[0].rsplit(" ", 1)[0] + " " + ln.split("site-packages/")[1]
                          if "site-packages/" in ln else ln for ln in short]
    return out


def run_case(case: str) -> dict:
    """Both schemes on ``case``, each in a fresh child process (it dies with this one)."""
    from tpc.run.pool import set_pdeathsig

    rows = {}
    for scheme in SCHEMES:
        env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        t_launch = time.time()
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "replication.bench_profile", "--child", case, scheme,
                               repr(t_launch)], cwd=REPO, env=env, capture_output=True, text=True,
                              timeout=CHILD_TIMEOUT_S, preexec_fn=set_pdeathsig)
        if proc.returncode != 0:
            rows[scheme] = {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1][:300]}
        else:
            rows[scheme] = json.loads(proc.stdout.strip().splitlines()[-1])
            rows[scheme]["process_wall_s"] = time.perf_counter() - t0
        r = rows[scheme]
        print(f"  {case} {scheme}: " + (r["error"] if "error" in r else
              f"serial {r['serial_wall_s']:.1f} s, parallel {r.get('parallel_wall_s', float('nan')):.1f} s, "
              f"Clarabel {r['clarabel_solve_s']:.1f} s, S-bar {r['sbar']:.4f}"), flush=True)
    return rows


def _section(case: str):
    def run(previous: dict | None = None) -> dict:
        """This commit's run of ``case`` added to (or replacing) its entry in the runs by commit."""
        from tpc.io.result_folder import git_commit, solver_source_hash

        code = git_commit() or "unknown"
        runs = dict(previous or {})
        runs[code] = {"solver_source_hash": solver_source_hash(), "date": time.strftime("%Y-%m-%d"),
                      "load": [round(v, 2) for v in os.getloadavg()], "schemes": run_case(case)}
        return runs

    return run


SECTIONS = {case: _section(case) for case in CASES}


# --- rendering ----------------------------------------------------------------------------------


def shown_commits(runs: dict) -> list[str]:
    """The commits whose columns are shown: the first stored and the latest (at most two)."""
    keys = list(runs)
    return keys[:1] + keys[-1:] if len(keys) > 1 else keys


def _s(v, share_of: float | None = None) -> str:
    if not isinstance(v, (int, float)):
        return "-"
    if share_of:
        return f"{v:.2f} ({100 * v / share_of:.0f}%)"
    return f"{v:.2f}"


def _top(r: dict, n: int = 4) -> str:
    """cProfile's ``n`` functions with the most own time, as "name s" (of the profiled solve)."""
    out = []
    for ln in r.get("top_tottime", [])[1:n + 1]:
        parts = ln.split(None, 5)
        if len(parts) == 6:
            where = parts[5].replace("{method ", "{").replace("' objects}", "}").replace("'", "")
            out.append(f"{where.rsplit('/', 1)[-1]} {float(parts[1]):.1f}")
    return "; ".join(out) or "-"


def _rows(r: dict) -> list[tuple[str, str]]:
    """(row label, cell) of one run, in the block's order."""
    if "error" in r:
        return [("**solve wall, serial** (`candidate_workers = 1`)", f"failed: {r['error']}")]
    wall = r["serial_wall_s"]
    st, timed = r.get("stages", {}), r.get("timed", {})
    cells = [("process start (interpreter)", _s(r["process_start_s"])),
             ("`import tpc.schemes.pipeline`", f"{r['import_s']:.2f} ({'with' if 'cvxpy' in r['heavy_modules'] else 'no'} CVXPY)")]
    named = 0.0
    for label, _ in STAGE_KINDS:
        row = st.get(label)
        named += row["wall_s"] if row else 0.0
        cells.append((label, "-" if not row else f"{_s(row['wall_s'], wall)}; {row['loops']} loop{'' if row['loops'] == 1 else 's'}, "
                      f"{row.get('steps', 0)} steps"))
    for label in BETWEEN_STAGES:
        cells.append((label, _s(timed.get(label), wall)))
    rest = wall - named - sum(timed.get(k, 0.0) for k in BETWEEN_STAGES)
    cells += [("rest (between stages: slot search, set-up, ...)", _s(rest, wall)),
              ("**solve wall, serial** (`candidate_workers = 1`)", f"**{wall:.2f}**"),
              ("solve wall, parallel (default workers)",
               f"{r['parallel_wall_s']:.2f} ({r['parallel_workers']} workers)" if "parallel_wall_s" in r else
               "= serial (no candidates)"),
              ("Clarabel's own solve (`SolveInfo.solve_time_s`)", _s(r["clarabel_solve_s"], wall)),
              ("program build (`compile_time_s`)", _s(r["program_build_s"], wall)),
              ("power pass (also in the detour search)", _s(timed.get("power pass"), wall)),
              ("the rest (Python)", _s(wall - r["clarabel_solve_s"] - r["program_build_s"] - timed.get("power pass", 0.0),
                                       wall)),
              ("convex steps / Clarabel iterations", f"{r['steps']} / {r['ipm_iterations']}"),
              ("longest step; longest time without a progress event (the stage after it), s",
               f"{r['max_step_wall_s']:.2f}; {r['max_event_gap_s']:.2f} ({r['max_event_gap_before']})"
               if "max_event_gap_s" in r else "-"),
              ("cProfile: profiled solve / Clarabel's own time (s)",
               f"{r['profiled_wall_s']:.1f} / {r['profiled_clarabel_s']:.1f}" if "profiled_wall_s" in r else "-"),
              ("cProfile: most own time (s)", _top(r)),
              ("S-bar (bit/s/Hz), checked", f"{r['sbar']:.4f}" + ("" if r["feasible"] else " (INFEASIBLE)"))]
    return cells


CASE_TITLES = {"seed_k4": "seed-k4 (K = 4, N = 321)", "k8": "K = 8, N = 201 (random_scenario(8, 201, 9017))"}


def render_block(data: dict) -> list[str]:
    lines = [BEGIN, "## Issue 26: profile of the default (stage by stage, solver against Python)", "",
             f"Measured by `python -m replication.bench_profile` (results/bench/profile.json) on 2 shared cores, "
             "each (case, scheme) in a fresh process. Stage rows: one serial solve (`candidate_workers = 1`, every "
             "hover candidate in the process, one after the other) with every stage event timestamped as it happens, "
             "summed over all candidates; Clarabel's solve and the program build: the iteration records of that "
             "solve (every candidate's); the detour search, assembly, exact checks and power pass: their functions "
             "timed in that solve (`Timers`); cProfile: a second serial solve under the profiler (it slows Python "
             "more than the native solver). Seconds (share of the serial solve wall); process start and import: "
             "in the fresh process, before any solve. The parallel wall is a separate solve with the default "
             "settings. Columns: each stored commit (at most the first and the latest), joint then pipeline.", ""]
    for case in CASES:
        runs = data.get(case)
        if not runs:
            continue
        commits = shown_commits(runs)
        head = ["row"]
        cols = []
        for c in commits:
            run = runs[c]
            tag = f"{c[:7]}{'-dirty' if c.endswith('-dirty') else ''}, solver {run['solver_source_hash'][:8]}"
            for scheme in SCHEMES:
                head.append(f"{scheme} @ {tag}")
                cols.append(dict(_rows(run["schemes"].get(scheme, {"error": "not run"}))))
        labels = list(dict.fromkeys(k for col in cols for k in col))
        lines += [f"### {CASE_TITLES[case]}", "",
                  "Measured " + "; ".join(f"{c[:7]}: {runs[c]['date']}, load {runs[c]['load']}" for c in commits) + ".",
                  "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for label in labels:
            lines.append(f"| {label} | " + " | ".join(col.get(label, "-") for col in cols) + " |")
        lines.append("")
    lines.append(END)
    return lines


BLOCK = blocks.MarkedBlock(BEGIN, END, render_block)
strip, carried_block, write_document = BLOCK.strip, BLOCK.carried, BLOCK.write_document


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        print(json.dumps(child(argv[1], argv[2], float(argv[3]))), flush=True)
        return

    def call(name, fn, save):  # each section adds its run to the runs stored by commit
        previous = json.loads(JSON.read_text()).get(name) if JSON.is_file() else None
        return fn(previous)

    blocks.run_sections("bench_profile", JSON, SECTIONS, write_document, argv, call)
    print("bench_profile: wrote results/bench/profile.json and BENCHMARKS.md")


if __name__ == "__main__":
    main()
