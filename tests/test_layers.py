"""The layer rule of tpc/ (issue 28, tpc.dev.layers): every module is in a layer, no import goes
up (lazy and typing imports included), and docs/architecture.md's table is the list."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from tests.helpers import REPO_ROOT
from tpc.dev import layers
from tpc.dev.layers import LAYERS, check_layers, layer_of, modules


def test_every_module_is_in_a_layer_and_no_import_goes_up():
    unplaced, upward = check_layers()
    assert unplaced == [] and upward == [], (unplaced, [str(u) for u in upward])


def test_the_command_prints_the_graph_and_exits_0():
    run = subprocess.run([sys.executable, "-m", "tpc.dev.layers"], capture_output=True, text=True, timeout=120,
                         cwd=REPO_ROOT)
    assert run.returncode == 0, run.stderr
    assert [line[:-1] for line in run.stdout.splitlines() if not line.startswith(" ")] == [name for name, _ in LAYERS]


def _fake_package(tmp_path, files: dict[str, str]):
    root = tmp_path / "tpc"
    for rel, text in {"__init__.py": "", **files}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


FAKE_LAYERS = (("low", ("tpc.low", "tpc.sub.*")), ("high", ("tpc", "tpc.high")))


def test_lazy_typing_relative_and_from_package_imports_going_up_are_found(tmp_path):
    root = _fake_package(tmp_path, {
        "high.py": "import tpc.low\n",
        "low.py": ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from tpc.high import X\n"
                   "def f():\n    from tpc import high\n"),
        "sub/__init__.py": "", "sub/a.py": "from .. import high\n",
    })
    unplaced, upward = check_layers(root, FAKE_LAYERS)
    assert unplaced == []
    found = sorted((u.module, u.line, u.imported) for u in upward)
    assert found == [("tpc.low", 3, "tpc.high"), ("tpc.low", 5, "tpc.high"), ("tpc.sub.a", 1, "tpc.high")]
    assert "a higher layer" in str(upward[0]) and "(low)" in str(upward[0])


def test_a_module_in_no_layer_is_reported(tmp_path):
    root = _fake_package(tmp_path, {"low.py": "", "high.py": "", "stray.py": "import tpc.low\n"})
    unplaced, upward = check_layers(root, FAKE_LAYERS)
    assert unplaced == ["tpc.stray"] and upward == []


def test_a_downward_import_is_allowed(tmp_path):
    root = _fake_package(tmp_path, {"low.py": "", "high.py": "from tpc.low import x\nimport tpc.sub.a\n",
                                    "sub/__init__.py": "", "sub/a.py": "from tpc import low\n"})
    assert check_layers(root, FAKE_LAYERS) == ([], [])


def _doc_rows() -> list[tuple[str, str]]:
    text = (REPO_ROOT / "docs" / "architecture.md").read_text()
    table = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    rows = [line.split(" | ") for line in table.splitlines() if line.startswith("| ") and not line.startswith("| layer")]
    return [(cells[0].strip("| "), cells[1]) for cells in rows]


def test_the_architecture_table_is_the_layer_list():
    rows = _doc_rows()
    assert [name for name, _ in rows] == [name for name, _ in reversed(LAYERS)]
    by_layer: dict[str, set[str]] = {}
    for name in modules():
        by_layer.setdefault(layer_of(name), set()).add(name)
    for name, cell in rows:
        named = set()
        for path in re.findall(r"`(tpc/[\w/]*?(?:\.py|/))`", cell):
            dotted = path.rstrip("/").removesuffix(".py").replace("/", ".").removesuffix(".__init__")
            named.add(dotted)
        # every module the row names is of this layer; every module of the layer is named, or its package is
        assert all(layer_of(m) == name for m in named), (name, sorted(m for m in named if layer_of(m) != name))
        missing = sorted(m for m in by_layer[name] if m not in named
                         and not any(m.startswith(p + ".") for p in named))
        assert not missing, (name, missing)


def test_the_result_file_module_breaks_the_old_checker_results_cycle():
    """Issue 28: checker.py no longer reads result files (tpc.io.result_file does), so the exact
    checker imports no I/O module at any level."""
    g = layers.graph()
    assert not {mod for _, mod in g["tpc.model.checker"]} & {"tpc.io.result_folder", "tpc.io.result_file", "tpc.io.output_claim"}
    assert {mod for _, mod in g["tpc.io.output_claim"]} & {"tpc.model.checker"} == set()


def test_every_module_but_the_entry_points_lives_in_its_layers_folder():
    """Issue 28, item 1: the folders are the layers. Every LAYERS entry below the entry points is a
    package (``tpc.x.*``), and each module of tpc/ but the entry points is in a subpackage that its
    layer lists; no module of those layers sits flat in tpc/."""
    entries = {layer: members for layer, members in LAYERS}
    for layer, members in LAYERS[:-1]:
        assert all(m.endswith(".*") and m.count(".") == 2 for m in members), (layer, members)
    assert LAYERS[-1][0] == "entry points"
    misplaced = []
    for name in modules():
        layer = layer_of(name)
        if layer == "entry points":
            continue
        parts = name.split(".")
        if len(parts) < 2 or f"tpc.{parts[1]}.*" not in entries[layer]:
            misplaced.append((name, layer))
    assert not misplaced, misplaced
    flat = sorted(n for n in modules() if n.count(".") == 1 and (REPO_ROOT / "tpc" / f"{n.split('.')[1]}.py").is_file())
    assert flat == ["tpc.__main__"], flat  # tpc/cli.py is the package tpc/cli/ (issue 28)


def test_no_folder_of_the_package_has_more_than_12_modules():
    """Issue 28's target: no folder of tpc/ with more than 12 modules (``__init__.py`` not counted)."""
    folders = {p.parent for p in (REPO_ROOT / "tpc").rglob("*.py")}
    counts = {str(d.relative_to(REPO_ROOT)): len([f for f in d.glob("*.py") if f.name != "__init__.py"]) for d in folders}
    assert counts and max(counts.values()) <= 12, {d: n for d, n in counts.items() if n > 12}


