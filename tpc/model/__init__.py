"""The model layer: the problem as stated in docs/tpc-model.md §1-§3 and the neutral data the layers
pass to each other. The validated scenario, the objective, the settings and their table, rates and
residuals in SI units, the exact checker, the ``Block`` of free slots, the ``Solution`` and the
``Observer`` protocol (docs/architecture.md, tpc.dev.layers.LAYERS)."""
