"""Issue 27.6: the API reference (`make docs`, pdoc from the NumPy docstrings) builds clean: no
pdoc warning, no docstring naming something the reference does not document."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import tomllib

from tests.helpers import REPO_ROOT

BUILD = REPO_ROOT / "docs" / "build_api.py"


def _builder():
    spec = importlib.util.spec_from_file_location("build_api", BUILD)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_reference_builds_without_warnings_or_missing_references(tmp_path):
    """`python docs/build_api.py --out DIR` (what `make docs` runs): exit 0, nothing on stderr, a
    page per module of the package, and the docstrings' roles turned into links."""
    proc = subprocess.run([sys.executable, str(BUILD), "--out", str(tmp_path / "api")], capture_output=True,
                          text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert proc.stderr.strip() == "", proc.stderr[-4000:]
    api = tmp_path / "api"
    assert (api / "index.html").is_file()
    for module in ("tpc", "tpc/model/scenario", "tpc/schemes/pipeline", "tpc/viz/plots", "tpc/algorithms/sca",
                   "tpc/sweep/table"):
        assert (api / f"{module}.html").is_file(), module
    plots = (api / "tpc" / "viz" / "plots.html").read_text()
    assert 'href="../io/output_file.html#OutputFile"' in plots  # :class:`tpc.io.output_file.OutputFile`
    assert "Parameters" in plots and "hover_points" in plots


def test_a_broken_reference_fails_the_build(tmp_path, monkeypatch):
    """The check pdoc does not do (it leaves an unknown name as plain text): a role naming a
    tpc object that does not exist, or a bare name the module neither defines nor imports, is a
    problem; one the module imports from tpc is not."""
    import pdoc.doc

    (tmp_path / "tpc_docprobe.py").write_text('''"""Probe."""
from tpc.model.scenario import Scenario


def f():
    """Uses :class:`Scenario`, :func:`tpc.model.scenario.load_scenario`, :func:`no_such_function` and
    :class:`tpc.model.scenario.NoSuchClass`; :class:`numpy.ndarray` is not ours to check."""
''')
    monkeypatch.syspath_prepend(str(tmp_path))
    builder = _builder()
    modules = {name: pdoc.doc.Module.from_name(name) for name in ("tpc_docprobe", "tpc.model.scenario")}
    problems = [p for p in builder.missing_references(modules) if p.startswith("tpc_docprobe")]
    assert len(problems) == 2, problems
    assert any("no_such_function" in p for p in problems) and any("NoSuchClass" in p for p in problems)


def test_make_docs_and_the_pinned_pdoc():
    """`make docs` runs the build; pdoc is pinned exactly in the [docs] extra and in the lock."""
    makefile = (REPO_ROOT / "Makefile").read_text()
    (recipe,) = re.findall(r"^docs:.*\n\t(.*)", makefile, re.M)
    assert "docs/build_api.py" in recipe
    extra = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]["docs"]
    (pin,) = [d for d in extra if d.startswith("pdoc")]
    assert re.fullmatch(r"pdoc==[\d.]+", pin)
    assert pin in (REPO_ROOT / "requirements.lock").read_text().splitlines()