#: The most lines a module of tpc/ may have (issue 28).
MAX_LINES = 500


def test_no_module_of_the_package_is_above_500_lines():
    """Issue 28's target: no module of tpc/ above 500 lines (the command line is a package)."""
    root = REPO_ROOT / "tpc"
    lines = {f.relative_to(root).as_posix(): len(f.read_text(encoding="utf-8").splitlines()) for f in root.rglob("*.py")}
    assert "cli/__init__.py" in lines and "cli.py" not in lines
    above = {rel: n for rel, n in lines.items() if n > MAX_LINES}
    assert not above, f"above {MAX_LINES} lines: {above}; split them (issue 28)"


#: The files the solver-source hash covered before the move (fd24e68: every tpc/**/*.py whose
#: top-level part was not in the old NON_SOLVER_MODULES), by basename; the move renamed two.
HASHED_BEFORE_THE_MOVE = (
    ["__init__.py"] * 2  # tpc/__init__.py, tpc/algorithms/__init__.py
    + ["assembly.py", "hover.py", "initial.py", "jacobi.py", "pairs.py", "power.py", "sca.py", "segments.py",
       "share.py", "silent.py", "slots.py",  # tpc/algorithms/
       "baselines.py", "block.py", "checker.py", "clarabel_direct.py", "convex.py", "errors.py",
       "forkserver_preload.py", "interrupt.py", "joint.py", "model.py", "objective.py", "objective_stage.py",
       "observe.py", "outcome.py", "parallel.py", "pipeline.py", "records.py", "result_file.py", "results.py",
       "scenario.py", "schemes.py", "scs_direct.py", "settings.py", "solution.py", "steps.py", "subproblem.py",
       "units.py", "version.py"])
RENAMED_BY_THE_MOVE = {"model.py": "rates.py", "schemes.py": "registry.py",
                       "steps.py": "step_solver.py", "convex.py": "cvxpy_backend.py",  # (and issue 28 item 6)
                       "parallel.py": "pool.py",  # tpc/run/pool.py: "parallel" is the flight mode (item 6)
                       "results.py": "result_folder.py",  # tpc/io/: beside result_file.py (item 6, I/O names)
                       "outcome.py": "run_outcome.py"}  # tpc/core/: a run's outcome, not a loop's (item 6)
