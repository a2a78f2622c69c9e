# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # Reproduce seed-k4
#
# The seed report's scenario (K = 4 UAVs, N = 321 slots), solved with the seed's three-step
# method as this package runs it (`scheme="pipeline"`, default settings: what `make replicate`
# solves for REPLICATION.md), checked against the number REPLICATION.md reports
# (`replication/numbers.json`, written by `make replicate`). A solve takes a few seconds; a
# result that `make replicate` cached in `results/seed-k4/pipeline` of this checkout is reused
# when it was made by the same code (its cache key matches). Run it as a script from anywhere
# (`.venv/bin/python examples/01_reproduce_seed_k4.py`; it writes into `example-output/` of the
# current folder) or open it as a notebook with jupytext.

# %%
import json
from pathlib import Path

import numpy as np

import tpc
from tpc.viz.plots import result_figure

try:
    REPO = Path(__file__).resolve().parents[1]
except NameError:  # a notebook: run from examples/
    REPO = Path.cwd().resolve().parent
OUT = Path("example-output")
OUT.mkdir(exist_ok=True)

scenario = tpc.load_scenario(REPO / "replication" / "scenarios" / "seed-k4.toml")
settings = tpc.Settings()
print(f"{scenario.name}: K = {scenario.K}, N = {scenario.N}, T_s = {scenario.slot_s:.4f} s")

# %% [markdown]
# Reuse the cached replication run if it is the same computation, else solve.

# %%
cached = REPO / "results" / "seed-k4" / "pipeline"
q = p = None
if (cached / "meta.json").is_file():
    import sys

    sys.path.insert(0, str(REPO))
    from replication.common import cache_key

    if json.loads((cached / "meta.json").read_text()).get("key") == cache_key(scenario, settings, "pipeline"):
        from tpc.io.result_folder import load_result

        result = load_result(cached)
        q, p, m = result.q, result.p, result.summary["m"]
        print(f"reused {cached}")
if q is None:
    solution = tpc.solve(scenario, settings, scheme="pipeline")
    q, p, m = solution.q, solution.p, solution.m
    print(f"solved: m = {m} flying slots, hover points (m):\n{np.round(solution.hover.q_h.T, 1)}")

# %% [markdown]
# The exact checker's S-bar (average sum rate over the N slots) against REPLICATION.md's.

# %%
report = tpc.check(scenario, q, p)
reported = json.loads((REPO / "replication" / "numbers.json").read_text())["seed"]
print(f"S-bar {report.average_sum_rate_bps_hz:.4f} bit/s/Hz (REPLICATION.md: {reported['final_sbar']:.4f}), "
      f"m = {m} (REPLICATION.md: {reported['m']}), feasible: {report.ok}")
assert report.ok
assert abs(report.average_sum_rate_bps_hz - reported["final_sbar"]) <= 1e-6 * reported["final_sbar"], \
    "S-bar differs from REPLICATION.md"
assert m == reported["m"]

# %% [markdown]
# The result on one page (what `tpc plot` draws).

# %%
figure = result_figure(scenario, q, p, f"seed-k4, pipeline: S-bar {report.average_sum_rate_bps_hz:.4f} bit/s/Hz",
                       OUT / "seed-k4.png", m=m)
print(f"wrote {figure}")
