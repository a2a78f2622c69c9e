"""tpc: joint trajectory and power control for multi-UAV interference channels.

``tpc.__version__`` is the installed distribution's version (package metadata); a source tree
that is not installed reports the version in its ``pyproject.toml`` with ``+source``.
"""

from __future__ import annotations


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("tpc")
    except metadata.PackageNotFoundError:
        pass
    import tomllib
    from pathlib import Path

    try:
        project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text("utf-8"))
        return f"{project['project']['version']}+source"
    except (OSError, ValueError, KeyError):
        return "0+unknown"


def __getattr__(name: str) -> str:  # PEP 562: looked up on first use, so importing tpc stays free
    if name == "__version__":
        globals()["__version__"] = version = _version()
        return version
    raise AttributeError(f"module 'tpc' has no attribute {name!r}")


__all__ = ["__version__"]
