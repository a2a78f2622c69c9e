"""Developer tools: :mod:`tpc.dev.layers` (the layer rule and its check)."""
