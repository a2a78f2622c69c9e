"""The schemes layer: which algorithm runs in which order, nothing numerical of its own. The one
registry of schemes and baselines, the pipeline and the full-horizon benchmark, the default ``joint``
scheme, the objective stage and the IPOPT and TDMA baselines (docs/architecture.md,
tpc.dev.layers.LAYERS)."""