#: The sweep's hash added tpc/sweep/ (and not tpc/sweep_preload.py, now tpc/sweep/preload.py).
SWEEP_HASHED_BEFORE_THE_MOVE = ["__init__.py", "__main__.py", "cli.py", "driver.py", "isolation.py", "report.py",
                                "spec.py", "table.py", "tasks.py"]


#: Solver modules added after the move (each is hashed like every other solver module).
ADDED_SINCE_THE_MOVE = ("channel.py",  # tpc/model/channel.py (issue 28 item 4)
                        "cores.py",  # tpc/run/cores.py (pool.py, then parallel.py, under 500 lines)
                        "flight.py", "loop.py",  # tpc/schemes/flight.py, tpc/algorithms/loop.py (item 3)
                        "standard_form.py", "attempt.py", "scaling.py",  # tpc/conic/ (issue 28: modules under 500 lines)
                        "setting_specs.py",  # tpc/model/ (the same)
                        "joint_candidate.py",  # tpc/schemes/ (the same)
                        "worker_events.py",  # tpc/run/ (observer events of workers, from joint.py)
                        "durable.py",  # tpc/core/ (was storage.py, not hashed): scenario files are read by its read_toml_bounded
                        "schedulers.py",  # tpc/run/ (the dask-scheduler probe, from pool.py: under 500 lines)
                        "objective_jump.py")  # tpc/schemes/ (the objective stage's max-min jump, issue 24)


def test_the_solver_hash_covers_the_same_files_as_before_the_move():
    """tpc.io.result_folder.NON_SOLVER_MODULES now names paths relative to tpc/; it selects the files the
    old top-level rule selected, plus only the new layer packages' ``__init__.py``, which hold a
    docstring and import nothing (so hashing them cannot change what a cached result means)."""
    import ast

    from tpc.io.result_folder import solver_source_files

    root = REPO_ROOT / "tpc"
    new_inits = [root / p / "__init__.py" for p in ("conic", "core", "io", "model", "run", "schemes")]
    for f in new_inits:
        body = ast.parse(f.read_text()).body
        assert len(body) == 1 and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant), f
    solver = solver_source_files()
    assert set(new_inits) <= set(solver)
    expected = sorted([RENAMED_BY_THE_MOVE.get(n, n) for n in HASHED_BEFORE_THE_MOVE] + list(ADDED_SINCE_THE_MOVE))
    assert sorted(f.name for f in solver if f not in new_inits) == expected
    sweep = sorted(f.name for f in set(solver_source_files(("sweep",))) - set(solver))
    assert sweep == SWEEP_HASHED_BEFORE_THE_MOVE
    assert root / "sweep" / "preload.py" not in solver_source_files(("sweep",))


def test_the_package_is_pyflakes_clean():
    """Issue 28, names: no unused import, variable or ``nonlocal`` in tpc/ (pyflakes, pinned in the
    test extra); an unused name reads as a dependency or a meaning that is not there."""
    run = subprocess.run([sys.executable, "-m", "pyflakes", "tpc"], capture_output=True, text=True, timeout=120,
                         cwd=REPO_ROOT)
    assert run.returncode == 0 and not run.stdout.strip(), run.stdout + run.stderr


def _module_test_files(module) -> tuple[str, str]:
    """The two names a module's own test file may have: tests/test_<module>.py, or
    tests/test_<package>_<module>.py (where the base name is not unique, and for the CLI's commands)."""
    return f"test_{module.stem}.py", f"test_{module.parent.name}_{module.stem}.py"


def test_every_module_has_a_test_file_of_its_own():
    """Issue 28 item 7: tests by module. Every module of tpc/ but the package and entry files
    (``__init__``, ``__main__``) has a test file named for it in tests/ (no allow-list)."""
    tests = {p.name for p in (REPO_ROOT / "tests").glob("test_*.py")}
    missing = [str(m.relative_to(REPO_ROOT)) for m in sorted((REPO_ROOT / "tpc").rglob("*.py"))
               if m.stem not in ("__init__", "__main__") and not set(_module_test_files(m)) & tests]
    assert not missing, f"modules without tests/test_<module>.py (or test_<package>_<module>.py): {missing}"


