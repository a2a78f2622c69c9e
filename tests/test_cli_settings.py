"""``tpc settings`` (tpc.cli.settings): every setting with its default, range and unit."""

from __future__ import annotations

from tests.helpers import tpc


def test_settings_command_lists_every_field_with_default_range_and_unit():
    """Item 1: ``tpc settings`` prints every Settings field, its default, range and unit (from
    the one table tpc.model.setting_specs.SPECS); ``--toml`` a [settings] table that loads as the defaults."""
    import tomllib

    from tpc.model.setting_specs import SPECS
    from tpc.model.settings import Settings, defaults

    out = tpc("settings")
    assert out.returncode == 0, out.stderr
    rows = {line.split()[0]: line.split() for line in out.stdout.splitlines() if line and not line.startswith(" ")}
    for name, default in defaults().items():
        assert name in rows, name
        assert SPECS[name].range_text() in out.stdout
        if SPECS[name].unit:
            assert rows[name][-1] == SPECS[name].unit, rows[name]
    toml = tpc("settings", "--toml").stdout
    uncommented = "\n".join(line.split("#")[1].strip() if line.startswith("# ") else line.split("#")[0]
                            for line in toml.splitlines())
    table = tomllib.loads(uncommented)["settings"]
    assert Settings(**table) == Settings() and set(table) == set(SPECS)
