"""The processes layer: where work runs, never what it computes. How local worker processes start and
die with their parent, the usable cores, the capped worker counts, the dask-scheduler probe and the
``TaskRunner``; the fork server's preload (docs/architecture.md, tpc.dev.layers.LAYERS)."""
