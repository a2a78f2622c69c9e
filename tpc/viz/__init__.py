"""The pictures layer: what a result looks like. Figures and ``tpc plot``'s page, the Rerun recording
observer, and the UAV colours they share (docs/architecture.md, tpc.dev.layers.LAYERS)."""
