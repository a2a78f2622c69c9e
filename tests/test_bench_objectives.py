"""replication.bench_objectives: the BENCHMARKS.md block renders its verdicts from the stored
numbers and is carried when its JSON is missing."""

from __future__ import annotations


def test_bench_block_renders_its_verdicts_and_is_carried():
    """BENCHMARKS.md's issue-24 block from stored numbers: the seed-k4 target lines and one table
    row per objective with the win count; re-rendering replaces the block, the others' text stays."""
    from replication import bench_objectives as bo

    def r(value, wall, ok=True, met=True, sbar=10.0):
        return {"ok": ok, "value": value, "rates": [value, value], "min_rate": value, "sbar": sbar,
                "rates_met": met, "wall_s": wall}

    data = {"date": "2026-12-20", "seed_k4": {"max-min": {"joint": {**r(2.7, 12.0), "stage_s": 9.0},
                                                         "pipeline": r(2.6, 7.0),
                                                         "ipopt": r(2.3, 300.0)}},
            "layouts": [{"K": 2, "seed": 1, "start_wall_s": 1.5, "extra_starts_wall_s": 1.0,
                         "runs": [{"objective": "max-min", "default": {**r(1.0, 5.0), "stage_s": 2.5},
                                   "ipopt": r(1.1, 50.0)},
                                                      {"objective": "sum+min-rate",
                                                       "default": {**r(0.9, 5.0, sbar=3.0), "stage_s": 3.5},
                                                       "ipopt": r(0.9, 50.0, met=False, sbar=4.0)},
                                                      {"objective": bo.MET_LABEL, "default": r(0.9, 4.0, sbar=2.5),
                                                       "ipopt": {**r(0.9, 50.0, met=False, sbar=4.0),
                                                                 "same_as": "sum+min-rate"}},
                                                      {"objective": bo.PENALTY_LABEL,
                                                       "default": {**r(0.9, 4.0, sbar=3.3), "stage_s": 2.0},
                                                       "ipopt": {**r(0.9, 50.0, met=False, sbar=4.0),
                                                                 "same_as": "sum+min-rate"}}]}]}
    text = "\n".join(bo.render_block(data))
    assert "joint start): every UAV served met; min_k R_bar_k >= IPOPT's best met" in text
    assert "end to end <= 10 s NOT met (12.0 s, of it 9.0 s in the objective stage after the scheme's solve)" in text
    assert "end to end <= 10 s met (7.0 s)" in text
    # where the wall goes: max-min's starts 1.5 + 1.0 s against 1/5 of IPOPT's 50 s; the minimum rates' 1.5 s
    assert "| max-min | 1 | 2 s (0.05) | 2 s (0.05) | 50 s | 10 s: within it |" in text
    assert "| sum+min-rate | 1 | 2 s (0.03) | 4 s (0.07) | 50 s | 10 s: within it |" in text
    slow = bo._time_parts_lines([{"start_wall_s": 3.0, "runs": [
        {"objective": "proportional", "default": {**r(1.0, 30.0), "stage_s": 27.0}, "ipopt": r(1.0, 100.0)},
        {"objective": "weighted", "default": {**r(1.0, 30.0), "stage_s": 27.0}, "ipopt": r(1.0, 10.0)}]}])
    assert "| proportional | 1 | 3 s (0.03) | 27 s (0.27) | 100 s | 20 s: the stage would need <= 17 s (1.6x less) |" in slow
    assert ("| weighted | 1 | 3 s (0.30) | 27 s (2.70) | 10 s | 2 s: the start solves alone exceed it: no objective "
            "stage after them can meet the target |") in slow
    assert "| max-min | 0/1 | 5 s / 50 s = 0.10 | 0 | - | wins NOT met; time met |" in text
    assert "| sum+min-rate | 1/1 |" in text and "1/1 / 0/1 | wins met; time met |" in text
    assert f"| {bo.MET_LABEL} | 1/1 | 4 s / 50 s = 0.08 |" in text
    assert ("`objective_met_start` (on by default) on the 1 layouts measured both ways, every minimum rate met in "
            "both: S-bar higher on 1 (largest +20.00%, seed 1)") in text
    # the penalty run: the default's 3.0 against 3.3 without it, the stage's 3.5 s against 2.0 s
    assert ("`objective_penalty_start` (20 by default) on the 1 layouts measured both ways, every minimum rate met in "
            "both: S-bar higher on 0, lower on 1 (largest -9.09%, seed 1), equal on the rest; the stage's time 4 s "
            "against 2 s (1.75x)") in text
    assert "Where the default ends below IPOPT" in text and "max-min: K=2 seed 1 -9.09%" in text
    kept = bo._kept_lines([{"runs": [{"objective": "max-min", "default": {"kept": "whole", "start": "tdma"}},
                                     {"objective": "max-min", "default": {"kept": "half", "start": "sum"}}]},
                           {"runs": [{"objective": "max-min", "default": {"kept": "whole", "start": "tdma"}},
                                     {"objective": "weighted", "default": {}}]}])
    assert "max-min: sum/half 1, tdma/whole 2." in kept[0] and "weighted" not in kept[0]
    doc = "# Benchmarks\n\nother text\n\n" + text + "\n\ntail\n"
    assert bo.strip(doc).count("other text") == 1 and bo.BEGIN not in bo.strip(doc)
    assert bo.carried_block(doc)[1] == bo.BEGIN


def test_ipopt_meets_a_minimum_rate_up_to_its_tolerance():
    """IPOPT's answer counts as meeting a minimum rate short by at most RATES_MET_RTOL relative (the
    margin the default's steps add), not by more, and never when it failed the checker."""
    from replication import bench_objectives as bo
    from tpc.conic.subproblem import MIN_RATE_MARGIN

    assert bo.RATES_MET_RTOL == MIN_RATE_MARGIN[0]

    def run(rates, ok=True):
        return {"objective_spec": {"min_rates_bps_hz": [1.0, 1.0]},
                "default": {"rates_met": True, "sbar": 3.0},
                "ipopt": {"ok": ok, "rates": rates, "rates_met": False, "sbar": 3.5}}

    assert bo._ipopt_met(run([1.0 - 1e-8, 2.5])) and bo._compared("sum+min-rate", run([1.0 - 1e-8, 2.5])) == (3.0, 3.5)
    assert not bo._ipopt_met(run([1.0 - 1e-5, 2.5])) and bo._compared("sum+min-rate", run([0.99, 2.5]))[1] is None
    assert not bo._ipopt_met(run([1.0, 2.5], ok=False))
