"""Small named scenarios, trajectory builders and tolerance helpers shared by the tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from tpc.model.observe import Observer
from tpc.model.scenario import Scenario, load_scenario

REPO_ROOT = Path(__file__).resolve().parents[1]
SEED_K4 = REPO_ROOT / "replication" / "scenarios" / "seed-k4.toml"

#: Relative tolerance of the exact checker (Settings.check_tol default).
CHECK_TOL = 1e-6
#: Relative tolerance for comparing two floating-point evaluations of the same formula.
RTOL_SAME_FORMULA = 1e-10


def seed_k4() -> Scenario:
    """The seed report's K=4 scenario (replication/scenarios/seed-k4.toml)."""
    return load_scenario(SEED_K4)


def tiny(K: int = 2, N: int = 4, *, z: float = 150.0, spacing: float = 100.0, **overrides) -> Scenario:
    """A small valid scenario: UAV k starts at (k*spacing, 0, z), its BS at (k*spacing + 40, 60, 0);
    band [100, 200] m, V_L = 20, V_A = V_D = 5 m/s, d_min = 20 m, P_max = 1 W, seed radio values,
    slot_s = the (6.2) bound. Keyword overrides replace any field."""
    starts = [[k * spacing, 0.0, z] for k in range(K)]
    bss = [[k * spacing + 40.0, 60.0, 0.0] for k in range(K)]
    fields = dict(
        name=f"tiny-k{K}-n{N}", slots=N, h_min_m=100.0, h_max_m=200.0, v_level_mps=20.0,
        v_ascend_mps=5.0, v_descend_mps=5.0, d_min_m=20.0, p_max_w=1.0, bandwidth_hz=1e7,
        noise_psd_dbm_per_hz=-160.0, gain_1m_db=-50.0, uav_start_m=starts, bs_m=bss,
    )
    fields.update(overrides)
    return Scenario(**fields)


