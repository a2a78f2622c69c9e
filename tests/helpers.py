"""Small named scenarios, trajectory builders and tolerance helpers shared by the tests."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Callable

import numpy as np
from hypothesis import strategies as st

from tpc.conic.subproblem import FppStep, RateStep, describe_fpp_step, describe_rate_step
from tpc.model import rates as model
from tpc.model.block import Block
from tpc.model.objective import Objective
from tpc.model.observe import Observer
from tpc.model.scenario import Scenario, load_scenario, scenario_from_dict
from tpc.model.settings import Settings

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


#: The name of the command-line tests' small K = 2 scenario, and its file's text (tests/conftest.py
#: solves it once per session: ``solved``, ``settings_run``).
CLI_SMALL = "cli-small"
CLI_SMALL_TOML = small_toml(CLI_SMALL)
#: The hostile-input and result-file tests' small scenario (41 slots).
HOSTILE_SMALL = scenario_from_dict(tomllib.loads(small_toml("hostile-small", slots=41))["scenario"])


def one_line(exc: BaseException) -> bool:
    """Whether an error's message is one non-empty line (the package's rule for bad input)."""
    text = str(exc)
    return bool(text) and "\n" not in text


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


def blas_threads(_=None) -> list[int]:
    """The thread counts of the BLAS libraries loaded in this process (threadpoolctl); the unused
    argument lets a worker pool map it."""
    from threadpoolctl import threadpool_info

    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (exists and is no zombie)."""
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def children(pid: int) -> list[int]:
    """The direct children of process ``pid`` (read from /proc/PID/task/*/children)."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def cmdline(pid: int) -> str:
    """The command line of process ``pid`` (NUL-separated; empty once it is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return ""


# ---- objectives (model §10): the shared layouts of the objective tests -----------------------


def _objectives():
    from tpc.model.objective import Objective

    return [Objective("sum"), Objective("weighted", weights=(1.0, 2.5, 0.5)), Objective("max-min"),
            Objective("max-min", weights=(1.0, 2.0, 3.0)), Objective("proportional", weights=(2.0, 1.0, 1.0)),
            Objective("weighted", weights=(1.0, 2.5, 0.5), min_rates_bps_hz=(0.0, 3.0, 1.0), penalty=4.0)]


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


# ---- the step catalogue (tests/test_subproblems.py; the step modules' tests build on it) -----------


#: Tight solver settings of the catalogue (a disagreement means two programs, not two stops).
TIGHT = Settings(solver_tol=1e-11, solver_max_iter=500)
#: How far the two backends' objectives may differ at the default solver tolerance (relative).
OBJ_RTOL_DEFAULT = 2e-6  # at Settings()'s solver_tol


def line_layout(K: int, spacing: float = 60.0, **overrides):
    """K UAVs on a line, each BS 150 m away diagonally (so every link wants to move)."""
    starts = [[spacing * k, 0.0, 150.0] for k in range(K)]
    bss = [[spacing * k + 150.0 * (-1) ** k, 150.0, 0.0] for k in range(K)]
    return tiny(K=K, N=21, uav_start_m=starts, bs_m=bss, **overrides)


def hover_step(K: int, settings: Settings) -> RateStep:
    """One free slot reachable from the start and back (the hover stage), K = 1, 2 or 4."""
    from tpc.algorithms.hover import hover_block

    sc = seed_k4() if K == 4 else line_layout(K)
    block = hover_block(sc)
    start = sc.uav_start_m.T[:, :, None].copy()
    return describe_rate_step(block, start, np.full((K, 1), 0.5 * sc.p_max_w), settings)


def flight_step(K: int, settings: Settings, M: int = 5) -> RateStep:
    """M free slots after the start, no right anchor, expanded at the start: every UAV flies toward
    its far BS, so the level-speed rows bind."""
    sc = line_layout(K)
    start = sc.uav_start_m.T.copy()
    block = Block(scenario=sc, M=M, left=start, right=None)
    q_bar = np.repeat(start[:, :, None], M, axis=2)
    return describe_rate_step(block, q_bar, np.full((K, M), sc.p_max_w), settings)


def held_power_step(settings: Settings) -> RateStep:
    d = flight_step(2, settings, M=3)
    p = np.array([[1.0, 0.4, 0.7], [0.2, 0.9, 0.5]]) * d.block.scenario.p_max_w
    return describe_rate_step(d.block, d.x_bar * d.scaled.L, p, settings, held_power=p)


def fixed_trajectory_step(settings: Settings) -> RateStep:
    d = flight_step(4, settings, M=3)
    q_bar = d.x_bar * d.scaled.L
    q_bar[0] += np.array([1.0, 2.0, 3.0])[None, :]  # a move within the speed limits
    return describe_rate_step(d.block, q_bar, np.full((4, 3), 0.3), settings, fix_trajectory=True)


def fpp_step(settings: Settings) -> FppStep:
    """Two UAVs 25 m apart, d_min = 20 m, one free slot between fixed anchors and 0.1 s slots,
    linearised at a point where they are 5.4 m apart: the linearised separation cannot be reached,
    so the slack is positive and the optimal point is unique (each UAV at the far edge of its
    reachable set along the pair direction, z at a bound)."""
    sc = tiny(K=2, N=3, slot_s=0.1, uav_start_m=[[0.0, 0.0, 150.0], [25.0, 0.0, 150.0]],
              bs_m=[[50.0, 50.0, 0.0], [-50.0, 50.0, 0.0]])
    start = sc.uav_start_m.T.copy()
    block = Block(scenario=sc, M=1, left=start, right=start)
    q_bar = np.array([[0.0, 0.0, 150.0], [5.0, 0.0, 152.0]]).T[:, :, None]  # [3, K, 1] m
    return describe_fpp_step(block, q_bar, settings)


def pairs_subset_step(settings: Settings) -> RateStep:
    """K = 4 where only the close pair (0, 1) has separation rows; the others are far apart."""
    starts = [[0.0, 0.0, 150.0], [22.0, 0.0, 150.0], [400.0, 0.0, 150.0], [800.0, 0.0, 150.0]]
    bss = [[-100.0, 80.0, 0.0], [120.0, 80.0, 0.0], [450.0, -90.0, 0.0], [700.0, 90.0, 0.0]]
    sc = tiny(K=4, N=21, uav_start_m=starts, bs_m=bss)
    start = sc.uav_start_m.T.copy()
    M = 3
    block = Block(scenario=sc, M=M, left=start, right=None, pairs=np.array([[0, 1]]))
    return describe_rate_step(block, np.repeat(start[:, :, None], M, axis=2), np.full((4, M), 0.8), settings)


def rewritten_step(settings: Settings) -> RateStep:
    """P_max = 1e10 W and UAVs 0 and 2 silent at the expansion point: link 1 sees no
    interference, its coefficient gamma_hat is far above INTERFERENCE_COEF_MAX, so the terms are
    rewritten (V_hat = coef V) and the silent UAVs' amplitudes are fixed to 0, their cones
    replaced by ell >= 0."""
    sc = line_layout(3, p_max_w=1e10)
    start = sc.uav_start_m.T.copy()
    M = 2
    p_bar = np.zeros((3, M))
    p_bar[1] = 0.5 * sc.p_max_w
    block = Block(scenario=sc, M=M, left=start, right=None)
    desc = describe_rate_step(block, np.repeat(start[:, :, None], M, axis=2), p_bar, settings)
    assert desc.scaling.rewritten and desc.silent[[0, 2]].all() and not desc.silent[1].any()
    return desc


def fpp_k3_step(settings: Settings, rows: np.ndarray | None = None) -> FppStep:
    """Three UAVs 21-22 m apart on a line (d_min = 20 m), two free slots between fixed anchors,
    linearised at a point where the first two are 8 m apart: positive slack for the pair (0, 1).
    ``rows``: a working set of the separation rows."""
    sc = tiny(K=3, N=5, slot_s=0.1, uav_start_m=[[0.0, 0.0, 150.0], [21.0, 0.0, 150.0], [43.0, 0.0, 150.0]],
              bs_m=[[50.0, 50.0, 0.0], [-50.0, 50.0, 0.0], [0.0, -50.0, 0.0]])
    start = sc.uav_start_m.T.copy()
    block = Block(scenario=sc, M=2, left=start, right=start)
    q_bar = np.repeat(start[:, :, None], 2, axis=2)
    q_bar[0, 1, :] -= 13.0  # UAV 1 linearised 8 m from UAV 0
    return describe_fpp_step(block, q_bar, settings, separation_rows=rows)


def group_working_set_step(settings: Settings) -> RateStep:
    """A group step of UAVs 0 and 2 of the K = 4 flight case, UAV 2 silent in slot 0 (its
    amplitude held at 0, no interference cones), with a working set of the separation rows: the
    pair (0, 1) in every slot and (2, 3) in slot 1 only."""
    d = flight_step(4, settings, M=4)
    p = np.full((4, 4), d.block.scenario.p_max_w)
    p[2, 0] = 0.0
    rows = np.zeros((6, 4), dtype=bool)
    rows[0] = True  # (0, 1), triu order
    rows[5, 1] = True  # (2, 3)
    return describe_rate_step(d.block, d.x_bar * d.scaled.L, p, settings, moving_uavs=np.array([True, False, True, False]),
                              separation_rows=rows)


def objective_step(objective: Objective, K: int = 4, M: int = 4, min_share: float | None = None,
                   moving: tuple[bool, ...] | None = None, penalty: float | None = None):
    """The flight case with ``objective`` (model §10), expanded at the start with mixed powers (some
    links weak, so the objectives disagree). ``min_share``: minimum rates at that share of the
    expansion point's own average rates (feasible at it, binding nearby); ``moving``: a group step
    of those UAVs (the parallel mode's, model §6c); ``penalty``: the minimum rates soft, at that cost."""

    def build(settings: Settings) -> RateStep:
        d = flight_step(K, settings, M=M)
        sc = d.block.scenario
        p = sc.p_max_w * (0.15 + 0.85 * (np.arange(K * M).reshape(K, M) % 3) / 2.0)
        q = d.x_bar * d.scaled.L
        obj = objective
        if min_share is not None:
            avg = model.rates_bps_hz(sc, q, p).mean(axis=1)
            obj = dataclasses.replace(objective, min_rates_bps_hz=tuple(min_share * avg), penalty=penalty)
        return describe_rate_step(dataclasses.replace(d.block, objective=obj), q, p, settings,
                                  moving_uavs=None if moving is None else np.array(moving))

    return build


@dataclasses.dataclass(frozen=True)
class StepCase:
    """One step of the catalogue: its name and how to describe it under given settings."""

    name: str
    build: Callable[[Settings], RateStep | FppStep]


#: The step catalogue (tests/test_subproblems.py): each kind of convex step the SCA loops pose.
CATALOGUE = [
    StepCase("hover-k1", lambda settings: hover_step(1, settings)),
    StepCase("hover-k2", lambda settings: hover_step(2, settings)),
    StepCase("hover-k4", lambda settings: hover_step(4, settings)),
    StepCase("flight-k1-m5", lambda settings: flight_step(1, settings)),
    StepCase("flight-k2-m5", lambda settings: flight_step(2, settings)),
    StepCase("flight-k4-m4", lambda settings: flight_step(4, settings, M=4)),
    StepCase("fix-power-k2", held_power_step),
    StepCase("fix-trajectory-k4", fixed_trajectory_step),
    StepCase("fpp-k2", fpp_step),
    StepCase("pairs-subset-k4", pairs_subset_step),
    StepCase("rewritten-k3", rewritten_step),
    StepCase("fpp-k3-working-set", lambda settings: fpp_k3_step(settings, np.array([[True, False], [False, False], [True, True]]))),
    StepCase("group-working-set-k4", group_working_set_step),
    StepCase("weighted-k4", objective_step(Objective("weighted", weights=(1.0, 3.0, 0.5, 2.0)))),
    StepCase("max-min-k4", objective_step(Objective("max-min"))),
    StepCase("max-min-weighted-k2", objective_step(Objective("max-min", weights=(2.0, 1.0)), K=2, M=5)),
    StepCase("proportional-k4", objective_step(Objective("proportional", weights=(1.0, 2.0, 1.0, 1.0)))),
    StepCase("sum-min-rate-k4", objective_step(Objective("sum"), min_share=1.05)),
    StepCase("max-min-min-rate-k2", objective_step(Objective("max-min"), K=2, M=5, min_share=0.9)),
    StepCase("sum-penalty-k4", objective_step(Objective("sum"), min_share=1.3, penalty=4.0)),
    StepCase("weighted-penalty-k2", objective_step(Objective("weighted", weights=(2.0, 1.0)), K=2, M=5,
                                                   min_share=2.5, penalty=1.5)),
    StepCase("group-weighted-k4", objective_step(Objective("weighted", weights=(1.0, 3.0, 0.5, 2.0)),
                                                 moving=(True, False, True, False))),
    StepCase("group-proportional-min-rate-k4", objective_step(Objective("proportional", weights=(1.0, 2.0, 1.0, 1.0)),
                                                              min_share=0.95, moving=(False, True, False, False))),
    StepCase("group-max-min-k4", objective_step(Objective("max-min"), moving=(True, True, False, False))),
]


# ---- the joint scheme's small layouts (test_joint, test_silent, test_joint_candidate) ---------------


#: A horizontal coordinate (m) and a fraction of P_max, for the power-pass, joint and detour properties
#: (hypothesis strategies).
coord_m = st.floats(-300.0, 300.0, allow_nan=False)
fraction = st.floats(0.0, 1.0, allow_nan=False)
#: Settings of the small joint solves.
JOINT_FAST = Settings(sca_max_iter=30, hover_max_iter=40)


def joint_layout(K, seed, N=41):
    """A fixed small instance: starts on a 30 m grid at 100 m, BSs uniform in a 240 m square."""
    rng = np.random.default_rng(seed)
    starts = [[30.0 * (k % 2), 30.0 * (k // 2), 100.0] for k in range(K)]
    bss = np.column_stack([rng.uniform(-60, 180, K), rng.uniform(-60, 180, K), np.zeros(K)]).tolist()
    return tiny(K=K, N=N, uav_start_m=starts, bs_m=bss, name=f"joint-k{K}-s{seed}")


#: (K, seed) of the small joint layouts (joint_layout).
JOINT_LAYOUTS = [(2, 1), (2, 2), (3, 3), (3, 4)]


def solved_flight(K: int, seed: int):
    """A small layout solved without detours, as the detour search sees it: (block of the flight
    slots with the hover slot free, q, p, the block objective)."""
    from tpc.algorithms.sca import block_objective
    from tpc.schemes.joint_candidate import hover_block_weights
    from tpc.schemes.pipeline import solve

    sc = joint_layout(K, seed)
    sol = solve(sc, JOINT_FAST.replace(candidate_workers=1, detour_rounds=0))
    m = sol.m
    block = Block(scenario=sc, M=m, left=sc.uav_start_m.T.copy(), right=None, weights=hover_block_weights(sc, m))
    q, p = sol.q[:, :, 1:m + 1], sol.p[:, 1:m + 1]
    return block, q, p, block_objective(block, q, p)


# ---- SCA loops on crossing paths (test_sca, test_sca_steps) -----------------------------------------


class Collect(Observer):
    """Keeps every iterate an SCA loop reports: (record, q, p) copies."""

    def __init__(self):
        self.iterates = []

    def iteration(self, stage, record, q, p):
        self.iterates.append((record, q.copy(), None if p is None else p.copy()))


def crossing_scenario(K: int, bs_xy: list[tuple[float, float]], N: int = 41) -> Scenario:
    """K UAVs on a line 25 m apart whose BSs ask them to cross each other's paths."""
    starts = [[25.0 * k, 0.0, 100.0] for k in range(K)]
    bss = [[x, y, 0.0] for x, y in bs_xy]
    return tiny(K=K, N=N, uav_start_m=starts, bs_m=bss, name="crossing")


def crossing_flight(sc: Scenario, q_h: np.ndarray) -> tuple:
    """The flight leg of ``sc`` to the hover points ``q_h`` [3, K] in lower_bound_m + 2 slots: its
    block, an exactly feasible start q0 [3, K, M] (the layered path, repaired by FPP-SCA when it
    breaks a constraint) and full power p0 [K, M]."""
    from tpc.algorithms.initial import layered_path
    from tpc.algorithms.sca import block_worst_residual, fpp_sca
    from tpc.algorithms.slots import leg_block, lower_bound_m
    from tpc.core.records import LoopOutcome

    m = lower_bound_m(sc, q_h) + 2
    block = leg_block(sc, q_h, m)
    q0 = layered_path(sc, q_h, m, None)[:, :, 1:m]
    if block_worst_residual(block, q0, None) > CHECK_TOL:
        fix = fpp_sca(block, q0, Settings(), stage="fpp", observer=Observer())
        assert fix.outcome is LoopOutcome.FEASIBLE, fix.reason
        q0 = fix.q
    return block, q0, np.full((sc.K, m - 1), sc.p_max_w)


# ---- points in seed-k4's flight box (test_surrogate, test_scaling) -----------------------------------


#: seed-k4, loaded once (the surrogate and rescaling properties draw points in its flight box).
SEED_K4_SCENARIO = seed_k4()
box_coord_m = st.floats(-300.0, 1000.0, allow_nan=False)
box_altitude_m = st.floats(100.0, 200.0, allow_nan=False)
box_amplitude = st.floats(0.0, 1.0, allow_nan=False)


@st.composite
def box_points(draw, T=2):
    """(q [3, K, T] metres, a [K, T] sqrt(W)) anywhere in seed-k4's flight box."""
    K = SEED_K4_SCENARIO.K
    xy = np.array(draw(st.lists(box_coord_m, min_size=2 * K * T, max_size=2 * K * T))).reshape(2, K, T)
    z = np.array(draw(st.lists(box_altitude_m, min_size=K * T, max_size=K * T))).reshape(1, K, T)
    a = np.array(draw(st.lists(box_amplitude, min_size=K * T, max_size=K * T))).reshape(K, T)
    return np.concatenate([xy, z]), a


# ---- fault injection (test_faults, test_cli's exit-code table) --------------------------------------


class FailStage:
    """Every attempt of every rate step of one stage returns ``status``: 'hover' (one free slot)
    or 'flight' (more); FPP-SCA steps and the other stage run for real."""

    def __init__(self, status: str, stage: str):
        from tpc.conic import step_solver

        self.status, self.stage = status, stage
        self.real = step_solver._run_attempt
        self.injected = 0

    def __call__(self, job, attempt):
        from tpc.conic import step_solver

        if job.kind == "rate" and (job.block.M == 1) == (self.stage == "hover"):
            self.injected += 1
            return step_solver.Attempt(self.status, detail="injected")
        return self.real(job, attempt)


# ---- the command line's scheme runs (test_schemes, test_cli_compare) ---------------------------------


#: Fast ``--set`` options of the command-line scheme tests, for a K = 2, N = 21 layout (every scheme in
#: about a second).
CLI_FAST = ("--set", "sca_max_iter=10", "--set", "hover_candidates=1", "--set", "candidate_workers=1")


def read_summary(folder) -> dict:
    """A result folder's summary.json."""
    return json.loads((folder / "summary.json").read_text())