#: Names issue 28 item 6 retired, old -> new: the module files, and the identifiers no code of
#: tpc/ may spell again (an I/O or outcome module named for what it is, one enum per meaning).
RETIRED_MODULES = {"tpc/core/storage.py": "tpc/core/durable.py", "tpc/core/outcome.py": "tpc/core/run_outcome.py"}
RETIRED_IDENTIFIERS = {"Outcome": "LoopOutcome", "storage": "durable"}
#: The old spellings in text: a dotted module, its path, ``from tpc.core import ...``, the bare enum.
RETIRED_TEXT = re.compile(r"\btpc\.core\.(?:storage|outcome)\b|\bcore/(?:storage|outcome)\.py\b"
                          r"|\bfrom tpc\.core import (?:storage|outcome)\b|\bOutcome\b")


def test_the_retired_io_and_outcome_names_do_not_come_back():
    """Issue 28 item 6, the I/O and outcome near-synonyms: ``tpc.core.storage`` is
    ``tpc.core.durable`` (durable writes, bounded JSON reads, cache keys), the loop's enum
    ``records.Outcome`` is ``records.LoopOutcome`` and the run's ``tpc.core.outcome`` is
    ``tpc.core.run_outcome`` (``RunOutcome``). No file of an old name, no old identifier in tpc/
    (tests.helpers.package_identifiers), and no old spelling in the code, the tests, the
    replication scripts or the documents."""
    from tests.helpers import package_identifiers
    from tpc.core import durable, records, run_outcome

    assert not any((REPO_ROOT / old).exists() for old in RETIRED_MODULES)
    assert all((REPO_ROOT / new).is_file() for new in RETIRED_MODULES.values())
    assert not set(RETIRED_IDENTIFIERS) & package_identifiers()
    assert hasattr(records, "LoopOutcome") and not hasattr(records, "Outcome")
    assert durable.cache_key({"a": 1}) and run_outcome.RunOutcome("ok").outcome == "ok"
    assert records.LoopOutcome.CONVERGED.value == "converged"  # summary.json's strings stay
    this = Path(__file__).resolve()
    texts = [f for folder in ("tpc", "tests", "replication", "docs", "examples") for f in (REPO_ROOT / folder).rglob("*")
             if f.suffix in (".py", ".md", ".in", ".toml") and f.resolve() != this]
    texts += sorted(REPO_ROOT.glob("*.md")) + sorted(REPO_ROOT.glob("*.toml"))
    found = [(str(f.relative_to(REPO_ROOT)), m.group()) for f in texts
             for m in RETIRED_TEXT.finditer(f.read_text(encoding="utf-8"))]
    assert not found, f"old names (issue 28 item 6; use {RETIRED_MODULES}, {RETIRED_IDENTIFIERS}): {found}"


#: A test module importing another test module (``tests.test_x``), in code or in a subprocess's code.
TEST_MODULE_IMPORT = re.compile(r"\b(?:from|import)\s+tests\.test_\w+|\bfrom\s+tests\s+import\s+(?:\w+\s*,\s*)*test_\w+")


def test_no_test_module_imports_another_test_module():
    """Issue 28 item 7: helpers that several test files use live in tests/helpers.py (fixtures in
    tests/conftest.py), not in one test module that the others import (importing a test module
    also collects its tests twice and ties the files together). Every ``tests/**/*.py`` is read as
    text, so an import inside a function or in a subprocess's code counts too."""
    from tests import helpers
    from tpc.model.settings import Settings

    found = [(str(f.relative_to(REPO_ROOT)), m.group()) for f in sorted((REPO_ROOT / "tests").rglob("*.py"))
             for m in TEST_MODULE_IMPORT.finditer(f.read_text(encoding="utf-8"))]
    assert not found, f"import shared helpers from tests.helpers (or use a conftest fixture): {found}"
    assert TEST_MODULE_IMPORT.search("    from tests." + "test_faults import FailStage")  # the rule can fail
    assert TEST_MODULE_IMPORT.search("from tests import " + "helpers, test_joint")
    assert not TEST_MODULE_IMPORT.search("from tests.helpers import tiny")
    assert helpers.CHECK_TOL == Settings().check_tol  # the moved loops' check (crossing_flight) kept its tolerance
