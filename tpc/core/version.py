"""The package's version (``tpc.__version__``), readable by any module without importing the
package root (which sits in the top layer: :mod:`tpc.dev.layers`)."""

from __future__ import annotations


def package_version() -> str:
    """The installed distribution's version (package metadata); in a source tree that is not
    installed, the version in its ``pyproject.toml`` with ``+source``; else ``0+unknown``."""
    from importlib import metadata

    try:
        return metadata.version("tpc")
    except metadata.PackageNotFoundError:
        pass
    import tomllib
    from pathlib import Path

    try:
        project = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text("utf-8"))
        return f"{project['project']['version']}+source"
    except (OSError, ValueError, KeyError):
        return "0+unknown"
