"""tpc.schemes.registry: the one registry of schemes and baselines (issue 28, item 2)."""

from __future__ import annotations

import pytest

from tests.helpers import REPO_ROOT
from tpc.schemes import registry as schemes

SCHEMES_ALL = schemes.names()


def test_the_registry_has_every_scheme_and_baseline_once():
    assert set(SCHEMES_ALL) == {"joint", "pipeline", "seed", "full-horizon", "trajectory-only", "power-only",
                                "initial", "orthogonal", "ipopt"}
    assert SCHEMES_ALL[0] == schemes.DEFAULT_SCHEME == "joint"
    for record in schemes.REGISTRY.values():
        assert record.description and "\n" not in record.description
        assert callable(record.solver()) or not record.available  # every "module:function" resolves
    assert schemes.REGISTRY["ipopt"].extra == "baselines"
    assert "casadi" in (REPO_ROOT / "pyproject.toml").read_text().split("baselines = [", 1)[1].split("]")[0]
    assert schemes.baselines() == ("full-horizon", "initial", "trajectory-only", "power-only", "orthogonal", "ipopt")
    with pytest.raises(schemes.UnknownSchemeError, match="unknown scheme 'pipelin'; did you mean 'pipeline'"):
        schemes.get("pipelin")
