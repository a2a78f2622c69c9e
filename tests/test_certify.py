"""Certified quality (issue 30, tpc/certify/): the per-slot power optimum against dense grids,
the objective bound against feasible trajectories (random ones and the package's own), a wrong
bound caught, determinism, and the ``tpc certify`` command."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.helpers import hover_at_start, small_toml, tiny
from tpc import certify
from tpc.model import rates as model
from tpc.cli import main
from tpc.model.objective import Objective

TOL = 1e-2


def _random_gains(K: int, seed: int) -> np.ndarray:
    """[1, K, K] gains (1/W at P_max = 1 W): own ~ 10-1000, cross ~ 1-300 (strong interference)."""
    rng = np.random.default_rng(seed)
    g = 10.0 ** rng.uniform(0.0, 2.5, (K, K))
    g[np.arange(K), np.arange(K)] = 10.0 ** rng.uniform(1.0, 3.0, K)
    return g[None]


def _grid_max(g: np.ndarray, w: np.ndarray, n: int) -> tuple[float, np.ndarray]:
    """max of the weighted sum rate over an n^K grid of [0, 1]^K (plus the grid's powers)."""
    K = g.shape[1]
    axis = np.linspace(0.0, 1.0, n)
    pts = np.array(list(itertools.product(axis, repeat=K)))  # [n^K, K]
    vals = certify.slot_value_bits(np.broadcast_to(g, (pts.shape[0], K, K)), pts, w)
    i = int(np.argmax(vals))
    return float(vals[i]), pts[i]


CERTIFY_MODULES = (certify.boxes, certify.search, certify.powers, certify.trajectories)


def _patch(monkeypatch, name: str, value) -> None:
    """Replace ``name`` in every module of tpc.certify that uses it (a mutation test)."""
    for mod in CERTIFY_MODULES:
        if hasattr(mod, name):
            monkeypatch.setattr(mod, name, value)


def _power_bnb(g: np.ndarray, w: np.ndarray, tol: float = TOL, **kw) -> certify.BnBResult:
    """The branch and bound on one fixed-gain instance: positions fixed, gains injected."""
    K = g.shape[1]
    x = np.zeros((1, 3, K))

    def fixed(xlo, xhi, bs_m, gamma0):
        B = xlo.shape[0]
        gg = np.broadcast_to(g, (B, K, K)).copy()
        return gg, gg.copy()

    with pytest.MonkeyPatch.context() as mp:
        _patch(mp, "gain_bounds", fixed)
        return certify.branch_and_bound(x, x, np.zeros((K, 3)), 1.0, 1.0, w, tol=tol, **kw)


@pytest.mark.parametrize("K,seed", [(2, 1), (2, 2), (3, 3), (3, 4), (3, 5)])
def test_power_optimum_beats_every_grid_point_and_is_within_tol_of_the_best(K, seed):
    g = _random_gains(K, seed)
    w = np.ones(K) if seed % 2 else np.random.default_rng(seed).uniform(0.5, 2.0, K)
    res = _power_bnb(g, w)
    n = 201 if K == 2 else 41
    grid, _ = _grid_max(g, w, n)
    assert res.limited_by == "tolerance"
    assert res.upper_bps_hz[0] >= grid - 1e-12  # no grid point above the certified bound
    assert res.upper_bps_hz[0] - res.lower_bps_hz[0] <= TOL + 1e-12
    assert res.lower_bps_hz[0] >= grid - TOL  # the best point found is within tol of the grid's best
    # and the best point's value is its true value
    p = res.powers_w[0]
    assert np.all((p >= 0) & (p <= 1.0))
    assert certify.slot_value_bits(g, p[None], w)[0] == pytest.approx(res.lower_bps_hz[0], rel=1e-12)


def test_a_bound_from_the_wrong_corner_is_caught_by_the_grid_test(monkeypatch):
    """Mutation: interference at the UPPER corner and the own signal at the LOWER one (a lower
    bound, not an upper one). The grid test above must then fail on some instance."""
    right = certify.rate_upper_bound

    def wrong(g_up, g_lo, p_lo, p_hi, w):
        return right(g_lo, g_up, p_hi, p_lo, w)

    _patch(monkeypatch, "rate_upper_bound", wrong)
    caught = 0
    for K, seed in [(2, 1), (2, 2), (3, 3), (3, 4), (3, 5)]:
        g = _random_gains(K, seed)
        w = np.ones(K)
        res = _power_bnb(g, w, max_boxes=20_000)
        grid, _ = _grid_max(g, w, 201 if K == 2 else 41)
        caught += res.upper_bps_hz[0] < grid - 1e-12
    assert caught > 0


def test_certify_powers_on_a_trajectory_covers_every_slot_and_dedupes_equal_slots():
    sc = tiny(K=3, N=6, spacing=40.0)
    q, p = hover_at_start(sc)
    cert = certify.certify_powers(sc, q, p, tol=TOL)
    assert cert.distinct_slots == 1  # every slot at the same positions
    assert cert.bnb.limited_by == "tolerance"
    assert np.all(cert.upper_bps_hz >= cert.best_bps_hz - 1e-12)
    assert np.all(cert.upper_bps_hz - cert.best_bps_hz <= TOL + 1e-12)
    assert np.all(cert.best_bps_hz >= cert.returned_bps_hz)
    # the best powers are feasible and worth what the certificate says, per slot
    from tpc.model.checker import check

    rep = check(sc, q, cert.best_p_w)
    assert rep.ok
    np.testing.assert_allclose(rep.sum_rate_bps_hz, cert.best_bps_hz, rtol=1e-10)
    # against a dense grid of this slot's gains
    g = (sc.gamma0_per_w / model.sq_distances_m2(q[:, :, 1:2], sc.bs_m)).transpose(2, 0, 1)
    grid, _ = _grid_max(g * sc.p_max_w, np.ones(3), 41)
    assert cert.upper_bps_hz[0] >= grid - 1e-12


def test_weighted_objective_is_certified_and_max_min_is_refused():
    sc = tiny(K=2, N=3)
    q, p = hover_at_start(sc)
    obj = Objective("weighted", weights=(2.0, 0.5))
    cert = certify.certify_powers(sc, q, p, obj, tol=TOL)
    g = (sc.gamma0_per_w / model.sq_distances_m2(q[:, :, 1:2], sc.bs_m)).transpose(2, 0, 1)
    grid, _ = _grid_max(g, np.array([2.0, 0.5]), 301)
    assert cert.upper_bps_hz[0] >= grid - 1e-12 and cert.best_bps_hz[0] >= grid - TOL
    from tpc.core.errors import InputError

    with pytest.raises(InputError, match="max-min"):
        certify.certify_powers(sc, q, p, Objective("max-min"))


def test_certificate_is_deterministic():
    sc = tiny(K=3, N=5, spacing=40.0)
    q, p = hover_at_start(sc)
    q[0, 1, 1:-1] += np.linspace(0, 8, sc.N)  # distinct slots
    a = certify.certify_powers(sc, q, p, tol=1e-3)
    b = certify.certify_powers(sc, q, p, tol=1e-3)
    assert a.bnb.limited_by == b.bnb.limited_by == "tolerance"
    for name in ("upper_bps_hz", "best_bps_hz", "best_p_w"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    u = certify.sbar_upper_bound(sc, time_limit_s=None, max_boxes=20_000)
    v = certify.sbar_upper_bound(sc, time_limit_s=None, max_boxes=20_000)
    assert u.bnb.limited_by == v.bnb.limited_by
    np.testing.assert_array_equal(u.slot_upper_bps_hz, v.slot_upper_bps_hz)


# ---- the objective bound -------------------------------------------------------------------------------

def _random_feasible(sc, rng) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory meeting altitude, both speed limits and the power box (separation is dropped by
    the relaxation, so it may be violated): random steps out for half the horizon, mirrored back."""
    K, N = sc.K, sc.N
    T = sc.slot_s
    c = (N + 1) // 2
    q = np.repeat(sc.uav_start_m.T[:, :, None], N + 2, axis=2).copy()
    for n in range(1, c + 1):
        ang = rng.uniform(0, 2 * np.pi, K)
        r = sc.v_level_mps * T * rng.uniform(0.0, 1.0, K) * 0.999
        dz = rng.uniform(-sc.v_descend_mps * T, sc.v_ascend_mps * T, K) * 0.999
        q[0, :, n] = q[0, :, n - 1] + r * np.cos(ang)
        q[1, :, n] = q[1, :, n - 1] + r * np.sin(ang)
        q[2, :, n] = np.clip(q[2, :, n - 1] + dz, sc.h_min_m, sc.h_max_m)
    for n in range(c + 1, N + 1):
        q[:, :, n] = q[:, :, N + 1 - n]
    p = rng.uniform(0.0, sc.p_max_w, (K, N + 2)) * (rng.uniform(size=(K, N + 2)) < 0.7)
    return q, p


def _slot_values(sc, q, p):
    from tpc.model import rates as model

    return model.sum_rate_bps_hz(sc, q, p)[1:sc.N + 1]


@settings(max_examples=12, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), K=st.integers(2, 3))
def test_objective_bound_is_never_below_a_random_feasible_trajectory(seed, K):
    rng = np.random.default_rng(seed)
    sc = tiny(K=K, N=7, spacing=60.0)
    q, p = _random_feasible(sc, rng)
    from tpc.model import rates as model

    res = model.residuals(sc, q, p, free_slots=slice(1, sc.N + 1))
    assert res.speed_level <= 0 and res.speed_vertical <= 0 and res.altitude <= 0 and res.power <= 0
    bound = certify.sbar_upper_bound(sc, q=q, p=p, time_limit_s=None, max_boxes=4_000)
    vals = _slot_values(sc, q, p)
    assert np.all(bound.slot_upper_bps_hz >= vals - 1e-9)
    assert bound.upper_bps_hz >= bound.achieved_bps_hz - 1e-9
    assert bound.achieved_bps_hz == pytest.approx(vals.mean(), rel=1e-12)


def test_objective_bound_with_swapped_gain_corners_is_caught(monkeypatch):
    """Mutation: each gain bounded from the WRONG corner of its position box (own signal from the
    farthest point, interference from the nearest). The bound then falls below a feasible
    trajectory's value in some slot: the property above catches it."""
    right = certify.gain_bounds

    def swapped(xlo, xhi, bs_m, gamma0):
        g_up, g_lo = right(xlo, xhi, bs_m, gamma0)
        return g_lo, g_up

    _patch(monkeypatch, "gain_bounds", swapped)
    caught = 0
    for seed in range(6):
        sc = tiny(K=2, N=7, spacing=60.0)
        q, p = _random_feasible(sc, np.random.default_rng(seed))
        bound = certify.sbar_upper_bound(sc, q=None, p=None, time_limit_s=None, max_boxes=4_000)
        caught += bool(np.any(bound.slot_upper_bps_hz < _slot_values(sc, q, p) - 1e-9))
    assert caught > 0


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    d = tmp_path_factory.mktemp("certify")
    scen = d / "small.toml"
    scen.write_text(small_toml("certify-small", slots=21))
    assert main(["solve", str(scen), "--out", str(d / "out"), "--quiet", "--max-iter", "10"]) == 0
    return scen, d / "out"


def test_objective_bound_is_never_below_the_packages_own_result(solved):
    from tpc.io.result_folder import load_result
    from tpc.model.scenario import load_scenario

    scen, out = solved
    sc = load_scenario(scen)
    r = load_result(out, sc)
    bound = certify.sbar_upper_bound(sc, q=r.q, p=r.p, time_limit_s=None, max_boxes=20_000)
    assert np.all(bound.slot_upper_bps_hz >= _slot_values(sc, r.q, r.p) - 1e-9)
    cert = certify.certify_powers(sc, r.q, r.p)
    assert np.all(cert.upper_bps_hz >= cert.returned_bps_hz - 1e-12)


# ---- the command -----------------------------------------------------------------------------------------

def test_cli_certify_writes_the_certificate_and_check_shows_it(solved, tmp_path, capsys):
    import shutil

    scen, out = solved
    folder = tmp_path / "r"
    shutil.copytree(out, folder)
    assert main(["certify", str(scen), str(folder), "--bound-time-limit", "2"]) == 0
    data = json.loads((folder / "certificate.json").read_text())
    assert data["kind"] == "tpc-certificate" and data["powers"]["slots"] == 21
    assert data["sbar_bound"]["upper_bps_hz"] >= data["sbar_bound"]["achieved_bps_hz"]
    capsys.readouterr()
    assert main(["check", str(scen), str(folder)]) == 0
    text = capsys.readouterr().out
    assert "certificate: powers (sum" in text and "STALE" not in text
    # a certificate of another trajectory is flagged stale
    arrays = dict(np.load(folder / "result.npz"))
    arrays["p"] = arrays["p"] * 0.5
    np.savez(folder / "result.npz", **arrays)
    assert main(["check", str(scen), str(folder)]) == 0
    assert "STALE" in capsys.readouterr().out


def test_cli_certify_refuses_a_foreign_certificate_and_writes_a_corrected_result(tmp_path, capsys):
    scen = tmp_path / "s.toml"
    scen.write_text(small_toml("certify-bare", slots=5))
    from tpc.model.scenario import load_scenario

    sc = load_scenario(scen)
    q, p = hover_at_start(sc, power_w=sc.p_max_w)  # every link at P_max: the power pass gains
    folder = tmp_path / "bare"
    folder.mkdir()
    np.savez(folder / "result.npz", q=q, p=p)
    (folder / "certificate.json").write_text('{"mine": true}')
    assert main(["certify", str(scen), str(folder / "result.npz"), "--no-bound"]) == 2
    assert "not a tpc certificate" in capsys.readouterr().err
    assert json.loads((folder / "certificate.json").read_text()) == {"mine": True}
    (folder / "certificate.json").unlink()
    assert main(["certify", str(scen), str(folder / "result.npz"), "--no-bound", "--out", str(tmp_path / "fixed")]) == 0
    err = capsys.readouterr()
    assert "corrected powers" in err.out
    assert main(["check", str(scen), str(tmp_path / "fixed")]) == 0
    fixed = json.loads((tmp_path / "fixed" / "certificate.json").read_text())
    assert fixed["powers"]["slots_within_tol"] == fixed["powers"]["slots"]
    assert fixed["powers"]["objective_returned_bps_hz"] > json.loads(
        (folder / "certificate.json").read_text())["powers"]["objective_returned_bps_hz"]
    assert main(["certify", str(scen), str(folder), "--tol", "0"]) == 2


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), K=st.integers(2, 3), weighted=st.booleans())
def test_power_optimum_is_never_below_a_grid_point_on_random_instances(seed, K, weighted):
    g = _random_gains(K, seed)
    w = np.random.default_rng(seed + 1).uniform(0.5, 2.0, K) if weighted else np.ones(K)
    res = _power_bnb(g, w)
    grid, _ = _grid_max(g, w, 101 if K == 2 else 21)
    assert res.upper_bps_hz[0] >= grid - 1e-12
    assert res.lower_bps_hz[0] >= grid - TOL
