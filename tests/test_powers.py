"""tpc.certify.powers: the per-slot global power optimum of a fixed trajectory (sum and weighted
objectives), against the closed form of single links and the certificate's own arithmetic."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.helpers import hover_at_start, tiny
from tpc.certify.powers import SEPARABLE, PowerCertificate, certify_powers, separable_weights
from tpc.core.errors import InputError
from tpc.model import rates
from tpc.model.objective import Objective


def test_separable_weights_and_what_is_refused():
    assert SEPARABLE == ("sum", "weighted")
    assert separable_weights(Objective("sum"), 3).tolist() == [1.0, 1.0, 1.0]
    assert separable_weights(Objective("weighted", weights=(2.0, 0.5)), 2).tolist() == [2.0, 0.5]
    for kind in ("max-min", "proportional"):
        with pytest.raises(InputError, match=f"objective '{kind}' is not a sum over slots"):
            separable_weights(Objective(kind), 2)
    with pytest.raises(InputError, match="minimum rates couple the slots"):
        separable_weights(Objective("sum", min_rates_bps_hz=(0.1, 0.1)), 2)


def _moving(sc):
    """Hover at the start, except that UAV 1 moves 2 m per slot in x (every slot distinct)."""
    q, p = hover_at_start(sc)
    q[0, 0, 1:sc.N + 1] += 2.0 * np.arange(1, sc.N + 1)
    return q, p


def test_a_lone_link_is_optimal_at_full_power():
    """K = 1, no interference: every slot's optimum is log2(1 + g P_max) at P_max; the returned
    half power is below it by the closed-form gap and is not within tolerance."""
    sc = tiny(K=1, N=6)
    q, p = _moving(sc)
    cert = certify_powers(sc, q, p, tol=1e-6)
    full = rates.sum_rate_bps_hz(sc, q, np.full_like(p, sc.p_max_w))[1:sc.N + 1]
    half = rates.sum_rate_bps_hz(sc, q, p)[1:sc.N + 1]
    np.testing.assert_allclose(cert.best_bps_hz, full, rtol=1e-12)
    assert np.all(cert.upper_bps_hz >= full - 1e-12) and np.all(cert.upper_bps_hz <= full + 1e-6 + 1e-12)
    np.testing.assert_allclose(cert.returned_bps_hz, half, rtol=1e-12)
    np.testing.assert_allclose(cert.best_p_w[:, 1:sc.N + 1], sc.p_max_w)
    np.testing.assert_array_equal(cert.best_p_w[:, [0, sc.N + 1]], p[:, [0, sc.N + 1]])  # the anchors as given
    assert not cert.within_tol.any() and cert.distinct_slots == sc.N


def test_equal_slots_are_solved_once_and_the_optimum_is_within_tolerance():
    sc = tiny(K=2, N=5, spacing=60.0)
    q, p = hover_at_start(sc, sc.p_max_w)
    cert = certify_powers(sc, q, p, tol=1e-3)
    assert cert.distinct_slots == 1 and cert.bnb.limited_by == "tolerance"
    assert np.all(cert.upper_bps_hz - cert.best_bps_hz <= 1e-3 + 1e-12)
    assert np.all(cert.best_bps_hz >= cert.returned_bps_hz)  # never worse than the powers given
    assert np.ptp(cert.upper_bps_hz) == 0.0  # one answer for the five equal slots


def test_a_weighted_objective_weighs_the_links():
    """Weights (3, 1): each slot's certified optimum of 3 R_1 + R_2 is at or above the best point of
    a 401 x 401 grid of the power box and within the tolerance of it; the weights move the
    optimum off the sum rate's (both at full power here) to a quieter second link."""
    sc = tiny(K=2, N=4, spacing=2000.0)  # 2 km apart: the cross links still beat the noise floor
    q, p = hover_at_start(sc, sc.p_max_w)
    tol = 1e-4
    cert = certify_powers(sc, q, p, Objective("weighted", weights=(3.0, 1.0)), tol=tol)
    s = np.linspace(0.0, sc.p_max_w, 401)
    pp = np.stack(np.meshgrid(s, s, indexing="ij")).reshape(2, -1)  # [K, G]
    qq = np.repeat(q[:, :, 1:2], pp.shape[1], axis=2)
    per_uav = rates.rates_bps_hz(sc, qq, pp)  # [K, G]
    grid_best = float(np.max(3.0 * per_uav[0] + per_uav[1]))
    assert np.all(cert.upper_bps_hz >= grid_best - 1e-12) and np.all(cert.best_bps_hz >= grid_best - tol)
    assert np.all(cert.best_bps_hz > cert.returned_bps_hz + 1.0)  # full power is far from it
    assert cert.best_p_w[0, 1] == sc.p_max_w and cert.best_p_w[1, 1] < 0.5 * sc.p_max_w
    unweighted = certify_powers(sc, q, p, tol=tol)
    np.testing.assert_allclose(unweighted.best_p_w[:, 1], sc.p_max_w)


def test_the_certificate_s_gap_and_summary_are_its_arrays():
    cert = PowerCertificate(objective=Objective("sum"), tol=0.1, relative=False,
                            upper_bps_hz=np.array([5.0, 6.0, 7.0]), best_bps_hz=np.array([4.95, 6.0, 6.5]),
                            returned_bps_hz=np.array([4.95, 5.5, 6.95]), best_p_w=np.zeros((1, 5)),
                            distinct_slots=3, bnb=certify_powers(tiny(K=1, N=1), *hover_at_start(tiny(K=1, N=1))).bnb)
    np.testing.assert_allclose(cert.returned_gap_bps_hz, [0.05, 0.5, 0.05])
    assert cert.within_tol.tolist() == [True, False, True]
    d = cert.to_dict()
    assert d["slots_within_tol"] == 2 and d["slots"] == 3 and d["tol_kind"] == "absolute bit/s/Hz per slot"
    assert d["largest_slot_gap_bps_hz"] == pytest.approx(0.5) and d["largest_slot_gain_bps_hz"] == pytest.approx(0.5)
    assert d["objective_upper_bps_hz"] == pytest.approx(6.0) and d["objective_returned_bps_hz"] == pytest.approx(5.8)
    rel = dataclasses.replace(cert, relative=True, tol=0.01)  # of the best value found
    assert rel.within_tol.tolist() == [False, False, True]  # 0.05 > 1% of 4.95; 0.5 > 1% of 6; 0.05 <= 1% of 6.5
    assert rel.to_dict()["tol_kind"] == "relative"
