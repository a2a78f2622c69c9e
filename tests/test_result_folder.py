"""Result folders (tpc.io.result_folder): written and read back whole (q, p, the scenario, summary.json),
the scenario taken from summary.json or given, a bad summary refused in one line, and permissions
that follow the umask."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import CLI_SMALL_TOML as SMALL
from tests.helpers import REPO_ROOT, small_toml
from tpc.core.errors import InputError, OutputExistsError
from tpc.io.result_folder import SCHEMA_VERSION, SUMMARY_JSON, load_result, read_summary, write_result
from tpc.model.scenario import scenario_from_dict
from tpc.model.settings import Settings


def test_result_folder_follows_the_umask(settings_run):
    """Item 8: the folder is 0755 under umask 022 (mkdtemp's 0700 before), like its files."""
    _, out, _ = settings_run
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~_umask()
    for f in out.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~_umask()


def test_result_folder_follows_a_strict_umask_too(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(SMALL)
    proc = subprocess.run(["sh", "-c", f'umask 077 && "{sys.executable}" -m tpc.cli solve "{scen}" --out '
                           f'"{tmp_path / "o"}" --quiet --scheme pipeline --set sca_max_iter=2'],
                          capture_output=True, text=True, cwd=REPO_ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert stat.S_IMODE((tmp_path / "o").stat().st_mode) == 0o700
    assert stat.S_IMODE((tmp_path / "o" / "summary.json").stat().st_mode) == 0o600


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _stay(scenario_name="results-small"):
    """The stay-at-start solution of the small K = 2, N = 11 scenario (no solve)."""
    import tomllib

    from tpc.schemes.pipeline import stay_at_start

    sc = scenario_from_dict(tomllib.loads(small_toml(scenario_name, slots=11))["scenario"])
    return stay_at_start(sc, Settings(), "pipeline", "")


def test_a_written_result_reads_back_whole(tmp_path):
    sol = _stay()
    folder = write_result(tmp_path / "r", sol)
    assert folder == tmp_path / "r" and sorted(p.name for p in folder.iterdir()) == ["result.npz", SUMMARY_JSON]
    for path in (folder, folder / "result.npz"):
        got = load_result(path)  # the scenario from summary.json
        assert got.npz == folder / "result.npz" and got.scenario == sol.scenario and got.warnings == ()
        np.testing.assert_array_equal(got.q, sol.q)
        np.testing.assert_array_equal(got.p, sol.p)
    summary = read_summary(folder / "result.npz")
    assert summary == json.loads((folder / SUMMARY_JSON).read_text())
    assert summary["schema_version"] == SCHEMA_VERSION and summary["scheme"] == "pipeline"
    assert summary["final_average_sum_rate_bps_hz"] == pytest.approx(sol.average_sum_rate_bps_hz, rel=1e-12)
    with np.load(folder / "result.npz") as z:
        assert json.loads(str(z["scenario_json"][0]))["name"] == "results-small"


def test_an_existing_folder_is_replaced_only_with_overwrite_and_extra_entries_land_in_the_summary(tmp_path):
    sol = _stay()
    folder = write_result(tmp_path / "r", sol)
    with pytest.raises(OutputExistsError):
        write_result(folder, sol)
    write_result(folder, sol, overwrite=True, extra={"benchmark": {"scheme": "full-horizon"}},
                 files={"meta.json": "{}"})
    assert read_summary(folder / "result.npz")["benchmark"] == {"scheme": "full-horizon"}
    assert (folder / "meta.json").read_text() == "{}"
    with pytest.raises(ValueError, match="'notes.txt' is not a file a tpc result folder may hold"):
        write_result(tmp_path / "other", sol, files={"notes.txt": "x"})
    assert not (tmp_path / "other").exists()


def test_a_given_scenario_other_than_the_recorded_one_warns(tmp_path):
    sol = _stay()
    folder = write_result(tmp_path / "r", sol)
    got = load_result(folder, sol.scenario.replace(p_max_w=2.0))
    assert len(got.warnings) == 1 and "p_max_w" in got.warnings[0]
    np.testing.assert_array_equal(got.q, sol.q)


@pytest.mark.parametrize("content, needle", [("[1, 2]", "is not a JSON object"), ("{not json", "cannot be read as JSON"),
                                             ('{"schema_version": 1}', "its 'scenario' is not a valid scenario")])
def test_a_bad_summary_is_one_line_naming_the_file(tmp_path, content, needle):
    folder = write_result(tmp_path / "r", _stay())
    (folder / SUMMARY_JSON).write_text(content)
    with pytest.raises(InputError) as err:
        load_result(folder)
    assert needle in str(err.value) and f"'{folder / SUMMARY_JSON}'" in str(err.value) and "\n" not in str(err.value)


def test_a_bare_npz_needs_its_scenario(tmp_path):
    sol = _stay()
    folder = write_result(tmp_path / "r", sol)
    bare = tmp_path / "copy.npz"
    bare.write_bytes((folder / "result.npz").read_bytes())
    assert read_summary(bare) is None
    with pytest.raises(InputError, match="has no summary.json beside it"):
        load_result(bare)
    np.testing.assert_array_equal(load_result(bare, sol.scenario).p, sol.p)

