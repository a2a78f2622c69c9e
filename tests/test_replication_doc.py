"""REPLICATION.md against the numbers `make replicate` wrote, and those numbers against a re-run.

1. The document must be exactly the template rendered with replication/numbers.json: a number
   edited by hand in REPLICATION.md fails this test.
2. Re-solving seed-k4 must give the numbers the document quotes (relative tolerance RTOL; the run
   is deterministic on one machine, the tolerance covers other BLAS/CPU builds).
3. Nothing machine-dependent reaches the tracked outputs (so `make replicate` leaves a clean tree);
   TIMINGS.md, the one place for times, is the rendering of replication/timings.json.
"""

from __future__ import annotations

import json
import platform
import re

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
    m = sol.m
    assert sol.m == numbers["m"] and sol.m_l == numbers["m_L"]
    hover = sol.hover
    pairs = {
        "final_sbar": sol.average_sum_rate_bps_hz,
        "initial_sbar": sol.initial_average_sum_rate_bps_hz,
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
    from tpc.schemes.pipeline import solve

    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())["default"]
    sol = solve(seed_k4())
    assert sol.scheme == "joint" and sol.check.ok
    assert sol.average_sum_rate_bps_hz == pytest.approx(numbers["final_sbar"], rel=RTOL)
    assert sol.m == numbers["m"]
    assert sol.average_sum_rate_bps_hz >= json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())["seed"]["final_sbar"]


# ---- a clean tree after `make replicate`: nothing machine-dependent in the tracked outputs ------

#: Keys whose values depend on the machine or the moment: times, platform, interpreter, load.
MACHINE_KEY = re.compile(r"(wall|time|solver|compile|cpu)(_time)?_s$|^(platform|python|hostname|processor|"
                         r"runtime|date|date_utc|load_average.*|runs_solved|runs_cached)$")


def _walk(value, path=()):
    """(path, key, value) of every entry of a JSON value."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield path, k, v
            yield from _walk(v, path + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _walk(v, path + (str(i),))


def test_tracked_numbers_hold_nothing_machine_dependent():
    """replication/numbers.json and REPLICATION.md (both tracked, both rewritten by `make replicate`)
    hold no time, platform or interpreter field, and every float is rounded to claims.SIGNIFICANT
    digits: a second `make replicate`, or one on another machine with the pinned versions, leaves
    them as they are. Times go to TIMINGS.md, written only by `make timings`."""
    from replication.claims import SIGNIFICANT

    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())
    bad = [".".join(p + (k,)) for p, k, _ in _walk(numbers) if MACHINE_KEY.search(k)]
    assert not bad, f"machine-dependent fields in replication/numbers.json: {bad[:10]}"
    for p, k, v in _walk(numbers):
        if isinstance(v, float):
            assert v == float(f"{v:.{SIGNIFICANT}g}"), ".".join(p + (k,))
    doc = (REPO_ROOT / "REPLICATION.md").read_text()
    assert platform.platform() not in doc
    assert not re.search(r"\b\d+(\.\d+)? s wall\b", doc)


def test_machine_dependent_outputs_are_written_by_an_explicit_target_only():
    """`make replicate` and `make test` never run the timings; only `make timings` does."""
    makefile = (REPO_ROOT / "Makefile").read_text()
    rules = re.split(r"\n(?=[a-z-]+:)", makefile)
    writers = [r.split(":", 1)[0] for r in rules if "replication.timings" in r]
    assert writers == ["timings"]
    run_all = (REPO_ROOT / "replication" / "run_all.py").read_text()
    assert "timings" not in run_all


@pytest.mark.skipif(not (REPO_ROOT / "results" / "seed-k4" / "pipeline" / "meta.json").is_file(),
                    reason="needs the cached runs of `make replicate`")
def test_numbers_do_not_depend_on_the_recorded_times(monkeypatch):
    """Every number make replicate writes is the same when every recorded time of every cached run
    is replaced: the tracked outputs cannot change with the machine's speed or load."""
    from replication import claims, common

    plain = claims.compute()
    original = common.Run.__init__

    def scramble(value):
        if isinstance(value, dict):
            return {k: (7.0 * v + 1.0 if isinstance(v, (int, float)) and not isinstance(v, bool) and MACHINE_KEY.search(k)
                        else scramble(v)) for k, v in value.items()}
        if isinstance(value, list):
            return [scramble(v) for v in value]
        return value

    def init(self, folder):
        original(self, folder)
        self.summary = scramble(self.summary)

    monkeypatch.setattr(common.Run, "__init__", init)
    assert claims.compute() == plain


