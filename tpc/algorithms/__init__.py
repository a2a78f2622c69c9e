"""The algorithms of the three-step heuristic (model §6) and the full-horizon benchmark."""
