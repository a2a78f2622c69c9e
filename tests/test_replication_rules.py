"""The claims' rules (replication/claims.py, replication/measures.py) against what they are meant to
decide: each test changes one input of a rule in a copy of replication/numbers.json, or builds
a trajectory by hand, and checks that the verdict (or the robustness label) follows.

Issue 29: claim 12 from starts that do not impose symmetry, claim 7 robust to a bump, the seed's
initial route as its text reads, one `power-only`, `pipeline` and `seed` side by side, "holds for
the default", what the problem allows, and every touched rule re-applied at perturbed thresholds.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from replication import claims, measures as M
from tests.helpers import REPO_ROOT, seed_k4, tiny

NUMBERS = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())


def _row(n: dict, number: int, scheme: str = "seed") -> dict:
    return next(r for r in claims.claims_rows(n, scheme) if r["number"] == number)


# ---- claim 12: imposed versus found ---------------------------------------------------------------

def test_claim_12_is_tested_from_asymmetric_starts():
    """The evidence holds at least two starts that are asymmetric (in q or p) besides the symmetric
    one, and each end's numbers are in numbers.json."""
    rows = NUMBERS["symmetry"]["rows"]
    free = [r for r in rows if r["start"] != "symmetric"]
    assert len(free) >= 2
    tol = NUMBERS["rules"]["symmetry_tol_m"]
    for r in free:
        assert r["start_asymmetry_q_m"] > tol or r["start_asymmetry_p_w"] > 1e-3, r["start"]
        assert {"asymmetry_q_transmitting_m", "max_on_run", "hover_run_slots_all_uavs"} <= set(r["form"])
    assert rows[0]["start"] == "symmetric"


def test_claim_12_verdict_follows_the_free_starts():
    """Symmetric ends everywhere -> reproduced; the current ends (asymmetric, below the symmetric
    answer) -> at most qualitatively; an asymmetric end above every symmetric answer -> not."""
    n = copy.deepcopy(NUMBERS)
    free = [r for r in n["symmetry"]["rows"] if r["start"] != "symmetric"]
    tol = n["rules"]["symmetry_tol_m"]
    now = _row(n, 12)["verdict"]
    if any(r["form"]["asymmetry_q_transmitting_m"] > tol for r in free):
        assert now != claims.REPRODUCED
    for r in free:
        r["form"]["asymmetry_q_transmitting_m"] = tol / 10
        r["form"]["max_on_run"] = True
        r["max_on_run_perturbed"] = [True] * len(n["rules"]["perturb"])
    assert _row(n, 12)["verdict"] == claims.REPRODUCED
    free[0]["form"]["asymmetry_q_transmitting_m"] = 50.0
    free[0]["sbar"] = 2 * max(r["sbar"] for r in n["symmetry"]["rows"])
    assert _row(n, 12)["verdict"] == claims.NOT
    free[0]["sbar"] = 0.5 * free[0]["sbar"]
    assert _row(n, 12)["verdict"] == claims.QUALITATIVE


def test_asymmetric_starts_are_feasible_and_asymmetric():
    """run_seed.asymmetric_starts joins legs that end at the same hover points: every start passes the
    exact checker and is not its own mirror (built on a cached pipeline run when there is one)."""
    from replication.common import RESULTS, load
    from replication.run_seed import asymmetric_starts
    from tpc.model.checker import check

    if not (RESULTS / "seed-k4" / "pipeline" / "meta.json").is_file():
        pytest.skip("needs the cached runs of `make replicate`")
    pipe, traj = load("seed-k4/pipeline"), load("seed-k4/trajectory-only")
    starts = asymmetric_starts(pipe, traj)
    assert len(starts) >= 2
    for name, (q, p) in starts.items():
        assert check(pipe.scenario, q, p).ok, name
        assert max(np.abs(q - q[:, :, ::-1]).max(), np.abs(p - p[:, ::-1]).max()) > 1e-3, name


def test_form_counts_silent_uavs_separately():
    """A silent UAV that wanders does not break the hover run over the transmitting UAVs, but does
    break the run counted over every UAV, and its path on the run is reported."""
    sc = tiny(K=2, N=8)
    q = np.repeat(sc.uav_start_m.T[:, :, None], sc.slots + 2, axis=2).copy()
    p = np.full((2, sc.slots + 2), sc.p_max_w)
    p[1] = 0.0
    q[0, 1, 1:-1] += np.linspace(0.0, 7.0, sc.slots)  # UAV 2 (silent) drifts 1 m per slot
    f = M.fly_hover_fly_form(sc, q, p)
    assert f["hover_run_slots"] == sc.slots
    assert f["hover_run_slots_all_uavs"] == 0
    assert f["silent_path_on_run_m"] == pytest.approx(7.0)
    assert f["asymmetry_q_transmitting_m"] == 0.0 < f["asymmetry_q_m"]