@pytest.mark.skipif(not (REPO_ROOT / "replication" / "timings.json").is_file(), reason="`make timings` has not run")
def test_timings_document_is_the_rendering_of_its_numbers():
    from replication import timings

    assert timings.rendered_matches(), "TIMINGS.md differs from its template + replication/timings.json: run `make timings`"


@pytest.mark.skipif(not (REPO_ROOT / "replication" / "timings.json").is_file(), reason="`make timings` has not run")
def test_timings_were_measured_on_this_solver_code():
    """TIMINGS.md (claim 10's verdict) was measured on the solver code of this checkout: the
    solver-source hash recorded in replication/timings.json is that of tpc/ as it is. Code that
    changes the solver (a merge included) makes the times stale until `make timings` runs again."""
    from replication import timings
    from tpc.io.result_folder import solver_source_hash

    recorded = json.loads((REPO_ROOT / "replication" / "timings.json").read_text()).get("solver_source_hash")
    assert timings.measured_on_this_code(), (
        f"TIMINGS.md was measured on other solver code (source hash {recorded}) than this checkout's "
        f"({solver_source_hash()}): run make timings")


def test_stale_timings_are_caught(tmp_path):
    """The check above fails for timings recorded with another solver-source hash, or with none."""
    from replication import timings
    from tpc.io.result_folder import solver_source_hash

    copy = tmp_path / "timings.json"
    copy.write_text(json.dumps({"solver_source_hash": solver_source_hash()}))
    assert timings.measured_on_this_code(copy)
    copy.write_text(json.dumps({"solver_source_hash": "0" * 64}))
    assert not timings.measured_on_this_code(copy)
    copy.write_text(json.dumps({"commit": "645ea4db6de0fc068daa0c41bd0925c655a8aa7b"}))
    assert not timings.measured_on_this_code(copy)


def test_claim10_compares_like_with_like():
    """Claim 10's timing pairs compare bare against bare and accelerated against accelerated: the
    benchmark case of every pair is run with the settings of its scheme's case."""
    from replication import timings

    pairs = {(s, b): kind for s, b, _, kind in timings.PAIRS}
    assert pairs[("pipeline-bare", "full-horizon-bare-from-scenario")] == "bare against bare"
    assert pairs[("pipeline", "full-horizon-from-scenario")] == "accelerated against accelerated"
    for scheme, bench, _, kind in timings.PAIRS:
        assert ("bare" in scheme) == ("bare" in bench) == (kind == "bare against bare")


def test_the_prose_states_what_the_code_does():
    """REPLICATION.md's hand-written sentences that state a fact (issue 29 item 12): each is either
    rendered from the value the code applies, or checked here against the code.

    - the `pipeline` scheme's additions to the seed (on/off hover starts, extrapolation, tail
      polish) are exactly the three settings the bare row turns off;
    - `sensitivity/p_max=1` is the same computation as `seed-k4/pipeline` (same cache key);
    - the sweep table in REPLICATION.md carries no wall time (they are quoted in TIMINGS.md only);
    - the fairness table's "silent" threshold, the fewest timing runs and the tie rule of the
      overview's win counts are the code's."""
    from replication import report
    from replication.claims import TIE
    from replication.common import cache_key, seed_scenario
    from replication.run_seed import BARE, SETTINGS
    from replication.run_sensitivity import runs
    from replication.timings import MIN_RUNS
    from tpc.model.checker import SILENT_RATE_BPS_HZ

    template = (REPO_ROOT / "replication" / "REPLICATION.md.in").read_text()
    sentence = template.split("The `pipeline` scheme", 1)[1].split("the bare row runs it with all three off", 1)[0]
    named = set(re.findall(r"`(\w+)`", sentence))
    bare, full = BARE.to_dict(), SETTINGS.to_dict()
    differ = {k for k in full if bare[k] != full[k]}
    assert named == differ == {"hover_on_off_starts", "extrapolate", "power_polish_steps"}
    assert not any(bare[k] for k in differ) and all(full[k] for k in differ)

    assert "such as `sensitivity/p_max=1` and `seed-k4/pipeline`, is copied" in template
    base = seed_scenario()
    changes = dict(runs())["sensitivity/p_max=1"]
    assert cache_key(base.replace(**changes), SETTINGS, "pipeline") == cache_key(base, SETTINGS, "pipeline")

    numbers = json.loads((REPO_ROOT / "replication" / "numbers.json").read_text())
    assert "wall" not in report._table("sweep", numbers).lower()

    doc = (REPO_ROOT / "REPLICATION.md").read_text()
    assert f"below {SILENT_RATE_BPS_HZ:g} bit/s/Hz" in doc
    assert f"at least {MIN_RUNS} runs" in doc.replace("\n  ", " ")
    assert doc.count(f"by more than {100 * TIE:.1f}%") >= 2 and numbers["rules"]["tie"] == TIE
    assert not re.search(r"lower on\s+\d", doc)  # a loss is always said with its threshold


