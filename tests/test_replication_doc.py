"""REPLICATION.md against the numbers `make replicate` wrote, and those numbers against a re-run.

1. The document must be exactly the template rendered with replication/numbers.json: a number
   edited by hand in REPLICATION.md fails this test.
2. Re-solving seed-k4 must give the numbers the document quotes (relative tolerance RTOL; the run
   is deterministic on one machine, the tolerance covers other BLAS/CPU builds).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from replication import report
from tests.helpers import REPO_ROOT, seed_k4

RTOL = 1e-4


def test_document_is_the_rendering_of_the_numbers():
    doc = (REPO_ROOT / "REPLICATION.md").read_text()
    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())
    expected = report.render((REPO_ROOT / "replication" / "REPLICATION.md.in").read_text(), numbers)
    assert doc == expected, "REPLICATION.md differs from its template + numbers.json: run `make replicate`"


def test_a_hand_edited_number_is_caught(tmp_path):
    """The check above really fails on a hand edit (a digit changed in the document)."""
    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())
    text = report.render((REPO_ROOT / "replication" / "REPLICATION.md.in").read_text(), numbers)
    value = f"{numbers['seed']['final_sbar']:.3f}"
    assert value in text
    edited = text.replace(value, f"{float(value) + 0.5:.3f}", 1)
    doc = tmp_path / "REPLICATION.md"
    doc.write_text(edited)
    assert not report.rendered_matches(doc, REPO_ROOT / "replication" / "numbers.json")


def test_every_placeholder_resolves():
    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())
    text = report.render((REPO_ROOT / "replication" / "REPLICATION.md.in").read_text(), numbers)
    assert "{{" not in text and "}}" not in text


@pytest.mark.slow
def test_numbers_match_a_fresh_seed_k4_run(seed_solution):
    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())["seed"]
    sol = seed_solution
    m = sol.extra["m"]
    assert sol.extra["m"] == numbers["m"] and sol.extra["m_L"] == numbers["m_L"]
    hover = sol.extra["hover"]
    pairs = {
        "final_sbar": sol.average_sum_rate_bps_hz,
        "initial_sbar": sol.extra["initial_average_sum_rate_bps_hz"],
        "hover_sum_rate": hover.sum_rate_bps_hz,
        "hover_sum_rate_p_max": hover.sum_rate_at_p_max_bps_hz,
        "final_peak": float(np.max(sol.check.sum_rate_bps_hz)),
    }
    for key, value in pairs.items():
        assert value == pytest.approx(numbers[key], rel=RTOL), key
    np.testing.assert_allclose(sol.q[:, :, m].T, numbers["hover_points_m"], rtol=RTOL, atol=1e-2)


@pytest.mark.slow
def test_default_scheme_numbers_match_a_fresh_joint_run():
    """The default scheme's seed-k4 numbers in REPLICATION.md come from the code as it is."""
    from tpc.pipeline import solve

    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())["default"]
    sol = solve(seed_k4())
    assert sol.scheme == "joint" and sol.check.ok
    assert sol.average_sum_rate_bps_hz == pytest.approx(numbers["sbar"], rel=RTOL)
    assert sol.extra["m"] == numbers["m"]
    assert sol.average_sum_rate_bps_hz >= numbers["seed_sbar"]
