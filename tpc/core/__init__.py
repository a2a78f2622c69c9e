"""The foundation layer: what every layer may use. The error types, the exit-code table and one-line
errors, the one dB/dBm conversion module, the one atomic write and cache key, the typed records of
iterations, loops and stages, a run's overall outcome, Ctrl-C during a native solve, the version.
Imports no other layer (docs/architecture.md, tpc.dev.layers.LAYERS)."""
