"""Issue 28's target: no module of tpc/ above 500 lines.

The modules still above it are listed in :data:`ABOVE_500`, each with who is splitting it; the list
only shrinks: a listed module that is no longer above 500 lines fails (remove its entry), and so
does a module above 500 lines that is not listed, or a listed one that was not above it when the
list was made (:data:`ABOVE_500_AT_THE_START`).
"""

from __future__ import annotations

from tests.helpers import REPO_ROOT

#: The most lines a module of tpc/ may have.
MAX_LINES = 500

#: The modules of tpc/ (paths relative to it) still above MAX_LINES, and who splits them.
ABOVE_500 = {
    "conic/clarabel_direct.py": "issue 28, being split",
    "conic/subproblem.py": "issue 28, being split",
    "viz/recording.py": "issue 28, being split",
    "model/settings.py": "issue 28, being split",
    "schemes/joint.py": "issue 28, being split",
    "run/parallel.py": "issue 28, the coordinator's",
}

#: The modules above MAX_LINES when this test was written (tpc/cli.py, 735 lines, and
#: tpc/io/outputs.py, 504, were split by then): ABOVE_500 may only drop entries of it.
ABOVE_500_AT_THE_START = frozenset({"conic/clarabel_direct.py", "conic/subproblem.py", "viz/recording.py",
                                    "model/settings.py", "schemes/joint.py", "run/parallel.py"})


def _lines() -> dict[str, int]:
    root = REPO_ROOT / "tpc"
    return {f.relative_to(root).as_posix(): len(f.read_text(encoding="utf-8").splitlines())
            for f in sorted(root.rglob("*.py"))}


def test_no_module_of_the_package_is_above_500_lines():
    lines = _lines()
    assert "cli/__init__.py" in lines and "cli.py" not in lines  # the command line is a package
    too_long = {name: n for name, n in lines.items() if n > MAX_LINES and name not in ABOVE_500}
    assert not too_long, f"above {MAX_LINES} lines: {too_long}; split them (issue 28)"


def test_the_allow_list_only_shrinks():
    lines = _lines()
    assert set(ABOVE_500) <= ABOVE_500_AT_THE_START, sorted(set(ABOVE_500) - ABOVE_500_AT_THE_START)
    stale = {name: lines.get(name) for name in ABOVE_500 if lines.get(name, 0) <= MAX_LINES}
    assert not stale, f"no longer above {MAX_LINES} lines (or gone): {stale}; remove them from ABOVE_500"
