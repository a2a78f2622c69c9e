"""Shared pytest configuration: the hypothesis profiles (derandomised "ci" by default)."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, deadline=None, max_examples=60, print_blob=True)
settings.register_profile("dev", deadline=None, max_examples=300, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def seed_solution():
    """seed-k4 solved once per test session with default settings (used by the slow tests)."""
    from tests.helpers import seed_k4
    from tpc.schemes.pipeline import solve

    return solve(seed_k4(), scheme="pipeline")


@pytest.fixture(scope="session")
def k4_flight_121():
    """tests.helpers.k4_flight(121), built once per session (about half a second); each module's
    ``flight`` fixture takes a deep copy of its own, so no module sees another's changes."""
    from tests.helpers import k4_flight

    return k4_flight(121)


@pytest.fixture(scope="module")
def flight(k4_flight_121):
    """The flight block of a K = 4, N = 121 layout, its straight-line start and full power (this
    module's own copy of the session's k4_flight(121))."""
    import copy

    return copy.deepcopy(k4_flight_121)


_RELIABILITY: dict[str, dict[str, int]] = {}


@pytest.fixture(scope="session")
def reliability():  # session-scoped: a tally shared by every generated input
    """Tally one tried input of a failure class and its outcome, for RELIABILITY.md: the counts
    are written to results/reliability.json when the session ends."""

    def tally(failure_class: str, outcome: str) -> None:
        per = _RELIABILITY.setdefault(failure_class, {})
        per[outcome] = per.get(outcome, 0) + 1

    return tally


def pytest_sessionfinish(session, exitstatus):
    if not _RELIABILITY:
        return
    import json
    from pathlib import Path

    out = Path(__file__).resolve().parents[1] / "results"
    out.mkdir(exist_ok=True)
    data = {"exit_status": int(exitstatus), "classes": _RELIABILITY}
    from tpc.core.durable import write_text_atomic

    write_text_atomic(out / "reliability.json", json.dumps(data, indent=2, sort_keys=True) + "\n")


# ---- the command line's small solves, shared by the tests of its commands (tests/test_cli*.py) -----------

@pytest.fixture(scope="session")
def solved(tmp_path_factory):
    """The small scenario solved once by ``tpc solve`` (in this process): (scenario file, result folder)."""
    from tests.helpers import CLI_SMALL_TOML as SMALL
    from tpc.cli import main

    d = tmp_path_factory.mktemp("cli")
    scen = d / "small.toml"
    scen.write_text(SMALL)
    assert main(["solve", str(scen), "--out", str(d / "out"), "--quiet", "--max-iter", "10"]) == 0
    return scen, d / "out"


@pytest.fixture(scope="session")
def settings_run(tmp_path_factory):
    """One solve with a [settings] table in the scenario and a --set on top (the cheap scheme)."""
    from tests.helpers import CLI_SMALL_TOML as SMALL
    from tests.helpers import tpc

    d = tmp_path_factory.mktemp("settings-run")
    scen = d / "s.toml"
    scen.write_text(SMALL + "\n[settings]\nsca_max_iter = 1\nhover_max_iter = 3\nextrapolate = false\n")
    proc = tpc("solve", scen, "--out", d / "out", "--scheme", "pipeline", "--set", "hover_max_iter=4",
               "--set", "power_polish_below=inf")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return scen, d / "out", proc


@pytest.fixture
def scenario_file(tmp_path):
    """A K = 2, N = 21 scenario file (tests.helpers.small_toml) for the scheme runs of the command line
    (tests/test_schemes.py, tests/test_cli_compare.py; with tests.helpers.CLI_FAST)."""
    from tests.helpers import small_toml

    path = tmp_path / "s.toml"
    path.write_text(small_toml(slots=21))
    return path


@pytest.fixture
def test_schemes(monkeypatch):
    """Lets a sweep use the failure-injecting schemes of tests/sweep_faults.py (``_test-raise`` etc.)."""
    from tests import sweep_faults
    from tpc import sweep as sw

    monkeypatch.setenv(sw.SCHEME_MODULES_ENV, sweep_faults.MODULE)
