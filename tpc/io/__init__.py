"""The I/O layer: every byte of a result written to disk. The one module that writes and reads
``result.npz``, claiming a result folder and the ``--out`` files, result folders, ``summary.json`` and
the solver-source hash, and export (docs/architecture.md, tpc.dev.layers.LAYERS)."""