# ---- claim 7: a bump is not a descent; the thresholds perturbed ---------------------------------------

def test_a_small_bump_is_not_a_final_descent():
    """UAV 1 rises 2.5 m and comes back: no descent at CLIMB_M; a 30 m climb is one."""
    sc = tiny(K=2, N=21)
    m = 10
    q = np.repeat(sc.uav_start_m.T[:, :, None], sc.slots + 2, axis=2).copy()
    q[2, :, :] = 100.0
    q[2, 0, 1:5] = [101.0, 102.5, 101.5, 100.5]
    q[2, 1, 1:9] = [110.0, 120.0, 130.0, 130.0, 125.0, 115.0, 105.0, 101.0]
    d = M.descents(sc, q, m, [1, 2])
    assert [x["uav"] for x in d] == [2]
    assert [x["uav"] for x in M.descents(sc, q, m, [1, 2], climb_m=1.0)] == [1, 2]  # the old threshold


def test_claim_7_says_fragile_when_a_perturbed_threshold_changes_it():
    n = copy.deepcopy(NUMBERS)
    tp = n["seed"]["together_perturbed"]
    for x in tp:  # every perturbation agrees: stable
        x.update(together=True, all_descend=False)
    r = _row(n, 7)
    assert r["verdict"] == claims.QUALITATIVE and r["robustness"] == "stable" and "FRAGILE" not in r["reason"]
    tp[0]["together"] = False  # one perturbed pair decides otherwise: fragile, and the row names it
    r = _row(n, 7)
    assert r["robustness"] == "fragile" and "FRAGILE" in r["reason"] and claims.NOT in r["reason"]


@pytest.mark.parametrize("number", [1, 4, 6, 7, 9, 12, 14])
def test_every_touched_rule_is_reapplied_at_perturbed_thresholds(number):
    """Each rule touched by issue 29 carries a robustness label, and the label says fragile exactly
    when some perturbed verdict differs (the sentence names it)."""
    for key in ("claims", "claims_bare", "claims_default"):
        r = next(x for x in NUMBERS[key] if x["number"] == number)
        assert r["robustness"] in ("stable", "fragile"), (key, number)
        assert ("FRAGILE" in r["reason"]) == (r["robustness"] == "fragile")


def test_claim_14_perturbed_factor_changes_the_verdict_when_it_should():
    n = copy.deepcopy(NUMBERS)
    for r in n["sensitivity"]["rows"]:
        r["hover_slots"], r["flight_slots"] = 15 * max(r["flight_slots"], 1), max(r["flight_slots"], 1)
        r["n_gg_m"] = True
    r = _row(n, 14)
    assert r["verdict"] == claims.REPRODUCED  # 15 >= 10, and >= 5, but < 20 when doubled
    assert r["robustness"] == "fragile"


# ---- item 2: the seed's initial route as its text reads -----------------------------------------------

def test_claims_use_the_text_reading_and_say_both():
    s = NUMBERS["seed"]
    assert s["ascend"]["layers_m"] and min(s["ascend"]["layers_m"]) > s["h_min_m"]
    r5 = next(r for r in NUMBERS["claims"] if r["number"] == 5)
    assert "every UAV first" in r5["reason"] and "H_min-layered" in r5["reason"]
    assert "'h_min'" in NUMBERS["text"]["readings"] and r5["verdict"] in NUMBERS["text"]["readings"]


# ---- items 4, 8, 9, 10, 11 ---------------------------------------------------------------------------

def test_power_only_is_the_pipeline_with_positions_held(monkeypatch):
    """`power-only` runs no per-slot power pass (the pipeline runs none): the pass raising does not
    stop it."""
    from tpc.algorithms import sca
    from tpc.schemes.pipeline import solve
    from tpc.model.settings import Settings

    def boom(*a, **k):
        raise AssertionError("power pass called")

    monkeypatch.setattr(sca, "block_power_pass", boom)
    monkeypatch.setattr(sca, "allocate_power", boom)
    sol = solve(tiny(K=2, N=9), Settings(sca_max_iter=3, hover_max_iter=5), scheme="power-only")
    assert sol.check.ok


