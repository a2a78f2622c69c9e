"""Issue 16 scale measurements as pytest-benchmarks (marked ``scaling``: `make bench-scaling`, not
`make test`). `python -m replication.bench_scale` runs the same functions and writes the
"Issue 16: scale" block of BENCHMARKS.md."""

from __future__ import annotations

import math

import pytest

from replication.bench_scale import slots

pytestmark = pytest.mark.scaling


def test_time_per_flight_iteration_against_slots(benchmark):
    """Whole-flight SCA step against one segment sweep at 4 slot counts: fitted slot exponents.
    A segment sweep is a fixed-size subproblem per segment, so its exponent must stay near 1."""
    res = benchmark.pedantic(slots, rounds=1, iterations=1)
    benchmark.extra_info.update(res["exponents"])
    assert len({r["flight_slots"] for r in res["rows"] if r["K"] == 8}) >= 4
    seg = [v for k, v in res["exponents"].items() if "segments" in k]
    assert seg and all(math.isfinite(v) and v < 1.5 for v in seg), res["exponents"]


def test_one_flight_step_centralised_against_parallel(benchmark):
    """The speed-up table's measurement (whole step, red-black sweep, parallel Jacobi step on 1
    and 2 workers, K = 8, 16, 32), side by side in one run: at K = 32 the parallel step on 2
    workers is cheaper than the whole-flight step (ratio, not a time)."""
    from replication.bench_scale import speedup

    res = benchmark.pedantic(speedup, rounds=1, iterations=1)
    rows = {r["K"]: r for r in res["rows"]}
    assert set(rows) == {8, 16, 32}
    big = rows[32]
    assert big["parallel/2"]["wall_per_iter_s"] < big["whole"]["wall_per_iter_s"], big
    benchmark.extra_info.update({f"K={k} whole/parallel2": r["whole"]["wall_per_iter_s"] / r["parallel/2"]["wall_per_iter_s"]
                                 for k, r in rows.items()})
