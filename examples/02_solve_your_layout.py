# ---
# jupyter:
#   jupytext:
#     formats: py:percent
# ---

# %% [markdown]
# # Solve and compare your own layout
#
# A layout of your own (here the README's `my-layout`: K = 3 UAVs starting 30 m apart, their
# BSs 250-330 m away), solved three ways: the seed's method (`pipeline`), the default scheme
# (`joint`), and the default scheme asked for fairness (`max-min`: the smallest UAV average rate
# is maximised). Quick settings (one hover candidate, at most 20 SCA iterations) keep it to
# seconds; drop `settings` for the defaults. Writes a figure per run, a GIF of one and the
# per-slot table of one into `example-output/`.

# %%
from pathlib import Path

import pandas as pd

import tpc
from tpc.io.export import trajectory_table, uav_table
from tpc.model.objective import Objective
from tpc.viz.plots import animation_gif, result_figure
from tpc.model.scenario import Scenario

OUT = Path("example-output")
OUT.mkdir(exist_ok=True)

scenario = Scenario(
    name="my-layout", slots=81, h_min_m=100.0, h_max_m=200.0, v_level_mps=20.0, v_ascend_mps=5.0,
    v_descend_mps=5.0, d_min_m=20.0, p_max_w=1.0, bandwidth_hz=1.0e7, noise_psd_dbm_per_hz=-160.0,
    gain_1m_db=-50.0,
    uav_start_m=[[0, 0, 100], [30, 0, 100], [0, 30, 100]],  # UAV 1, 2, 3: start = end
    bs_m=[[250, 0, 0], [100, 300, 0], [-150, 200, 0]],  # BS 1, 2, 3: UAV k serves BS k
)
# the same as a file: Path("my-layout.toml").write_text(scenario.to_toml()); tpc.load_scenario("my-layout.toml")
settings = tpc.Settings(hover_candidates=1, sca_max_iter=20)

# %% [markdown]
# Three runs. Every trajectory `solve` returns has passed the exact checker.

# %%
runs = {
    "pipeline": tpc.solve(scenario, settings, scheme="pipeline"),
    "joint": tpc.solve(scenario, settings, scheme="joint"),
    "joint, max-min": tpc.solve(scenario, settings, scheme="joint", objective=Objective("max-min")),
}
rows = []
for name, sol in runs.items():
    rep = sol.objective_report
    rows.append({"run": name, "S-bar (bit/s/Hz)": sol.average_sum_rate_bps_hz,
                 "smallest UAV rate": rep.average_rates_bps_hz.min(),
                 **{f"UAV {k + 1}": r for k, r in enumerate(rep.average_rates_bps_hz)},
                 "silent UAVs": ", ".join(map(str, rep.silent_uavs)) or "-", "outcome": sol.outcome.outcome})
    assert sol.check.ok
comparison = pd.DataFrame(rows).set_index("run")
print(comparison.round(4).to_string())

# %% [markdown]
# The sum-rate optimum may leave a UAV nearly silent; max-min trades sum rate for the smallest
# UAV's rate. (The default scheme is at least as good as the pipeline on the sum here.)

# %%
assert comparison.loc["joint, max-min", "smallest UAV rate"] >= comparison.loc["joint", "smallest UAV rate"] - 1e-9
assert comparison.loc["joint", "S-bar (bit/s/Hz)"] >= comparison.loc["joint, max-min", "S-bar (bit/s/Hz)"] - 1e-9

# %% [markdown]
# Figures (what `tpc plot` draws), an animation, and the tables `tpc export` writes.

# %%
for name, sol in runs.items():
    slug = name.replace(", ", "-")
    result_figure(scenario, sol.q, sol.p, f"{scenario.name}, {name}: S-bar {sol.average_sum_rate_bps_hz:.4f}",
                  OUT / f"{slug}.png", m=sol.m if sol.scheme == "pipeline" else None)
best = runs["joint"]
animation_gif(scenario, best.q, best.p, f"{scenario.name}, joint", OUT / "joint.gif")
table = trajectory_table(scenario, best.q, best.p)
table.to_csv(OUT / "joint.csv", index=False)
print(uav_table(scenario, best.q, best.p).to_string(index=False))
sbar = table[table.decision].groupby("slot").rate_bps_hz.sum().mean()
assert abs(sbar - best.average_sum_rate_bps_hz) <= 1e-9 * sbar
print(f"wrote {sorted(p.name for p in OUT.iterdir())}")
