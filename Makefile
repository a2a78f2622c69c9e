# tpc: a replication package for multi-UAV joint trajectory and power control.
# Needs only python3 and make; everything else is installed into .venv from requirements.lock.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.DEFAULT_GOAL := help
.PHONY: help install replicate plot-figures docs timings test test-fast bench bench-scaling sweep lock clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*## "} \
	  {name[NR] = $$1; text[NR] = $$2; if (length($$1) > w) w = length($$1)} \
	  END {fmt = "  make %-" w "s  %s\n"; for (i = 1; i <= NR; i++) printf fmt, name[i], text[i]}'

$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.lock
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@touch $@

install: $(STAMP) ## create .venv and install the pinned versions

replicate: $(STAMP) ## solve seed-k4 end to end, write results/ and figures/, print the summary (and RELIABILITY.md from the last make test)
	$(BIN)/python -m replication.run_all
	$(BIN)/python -m replication.reliability --write

plot-figures: $(STAMP) ## tpc plot on a test layout for K = 2, 4, 8, 16 (quick cached solves): figures/plot_k*.png
	$(BIN)/python -m replication.fig_plot_layouts

docs: $(STAMP) ## the API reference from the NumPy docstrings (pdoc): build/api/index.html; fails on a warning or a missing reference
	$(BIN)/python docs/build_api.py --out build/api

timings: $(STAMP) ## time the seed-k4 solves (3 fresh runs each; machine-dependent): TIMINGS.md, claim 10
	$(BIN)/python -m replication.timings

test: $(STAMP) ## run the whole test suite (property tests derandomised; no timing asserts), then compare RELIABILITY.md (writes no tracked file)
	$(BIN)/python -m pytest -p no:cacheprovider
	$(BIN)/python -m replication.reliability

test-fast: $(STAMP) ## the test suite without the slow end-to-end tests
	$(BIN)/python -m pytest -p no:cacheprovider -m "not slow and not scaling and not bench"

bench-scaling: $(STAMP) ## the scaling grid, the K=16 run and the speed-up table as pytest-benchmarks, then the issue-16 scale measurements into BENCHMARKS.md (hours on 2 cores; not in make test)
	mkdir -p results/bench && $(BIN)/python -m pytest -p no:cacheprovider -m scaling tests/benchmarks --benchmark-enable --benchmark-json results/bench/pytest-scaling.json
	$(BIN)/python -m replication.bench_scale

bench: $(STAMP) ## the timing asserts (pytest -m bench), then the full benchmarks (overhead, pipeline vs full horizon, scaling, K=16, objectives, the objective stage's patience and its max-min jump, objectives at K = 16, certificates, the issue-26 profile, candidate pruning): results/bench/, BENCHMARKS.md
	$(BIN)/python -m pytest -p no:cacheprovider -m bench tests/benchmarks
	$(BIN)/python -m replication.bench
	$(BIN)/python -m replication.bench_objectives
	$(BIN)/python -m replication.bench_patience
	$(BIN)/python -m replication.bench_jump
	$(BIN)/python -m replication.bench_objectives_swarm
	$(BIN)/python -m replication.bench_certify
	$(BIN)/python -m replication.bench_profile
	$(BIN)/python -m replication.bench_candidates

sweep: $(STAMP) ## Monte-Carlo and K x P_max sweeps on dask (hours on 2 cores; resumable): results/sweep/, figures/sweep_*.png
	$(BIN)/python -m replication.run_sweep

lock: ## re-pin requirements.lock from a fresh resolve of pyproject.toml
	rm -rf .lock-venv && $(PYTHON) -m venv .lock-venv
	.lock-venv/bin/pip install --quiet '.[test,baselines,docs]' setuptools wheel
	.lock-venv/bin/pip freeze --all --exclude tpc --exclude pip > requirements.lock && rm -rf .lock-venv

clean: ## remove the venv and build outputs (keeps committed figures and results/bench/, the benchmarks' data)
	rm -rf $(VENV) recordings build *.egg-info
	find results -mindepth 1 -maxdepth 1 ! -name bench -exec rm -rf {} + 2>/dev/null || true