def test_fig2_legend_says_when_a_uav_never_transmits():
    """Fig. 2's legend names the point of a UAV that transmits in no slot for what it is (issue 29
    item 12): "never transmits; held at" when it stays put over the hover slots, "never transmits;
    at slot m" when it moves, and "hover" for a UAV that transmits; computed from the powers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from replication.captions import hover_words
    from tests.helpers import hover_at_start, tiny
    from tpc.viz import plots

    sc = tiny(K=2, N=5)
    q, p = hover_at_start(sc)
    p[1] = 0.0
    m = 2
    assert hover_words(sc, q, p, m) == ["hover", "never transmits; held at"]
    q[0, 1, 3] += 5.0
    assert hover_words(sc, q, p, m) == ["hover", "never transmits; at slot m"]
    p[1, 4] = sc.p_max_w
    assert hover_words(sc, q, p, m) == ["hover", "hover"]
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    plots._draw_trajectory(ax, sc, q, "t", q[:, :, m], ["hover", "never transmits; held at"])
    labels = ax.get_legend_handles_labels()[1]
    plt.close(fig)
    assert labels[0].startswith("UAV 1, hover (") and labels[1].startswith("UAV 2, never transmits; held at (")


@pytest.mark.slow
def test_sweep_power_only_rows_match_the_current_definition():
    """The `power-only` rows of monte-carlo-k4 that REPLICATION.md quotes are what today's
    `power-only` computes: the lowest draws, re-solved from the table's own scenario."""
    import pandas as pd

    from replication.sweep_numbers import MC, POWER_ONLY_RECHECK, TABLE
    from tpc.schemes.pipeline import solve
    from tpc.model.scenario import Scenario

    df = pd.read_parquet(TABLE)
    rows = df[(df["sweep"] == MC) & (df["scheme"] == "power-only") & (df["status"] == "ok")].sort_values("draw")
    assert len(rows) >= POWER_ONLY_RECHECK
    for _, r in rows.head(POWER_ONLY_RECHECK).iterrows():
        sol = solve(Scenario(**json.loads(r["scenario_json"])), scheme="power-only")
        assert sol.average_sum_rate_bps_hz == pytest.approx(r["sbar_bps_hz"], rel=RTOL), int(r["draw"])


@pytest.mark.slow
def test_sweep_fairness_rows_match_the_current_code():
    """The fairness-k4 rows REPLICATION.md's price of fairness quotes are what today's code
    computes: the lowest draw under max-min and under proportional fairness, re-solved by the
    default scheme from the table's own scenario, give the same objective value, smallest rate
    and S-bar (the sweep's objective stage from its own sum-rate answer)."""
    import pandas as pd

    from replication.sweep_numbers import FAIR, TABLE
    from tpc.model.checker import evaluate_objective
    from tpc.model.objective import Objective
    from tpc.model.scenario import Scenario
    from tpc.schemes.pipeline import solve

    df = pd.read_parquet(TABLE)
    rows = df[(df["sweep"] == FAIR) & (df["scheme"] == "joint") & (df["status"] == "ok")]
    assert set(rows["objective"]) == {"sum", "max-min", "proportional"}
    for kind in ("max-min", "proportional"):
        r = rows[rows["objective"] == kind].sort_values("draw").iloc[0]
        sol = solve(Scenario(**json.loads(r["scenario_json"])), objective=Objective(kind))
        ev = evaluate_objective(sol.check, Objective(kind))
        assert ev.value == pytest.approx(r["objective_value"], rel=RTOL), (kind, int(r["draw"]))
        assert float(ev.average_rates_bps_hz.min()) == pytest.approx(r["min_rate_bps_hz"], rel=RTOL), kind
        assert sol.average_sum_rate_bps_hz == pytest.approx(r["sbar_bps_hz"], rel=RTOL), kind
