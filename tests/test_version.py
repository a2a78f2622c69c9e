"""tpc.core.version: the package's version from its metadata, else from pyproject.toml."""

from __future__ import annotations

import tomllib
from importlib import metadata

from tests.helpers import REPO_ROOT
from tpc.core import version


def _pyproject_version() -> str:
    return tomllib.loads((REPO_ROOT / "pyproject.toml").read_text("utf-8"))["project"]["version"]


def test_the_installed_version_is_the_metadata_s():
    assert version.package_version() == metadata.version("tpc")
    assert metadata.version("tpc") == _pyproject_version()  # the editable install of this tree


def test_a_source_tree_that_is_not_installed_reads_pyproject(monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", missing)
    assert version.package_version() == f"{_pyproject_version()}+source"


def test_without_metadata_or_pyproject_the_version_says_unknown(monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)

    def unreadable(*args, **kwargs):
        raise OSError("no pyproject.toml here")

    monkeypatch.setattr(metadata, "version", missing)
    monkeypatch.setattr(tomllib, "loads", lambda text: {"project": {}})  # a pyproject without a version
    assert version.package_version() == "0+unknown"
    monkeypatch.setattr("pathlib.Path.read_text", unreadable)
    assert version.package_version() == "0+unknown"


def test_the_package_root_says_the_same():
    import tpc

    assert tpc.__version__ == version.package_version()
