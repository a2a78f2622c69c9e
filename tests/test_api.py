"""The public API (issue 14): the few names a user needs are importable from ``tpc`` itself, and
``python -m tpc`` is the command line."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import tpc
from tests.helpers import REPO_ROOT, small_toml

PUBLIC = {"load_scenario": "tpc.model.scenario", "solve": "tpc.schemes.pipeline", "Settings": "tpc.model.settings",
          "check": "tpc.model.checker", "write_result": "tpc.io.result_folder"}


def test_public_names_are_the_modules_own():
    import importlib

    for name, module in PUBLIC.items():
        assert getattr(tpc, name) is getattr(importlib.import_module(module), name), name
        assert name in tpc.__all__ and name in dir(tpc)
    assert isinstance(tpc.__version__, str) and tpc.__version__
    assert tpc.__doc__ and "solve" in tpc.__doc__
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        tpc.nonsense  # noqa: B018


def test_import_tpc_stays_cheap():
    """``import tpc`` loads no solver (the CLI's start-up and ``tpc check`` depend on it)."""
    code = "import sys, tpc; tpc.__version__; print(sorted(m for m in ('cvxpy', 'clarabel', 'tpc.schemes.pipeline') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_solver_import_leaves_cvxpy_and_highs_until_used():
    """``import tpc.schemes.pipeline`` (and a default Clarabel solve's modules) imports neither CVXPY (the
    reference backend, ~0.6 s) nor scipy.optimize (HiGHS, the objective stage's LP) until used."""
    code = ("import sys, tpc.schemes.pipeline, tpc.schemes.objective_stage, tpc.schemes.baselines; "
            "print(sorted(m for m in ('cvxpy', 'scipy.optimize', 'casadi') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_public_api_end_to_end(tmp_path):
    """load_scenario -> solve -> check -> write_result with names from ``tpc`` only."""
    (tmp_path / "s.toml").write_text(small_toml(slots=21))
    sc = tpc.load_scenario(tmp_path / "s.toml")
    sol = tpc.solve(sc, tpc.Settings(sca_max_iter=10, hover_candidates=1, candidate_workers=1))
    report = tpc.check(sc, sol.q, sol.p)
    assert report.ok and report.average_sum_rate_bps_hz == pytest.approx(sol.average_sum_rate_bps_hz, rel=1e-12)
    folder = tpc.write_result(tmp_path / "out", sol)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["scheme"] == "joint" and summary["m"] == sol.m and summary["m_L"] == sol.m_l


def test_python_dash_m_tpc_is_the_command_line(tmp_path):
    version = subprocess.run([sys.executable, "-m", "tpc", "--version"], capture_output=True, text=True,
                             timeout=120, cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.strip() == f"tpc {tpc.__version__}"
    listing = subprocess.run([sys.executable, "-m", "tpc", "settings"], capture_output=True, text=True,
                             timeout=120, cwd=REPO_ROOT)
    assert listing.returncode == 0 and "sca_max_iter" in listing.stdout
    bad = subprocess.run([sys.executable, "-m", "tpc", "solve"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--out" in bad.stderr


def _tpc_imports(path) -> set[str]:
    """Every tpc module ``path`` imports, at any level (TYPE_CHECKING blocks and functions too)."""
    import ast

    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("tpc"):
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("tpc"))
    return out


def test_no_lower_module_imports_an_upper_one():
    """Issue 14: the records import no tpc module; the algorithms, the observers and the
    recording import neither the solution nor the schemes that compose them, even for typing;
    the joint scheme does not import the pipeline."""
    tpc_dir = REPO_ROOT / "tpc"
    assert _tpc_imports(tpc_dir / "core" / "records.py") == set()
    upper = {"tpc.model.solution", "tpc.schemes.joint", "tpc.schemes.pipeline", "tpc.io.result_folder", "tpc.cli", "tpc.sweep"}
    lower = sorted((tpc_dir / "algorithms").glob("*.py")) + [tpc_dir / "model" / "observe.py", tpc_dir / "viz" / "recording.py"]
    for path in lower:
        assert not (_tpc_imports(path) & upper), (path.name, _tpc_imports(path) & upper)
    assert "tpc.schemes.pipeline" not in _tpc_imports(tpc_dir / "schemes" / "joint.py")
    assert not (_tpc_imports(tpc_dir / "model" / "solution.py") & {"tpc.schemes.joint", "tpc.schemes.pipeline"})
    # the neutral data (block, records, solution) import no algorithm, step or backend
    for name in ("model/block.py", "core/records.py", "model/solution.py"):
        bad = {m for m in _tpc_imports(tpc_dir / name)
               if m.startswith(("tpc.algorithms", "tpc.conic.step_solver", "tpc.conic.subproblem", "tpc.conic.cvxpy_backend", "tpc.conic.clarabel_direct"))}
        assert not bad, (name, bad)


def test_no_module_imports_another_modules_private_names():
    """Issue 14: across tpc/, a module uses another module's public names only (a name shared by
    two modules is public; tests may reach inside)."""
    import ast

    tpc_dir = REPO_ROOT / "tpc"
    found = []
    for f in sorted(tpc_dir.rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("tpc"):
                found += [(str(f.relative_to(tpc_dir)), node.module, a.name) for a in node.names
                          if a.name.startswith("_") and not a.name.startswith("__")]
    assert not found, found


FILE_TABLES = """
[settings]
hover_candidates = 1
sca_max_iter = 3

[objective]
kind = "weighted"
weights = [1.0, 2.0]
"""


def test_a_scenario_files_settings_and_objective_reach_the_api_as_they_reach_the_cli(tmp_path):
    """Issue 27, item 1: ``tpc.solve(tpc.load_scenario(f))`` runs with the file's [settings] and
    [objective], as ``tpc solve f`` does (the same summary.json settings and objective); an
    explicit Settings or objective replaces them."""
    from tpc.cli import main
    from tpc.model.objective import Objective

    scen = tmp_path / "s.toml"
    scen.write_text(small_toml(slots=21) + FILE_TABLES)
    sc = tpc.load_scenario(scen)
    assert sc.settings == tpc.Settings(hover_candidates=1, sca_max_iter=3)
    assert sc.objective == Objective("weighted", (1.0, 2.0))
    api = json.loads((tpc.write_result(tmp_path / "api", tpc.solve(sc)) / "summary.json").read_text())
    assert main(["solve", str(scen), "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    cli = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert api["settings"]["hover_candidates"] == cli["settings"]["hover_candidates"] == 1
    assert api["settings"]["sca_max_iter"] == cli["settings"]["sca_max_iter"] == 3
    assert api["settings"] == cli["settings"] and api["objective"] == cli["objective"]
    assert api["objective"]["kind"] == "weighted"
    # an explicit Settings / objective wins whole (the file's table is not merged into it)
    explicit = tpc.solve(sc, tpc.Settings(hover_candidates=1, sca_max_iter=4), objective=Objective())
    assert explicit.settings.sca_max_iter == 4 and explicit.objective.kind == "sum"
    # the tables survive replace() and to_toml(), and do not change what the scenario is
    assert sc.replace(slots=23).settings == sc.settings and sc == tpc.load_scenario(_plain(tmp_path))
    (tmp_path / "again.toml").write_text(sc.to_toml())
    again = tpc.load_scenario(tmp_path / "again.toml")
    assert again.settings == sc.settings and again.objective == sc.objective


def _plain(tmp_path):
    path = tmp_path / "plain.toml"
    path.write_text(small_toml(slots=21))
    return path


def test_the_package_ships_py_typed():
    """Issue 28: PEP 561's marker is in the package and declared as package data, so type
    checkers read the annotations of an installed tpc."""
    import importlib.resources
    import tomllib

    assert importlib.resources.files("tpc").joinpath("py.typed").is_file()
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())
    assert "py.typed" in project["tool"]["setuptools"]["package-data"]["tpc"]


def test_public_functions_have_numpy_style_docstrings():
    """Every function of the public API (``tpc.__all__``) documents its parameters, what it
    returns and, where it raises on bad input, what it raises, in NumPy style (issue 28 item 6)."""
    import inspect
    import re

    import tpc

    functions = [n for n in tpc.__all__ if inspect.isfunction(getattr(tpc, n))]
    assert {"solve", "check", "load_scenario", "write_result"} <= set(functions)
    for name in functions:
        doc = inspect.getdoc(getattr(tpc, name)) or ""
        sections = set(re.findall(r"^(\w[\w ]*)\n-{3,}$", doc, flags=re.M))
        assert {"Parameters", "Returns"} <= sections, (name, sections)
        params = [p for p in inspect.signature(getattr(tpc, name)).parameters]
        documented = {w for line in re.findall(r"^([\w, ]+?) ?:", doc, flags=re.M) for w in line.split(", ")}
        missing = [p for p in params if p not in documented]
        assert not missing, f"{name}: parameters not in its docstring: {missing}"
