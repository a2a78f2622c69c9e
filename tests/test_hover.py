"""tpc.algorithms.hover: the hover stage (step 1) and its settings."""

from __future__ import annotations

from tpc.algorithms.hover import HOVER_SOLVER_TOL, hover_settings
from tpc.model.settings import Settings


def test_hover_settings_cap_only_loose_tolerances():
    """The default settings reach the hover stage as they are (the same object: no result
    changes); a looser solver_tol is capped at HOVER_SOLVER_TOL, a tighter one kept."""
    default = Settings()
    assert hover_settings(default) is default
    assert hover_settings(Settings(solver_tol=1e-4)).solver_tol == HOVER_SOLVER_TOL
    assert hover_settings(Settings(solver_tol=1e-4)).hover_tol == default.hover_tol
    assert hover_settings(Settings(solver_tol=1e-10)).solver_tol == 1e-10
