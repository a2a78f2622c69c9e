"""tpc.conic.scs_direct: SCS on the standard form the direct assembly built."""

from __future__ import annotations

import pytest

from tests.helpers import CATALOGUE
from tpc.model.settings import Settings


@pytest.mark.parametrize("case", [c for c in CATALOGUE if c.name in
                                  ("hover-k4", "flight-k4-m4", "fpp-k2", "rewritten-k3", "max-min-k4", "proportional-k4",
                                   "sum-min-rate-k4", "group-working-set-k4")], ids=lambda c: c.name)
def test_scs_solves_the_standard_form_built_once(case, monkeypatch):
    """SCS, the last attempt, reads the standard form the direct assembly built for Clarabel
    (tpc.conic.scs_direct; the cvxpy pattern: an interface maps cones and statuses, never re-poses a
    row): one build for both attempts, and the same optimum to SCS's accuracy (objective 1e-4
    relative)."""
    from tpc.conic import clarabel_direct, step_solver

    builds = []
    for name in ("rate_program", "fpp_program"):
        real = getattr(clarabel_direct, name)
        monkeypatch.setattr(clarabel_direct, name, lambda d, real=real: builds.append(d) or real(d))
    desc = case.build(Settings())
    ipm = step_solver.solve_step(desc, attempts=("clarabel",))
    first = step_solver.solve_step(desc, attempts=("scs",))
    assert len(builds) == 1, "the SCS attempt built its own program"
    assert ipm.ok and first.ok and first.info.solver == "scs"
    assert first.objective == pytest.approx(ipm.objective, rel=1e-4, abs=1e-6)


def test_scs_reads_the_cone_dimensions_and_every_status_has_a_policy():
    """scs_cones gives SCS's keys for the program's cones; every SCS status value maps to a status
    that tpc.conic.step_solver.STATUS_POLICY knows."""
    from tests.helpers import flight_step as _flight
    from tpc.conic import clarabel_direct, scs_direct
    from tpc.conic.step_solver import STATUS_POLICY

    prog = clarabel_direct.rate_program(_flight(2, Settings(), M=3))
    cones = scs_direct.scs_cones(prog)
    assert cones == {"z": prog.dims["zero"], "l": prog.dims["nonneg"], "q": list(prog.dims["soc"]),
                     "ep": prog.dims["exp"]}
    assert cones["z"] + cones["l"] + sum(cones["q"]) + 3 * cones["ep"] == prog.A.shape[0]
    assert set(scs_direct.STATUS_NAMES) == {1, 2, 0, -1, -2, -3, -4, -5, -6, -7}
    assert set(scs_direct.STATUS_NAMES.values()) <= set(STATUS_POLICY)
    assert scs_direct.STATUS_NAMES[1] == "optimal" and scs_direct.STATUS_NAMES[-2] == "infeasible"
