"""replication/bench_certify.py: the BENCHMARKS.md certificates block rendered from its numbers."""

from __future__ import annotations


def test_bench_block_renders_its_verdicts_from_the_numbers():
    """replication/bench_certify.py: the BENCHMARKS.md block's verdicts come from the JSON."""
    from replication import bench_certify as bc

    def power(share, within=81):
        return {"limited_by": "tolerance", "time_s": share * 10.0, "boxes": 1, "distinct_slots": 5,
                "objective_upper_bps_hz": 12.0, "objective_best_bps_hz": 11.9, "objective_returned_bps_hz": 11.9,
                "slots_within_tol": within, "slots": 81, "largest_slot_gap_bps_hz": 0.01,
                "largest_slot_gain_bps_hz": 0.5, "solve_s": 10.0, "time_share": share}

    def bound(gap):
        return {"upper_bps_hz": 11.9 * (1 + gap), "achieved_bps_hz": 11.9, "gap": gap, "relaxed_best_bps_hz": 12.0,
                "limited_by": "time_limit", "time_s": 600.0, "boxes": 9, "instances": 1, "instance_slots": [1],
                "instance_upper_bps_hz": [12.5], "instance_best_bps_hz": [12.0], "instance_count": [81],
                "instance_open_boxes": [3], "widest_instance_slot": 1, "time_limit_s": 600.0}

    data = {"date": "2026-12-20", "seed_k4": {"K": 4, "slots": 81, "sbar": 11.9, "power": power(0.05),
                                              "bound": bound(0.04)},
            "layouts": [{"K": 4, "seed": 1, "sbar": 5.0, "power": power(0.2, within=80), "bound": bound(0.1)},
                        {"K": 8, "seed": 2, "sbar": 5.0, "power": power(0.5), "bound": bound(0.3)}]}
    text = "\n".join(bc.render_block(data))
    assert "power certificate <= 10% of the solve at K = 4: met (0.050)" in text
    assert "S-bar gap <= 5%: met (4.0%), stretch 2%: NOT met" in text
    assert "| 4 | 1 | 80/81 | 0.5 | 0.200 | tolerance | 10% / 10% / 10% | time_limit 1 | 600 s |" in text
    assert "certify <= 10% of the solve at K = 4: NOT met; <= the solve at K = 8: met" in text
    doc = "# Benchmarks\n\nother\n\n" + text + "\n\ntail\n"
    assert bc.strip(doc).count("other") == 1 and bc.BEGIN not in bc.strip(doc)
