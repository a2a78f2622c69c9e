"""tpc.schemes.registry: the one registry of schemes and baselines (issue 28, item 2)."""

from __future__ import annotations

import pytest

from tests.helpers import REPO_ROOT
from tpc.core.errors import InputError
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


def test_a_scheme_whose_extra_is_missing_says_what_to_install():
    ghost = schemes.Scheme("ghost", "needs a module nobody has", "tpc.schemes.pipeline:run_pipeline",
                           baseline=True, extra="ghosts", extra_module="tpc_test_module_that_is_not_installed")
    assert not ghost.available
    with pytest.raises(schemes.MissingExtraError) as err:
        ghost.solver()
    assert str(err.value) == ("scheme 'ghost' needs the optional extra 'ghosts' (tpc_test_module_that_is_not_installed "
                              "is not installed): pip install '.[ghosts]'")
    assert isinstance(err.value, InputError)  # bad input: exit 2


def test_a_record_names_its_function_and_resolves_it_on_use():
    from tpc.schemes import pipeline

    assert schemes.get("pipeline").solver() is pipeline.run_pipeline
    own = schemes.Scheme("own", "a function itself", pipeline.run_seed)
    assert own.available and own.solver() is pipeline.run_seed
    for name in SCHEMES_ALL:
        record = schemes.get(name)
        assert record.name == name and isinstance(record.run, str) and record.run.startswith("tpc.schemes.")


def test_unknown_names_are_one_line_with_the_known_ones():
    for bad in ("", "Joint", 3, None):
        with pytest.raises(schemes.UnknownSchemeError) as err:
            schemes.get(bad)
        text = str(err.value)
        assert "\n" not in text and text.endswith(f"(known: {', '.join(SCHEMES_ALL)})")
    assert "did you mean 'joint'" in str(pytest.raises(schemes.UnknownSchemeError, schemes.get, "Joint").value)


def test_the_derived_lists_follow_the_records():
    assert schemes.own_time() == tuple(n for n in SCHEMES_ALL if n not in ("initial", "orthogonal"))
    assert set(schemes.baselines()) | {"joint", "pipeline", "seed"} == set(SCHEMES_ALL)
    text = schemes.help_text()
    assert text.count("; needs the extra ") == 1 and all(f"{n} (" in text for n in SCHEMES_ALL)
    for name in SCHEMES_ALL:
        r = schemes.get(name)
        assert not (r.ablation and r.own_objective)  # an ablation's sum answer is valued as it is
        assert r.baseline or not r.starts_from_pipeline  # only comparison points start from the pipeline