def hover_at_start(scenario: Scenario, power_w: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The trivially feasible trajectory: every UAV stays at its start for all N+2 slots, at
    ``power_w`` (default P_max / 2). Returns q [3, K, N+2], p [K, N+2]."""
    K, N = scenario.K, scenario.N
    q = np.repeat(scenario.uav_start_m.T[:, :, None], N + 2, axis=2).copy()  # [3, K, N+2]
    p = np.full((K, N + 2), scenario.p_max_w / 2 if power_w is None else power_w)  # [K, N+2]
    return q, p


def objective(report) -> float:
    """Sum of S over the decision slots, from a CheckReport."""
    return float(np.sum(report.sum_rate_bps_hz))


def rel_ge(a: float, b: float, rtol: float) -> bool:
    """a >= b up to a relative tolerance on the larger magnitude."""
    return a >= b - rtol * max(abs(a), abs(b), 1e-300)


def small_toml(name: str = "small", slots: int = 41, uav_start_m: str = "[[0, 0, 100], [30, 0, 100]]",
               bs_m: str = "[[100, 0, 0], [-40, 80, 0]]") -> str:
    """A small K=2 scenario as TOML text, seed radio values (for CLI, recording and sweep tests)."""
    return f"""\
[scenario]
name = "{name}"
slots = {slots}
h_min_m = 100.0
h_max_m = 200.0
v_level_mps = 20.0
v_ascend_mps = 5.0
v_descend_mps = 5.0
d_min_m = 20.0
p_max_w = 1.0
bandwidth_hz = 1.0e7
noise_psd_dbm_per_hz = -160.0
gain_1m_db = -50.0
uav_start_m = {uav_start_m}
bs_m = {bs_m}
"""


class Iterates(Observer):
    """An observer that keeps every iteration's record and point: (record, q with anchors, p)."""

    def __init__(self):
        self.seen = []

    def iteration(self, stage, record, q, p):
        self.seen.append((record, np.array(q), None if p is None else np.array(p)))


def k4_flight(N: int = 121):
    """The flight block of the K = 4 benchmark layout (N slots), its straight-line start from
    the slot search and full power: (block, q0 [3, K, M], p0 [K, M])."""
    from tests.benchmarks.test_bench_check import k4
    from tpc.algorithms.hover import find_hover_points
    from tpc.algorithms.slots import fewest_slots, leg_block
    from tpc.model.settings import Settings

    sc = k4(N=N)
    st_ = Settings()
    hp, _ = find_hover_points(sc, st_, Observer())
    found = fewest_slots(sc, hp.q_h, st_, Observer())
    return leg_block(sc, hp.q_h, found.m), found.out.q, np.full((sc.K, found.m - 1), sc.p_max_w)


#: A quick recorded solve of the flight modes' recording tests: one hover candidate, 3 SCA steps.
QUICK_RECORDED = dict(sca_max_iter=3, hover_max_iter=20, hover_candidates=1, candidate_workers=1, detour_rounds=0,
                      joint_refine=False)


def recorded_flight(path: Path, **settings):
    """Solve the K = 4, N = 81 benchmark layout with Settings(**QUICK_RECORDED, **settings) into
    a Rerun recording at ``path``: (solution, the flight-SCA loop, its stage slug, the recording's
    rows by entity path)."""
    from collections import defaultdict

    from tests.benchmarks.test_bench_check import k4
    from tpc.schemes.pipeline import solve
    from tpc.viz.recording import RerunRecorder
    from tpc.viz.rerun_layout import stage_slug
    from tpc.viz.rrd_reader import read_rrd
    from tpc.model.settings import Settings

    sc = k4(N=81)
    with RerunRecorder(sc, path) as rec:
        sol = solve(sc, Settings(**QUICK_RECORDED, **settings), rec)
    loop = sol.stages["flight_sca"].loops[0]
    by = defaultdict(list)
    for row in read_rrd(path):
        by[row.entity].append(row)
    return sol, loop, stage_slug(loop.stage), by


def assert_like_whole_flight(loop, block, q0, p0, settings, *, max_iter: int, rel: float = 1e-2):
    """Run the flight loop ``loop`` (segment_sca, jacobi_sca) and the whole-flight SCA from the
    same start, both with the power pass: the loop's objective within ``rel`` of the whole one,
    at least 3 iterates seen, every one passing the exact checks, and the objective never falling.
    Returns the loop's result."""
    from tpc.algorithms.sca import block_objective, block_worst_residual, rate_sca

    whole = rate_sca(block, q0, p0, settings, stage="whole", tol=1e-4, max_iter=max_iter, observer=Observer(),
                     power_pass=True)
    obs = Iterates()
    res = loop(block, q0, p0, settings, stage="loop", tol=1e-4, max_iter=max_iter, observer=obs, power_pass=True)
    f_whole, f_loop = block_objective(block, whole.q, whole.p), block_objective(block, res.q, res.p)
    assert f_loop >= f_whole * (1 - rel), (f_loop, f_whole)
    assert len(obs.seen) >= 3
    for record, q, p in obs.seen:
        assert block_worst_residual(block, q[:, :, 1:1 + block.M], p) <= settings.check_tol
    hist = res.objective_history()
    assert all(b >= a for a, b in zip(hist, hist[1:])), hist
    return res


def solve_help() -> str:
    """``tpc solve --help`` as a user sees it (the public face of the parser: no argparse internals)."""
    import contextlib
    import io

    from tpc.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        try:
            main(["solve", "--help"])
        except SystemExit:
            pass
    return out.getvalue()


def cli_scheme_choices() -> tuple[str, ...]:
    """The choices of ``tpc solve --scheme``, read off its --help."""
    import re

    found = re.search(r"--scheme \{([^}]*)\}", solve_help())
    assert found, "tpc solve --help names no --scheme choices"
    return tuple(found.group(1).split(","))


def tpc(*args: str, cwd=REPO_ROOT, timeout: float = 300, module: str = "tpc.cli") -> subprocess.CompletedProcess:
    """``python -m tpc.cli ARGS`` (or ``-m tpc``) in the repository, as a user types it."""
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def one_line_error(proc: subprocess.CompletedProcess, code: int, *needles: str) -> str:
    """The one stderr line of a command that exited with ``code``, containing every needle."""
    err = proc.stderr.strip()
    assert proc.returncode == code, (proc.returncode, proc.stdout[-500:], err[-2000:])
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


# ---- sweeps (tests/test_spec.py, test_tasks.py, test_isolation.py, test_table.py, test_driver.py, ...) ------

#: The base scenario of the small test sweeps (K = 2, N = 21).
SWEEP_BASE = small_toml("tiny-base", 21, "[[0.0, 0.0, 100.0], [30.0, 0.0, 100.0]]", "[[40.0, 60.0, 0.0], [70.0, 60.0, 0.0]]")

#: The [settings] table of the small test sweeps.
SWEEP_SETTINGS = """\
[settings]
sca_max_iter = 5
hover_max_iter = 10
"""


def write_sweep(folder: Path, *, name="t", schemes=("pipeline", "initial", "orthogonal"), draws=3,
                grid='p_max_w = [0.1, 1.0]', draw='bs_square_m = 160.0\nstart_spacing_m = 30.0',
                timeout_s=120.0, extra_sweep="", settings=SWEEP_SETTINGS, file="sweep.toml") -> Path:
    """A small sweep (K = 2, N = 21, BSs within ~80 m of the starts) next to its base scenario."""
    (folder / "base.toml").write_text(SWEEP_BASE)
    parts = ["[sweep]", f'name = "{name}"', 'base = "base.toml"',
             "schemes = [" + ", ".join(f'"{s}"' for s in schemes) + "]",
             f"draws = {draws}", "seed = 11", f"timeout_s = {timeout_s}", extra_sweep, ""]
    if grid is not None:
        parts += ["[grid]", grid, ""]
    if draw is not None:
        parts += ["[draw]", draw, ""]
    parts.append(settings)
    path = folder / file
    path.write_text("\n".join(parts))
    return path


def tiny_fields(K: int, N: int) -> dict:
    """Scenario fields of K UAVs 30 m apart at h_min, their BSs 50 m away, N slots, P_max = 0.5 W."""
    return dict(name="t", slots=N, h_min_m=100.0, h_max_m=200.0, v_level_mps=20.0, v_ascend_mps=5.0,
                v_descend_mps=5.0, d_min_m=20.0, p_max_w=0.5, bandwidth_hz=1e7, noise_psd_dbm_per_hz=-160.0,
                gain_1m_db=-50.0, uav_start_m=[[30.0 * k, 0.0, 100.0] for k in range(K)],
                bs_m=[[30.0 * k, 50.0, 0.0] for k in range(K)])


def sweep_task_spec(scheme: str, timeout_s: float = 60.0, **over) -> dict:
    """The spec of one sweep task of ``scheme`` on tiny_fields(2, 21) (a few SCA steps); ``over`` replaces keys."""
    from tpc import sweep as sw

    spec = {"task_id": "x", "scheme": scheme, "scenario": Scenario(**tiny_fields(2, 21)).to_dict(),
            "settings": sw.Settings(sca_max_iter=8, hover_max_iter=15).to_dict(), "timeout_s": timeout_s,
            "cache_dir": None}
    spec.update(over)
    return spec


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (read from /proc)."""
    import os

    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (exists and is no zombie)."""
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


# ---- objectives (model §10): the shared layouts of the objective tests -----------------------


def _objectives():
    from tpc.model.objective import Objective

    return [Objective("sum"), Objective("weighted", weights=(1.0, 2.5, 0.5)), Objective("max-min"),
            Objective("max-min", weights=(1.0, 2.0, 3.0)), Objective("proportional", weights=(2.0, 1.0, 1.0))]


OBJECTIVES = _objectives()


def line3(N: int = 9):
    """Three UAVs on a line, each BS 150 m away diagonally (interference between neighbours)."""
    starts = [[60.0 * k, 0.0, 150.0] for k in range(3)]
    bss = [[60.0 * k + 150.0 * (-1) ** k, 150.0, 0.0] for k in range(3)]
    return tiny(K=3, N=N, uav_start_m=starts, bs_m=bss)


def objective_block(sc, obj, M=None):
    """A whole-horizon block of scenario ``sc`` under objective ``obj`` (its M slots; default N)."""
    from tpc.model.block import Block

    M = M or sc.N
    start = sc.uav_start_m.T.copy()
    return Block(scenario=sc, M=M, left=start, right=start, objective=obj)


def package_identifiers() -> set[str]:
    """Every name the package's code spells (variables, attributes, parameters, keywords, dataclass
    fields, functions, classes, modules imported), read from tpc/**/*.py with ``ast``; comments and
    strings are not names. For the naming rules of issue 28 (one name per meaning)."""
    import ast

    found: set[str] = set()
    for path in sorted((REPO_ROOT / "tpc").rglob("*.py")):
        found.add(path.stem)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Name):
                found.add(node.id)
            elif isinstance(node, ast.Attribute):
                found.add(node.attr)
            elif isinstance(node, (ast.arg, ast.keyword)) and node.arg:
                found.add(node.arg)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                found.add(node.name)
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                found.update(part for a in node.names for part in a.name.split("."))
                if isinstance(node, ast.ImportFrom) and node.module:
                    found.update(node.module.split("."))
    return found
