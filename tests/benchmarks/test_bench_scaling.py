"""The scaling grid and the K = 16 run of issue 5, as pytest-benchmarks. Marked ``scaling``: not
in `make test` (CI); run with `make bench-scaling` or `pytest -m scaling tests/benchmarks`.
`make bench` runs the same functions (replication/bench.py) and writes BENCHMARKS.md."""

from __future__ import annotations

import math
import resource

import pytest

from replication.bench import k16, scaling

pytestmark = pytest.mark.scaling


def test_scaling_grid(benchmark):
    """Time per flight iteration over K in {2, 4, 8, 16} x flight slots in {50, 100, 200}: the
    fitted exponents. Sparse cone programs of this shape grow about linearly in slots and
    quadratically in K (K (K - 1) interference cones per slot); cubic or worse would mean the
    sparsity was lost."""
    res = benchmark.pedantic(scaling, rounds=1, iterations=1)
    benchmark.extra_info.update({"exponent_K": res["exponent_K"], "exponent_slots": res["exponent_slots"],
                                 "rows": res["rows"]})
    assert len(res["rows"]) == 12
    assert math.isfinite(res["exponent_K"]) and math.isfinite(res["exponent_slots"])
    assert res["exponent_K"] < 3.0, f"time per iteration grows as K^{res['exponent_K']:.2f}"
    assert res["exponent_slots"] < 2.0, f"time per iteration grows as slots^{res['exponent_slots']:.2f}"


def test_k16_n401_end_to_end(benchmark):
    """A random K = 16, N = 401 layout end to end: checked result, peak memory under 4 GiB (the
    wall time is recorded, not asserted)."""
    res = benchmark.pedantic(k16, rounds=1, iterations=1)
    benchmark.extra_info.update(res)
    assert res["sbar"] > 0.0
    assert res["peak_rss_mib"] < 4096.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0 < 4096.0