def test_claim_9_does_not_say_the_ablations_cost_no_optimisation():
    r = next(r for r in NUMBERS["claims"] if r["number"] == 9)
    assert "cost no optimisation" not in r["reason"]
    assert "trajectory-only and power-only run the pipeline's SCA" in r["reason"]


def test_pipeline_and_seed_columns_are_computed():
    rows = NUMBERS["claims_by_scheme"]
    assert [r["number"] for r in rows] == [r["number"] for r in NUMBERS["claims_default"]]
    for r in rows:
        a = next(x for x in NUMBERS["claims"] if x["number"] == r["number"])
        b = next(x for x in NUMBERS["claims_bare"] if x["number"] == r["number"])
        assert (r["pipeline"], r["seed"], r["same"]) == (a["verdict"], b["verdict"], a["verdict"] == b["verdict"])
    assert NUMBERS["bare"]["is_seed_scheme"]["same_computation"]


def test_default_table_says_holds_not_reproduces():
    for r in NUMBERS["claims_default"]:
        assert r["verdict"] not in (claims.REPRODUCED, claims.QUALITATIVE, claims.NOT), r["number"]
    assert "reproduce" not in NUMBERS["text"]["overview_default"]


def test_interference_free_bound_and_best_known():
    sc = seed_k4()
    b = M.interference_free_bound(sc)
    assert b["bound_bps_hz"] == pytest.approx(sc.K * math.log2(1 + sc.gamma0_per_w * sc.p_max_w / sc.h_min_m**2))
    assert b["bound_bps_hz"] == pytest.approx(39.87, abs=0.01)
    bd = NUMBERS["bounds"]
    assert bd["interference_free"]["bound_bps_hz"] == pytest.approx(b["bound_bps_hz"])
    known = [NUMBERS["seed"]["final_sbar"], NUMBERS["default"]["final_sbar"], NUMBERS["benchmark"]["sbar"]]
    assert bd["best_known_sbar"] >= max(known) and bd["best_known_sbar"] <= b["bound_bps_hz"]
    c = bd["certified"]  # tpc.certify on the best run: its S-bar <= the certified bound <= the trivial one
    assert bd["package_best_sbar"] <= c["bound_bps_hz"] <= b["bound_bps_hz"]
    assert c["gap"] == pytest.approx(c["bound_bps_hz"] / bd["package_best_sbar"] - 1.0, rel=1e-6)  # 10 digits kept
    assert c["power_slots_within_tol"] == c["power_slots"] == sc.N
    assert c["relaxed_best_bps_hz"] <= c["bound_bps_hz"]


def test_claim_14_has_a_long_horizon_run():
    """N >> M is run where it can hold (issue 29): the long run's slot counts are its own m's, its
    verdict input follows the factor, and the sentence says whether it holds there."""
    lh = NUMBERS["long_horizon"]
    assert lh["N"] > 4 * max(r["slots"] for r in NUMBERS["sensitivity"]["rows"])
    assert (lh["hover_slots"], lh["flight_slots"]) == (lh["N"] + 2 - 2 * lh["m"], 2 * (lh["m"] - 1))
    assert lh["n_gg_m"] == (lh["hover_slots"] >= NUMBERS["rules"]["n_gg_m_factor"] * lh["flight_slots"])
    assert f"N = {lh['N']}" in NUMBERS["text"]["n_gg_m"] and ("holds there" in NUMBERS["text"]["n_gg_m"]) == lh["n_gg_m"]


def test_every_rule_verdict_says_how_robust_it_is():
    """Issue 29's "Done when": every verdict computed by a rule carries a robustness label: stable
    or fragile under its thresholds moved, or "no threshold" with the reason in its row; only the
    rows with no rule (timed, not checkable) carry none."""
    for key in ("claims", "claims_bare", "claims_default"):
        for r in NUMBERS[key]:
            ruled = r["verdict"] not in (claims.TIMED, claims.NOT_CHECKABLE)
            assert (r["robustness"] is not None) == ruled, (key, r["number"], r["verdict"])
            assert r["robustness"] in (None, "stable", "fragile", claims.NO_THRESHOLD), (key, r["number"])
            if r["robustness"] == claims.NO_THRESHOLD:
                assert "no threshold to perturb: " in r["reason"], (key, r["number"])
