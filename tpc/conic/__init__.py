"""The one-convex-step layer: the cone program of one SCA step, built once and handed to a backend.
The backend-neutral descriptions of each step, the direct Clarabel standard form, the SCS and CVXPY
backends on that same program, and the attempt policy, statuses and retries of one step
(docs/architecture.md, tpc.dev.layers.LAYERS)."""
