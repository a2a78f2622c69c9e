"""The one table of the settings (tpc.model.setting_specs.SPECS): it covers every field in order, and
each numeric field's documented range is the range Settings enforces."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tpc.core.errors import SettingsError
from tpc.model.setting_specs import SPECS
from tpc.model.settings import Settings, defaults, table_text


def test_specs_cover_every_field_in_order():
    """One table (SPECS) documents and checks every field; the docstring is written from it."""
    assert list(SPECS) == [f.name for f in dataclasses.fields(Settings)]
    for name, default in defaults().items():
        spec = SPECS[name]
        assert spec.help and spec.range_text()
        assert f"{name}: " in Settings.__doc__ and spec.range_text() in table_text()
        spec.check(name, default)  # every default lies in its documented range


@pytest.mark.parametrize("name", [n for n, s in SPECS.items() if s.kind in (int, float)])
def test_documented_range_is_the_enforced_range(name):
    """Property: each numeric field accepts its closed ends and a value inside, refuses its open
    ends and the values just outside, exactly as range_text() says."""
    spec = SPECS[name]

    def accepted(value) -> bool:
        try:
            Settings(**{name: value})
        except SettingsError:
            return False
        return True

    for end, is_open in ((spec.lo, spec.lo_open), (spec.hi, spec.hi_open)):
        assert accepted(spec.kind(end) if math.isfinite(end) else end) == (not is_open), (end, spec.range_text())
    if spec.kind is int:
        assert not accepted(int(spec.lo) - 1) and not accepted(int(spec.hi) + 1)
        assert accepted(int(spec.lo) + 1)
    else:
        assert not accepted(math.nextafter(spec.lo, -math.inf))
        if math.isfinite(spec.hi):
            assert not accepted(math.nextafter(spec.hi, math.inf))
        assert accepted(spec.lo + (min(spec.hi, spec.lo + 2.0) - spec.lo) / 2)
