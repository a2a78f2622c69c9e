"""Build the API reference of ``tpc`` with pdoc (``make docs``): HTML from the NumPy docstrings.

    python docs/build_api.py [--out build/api]

Every module of the package is rendered (``docformat="numpy"``; the Sphinx roles the docstrings
use, ``:func:`x```, ``:class:`tpc.io.output_file.OutputFile```, become links). The build fails (exit 1,
one line per problem on stderr) on any warning pdoc gives (a module that cannot be imported, a
docstring that cannot be parsed, ...) and on any missing reference: a role naming a ``tpc``
object that the reference does not document (pdoc itself leaves such a name as plain text,
silently). ``tests/test_docs.py`` runs this build into a temporary folder, so ``make test`` fails
when a docstring names something that no longer exists.
"""

from __future__ import annotations

import argparse
import pkgutil
import re
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: A Sphinx role in a docstring: :func:`name`, :class:`~tpc.x.Y`, :py:meth:`...`.
ROLE = re.compile(r"(?::py)?:(mod|func|data|const|class|meth|attr|exc|obj):`~?([^`<>]+?)(?:\(\))?`")


def module_names() -> list[str]:
    """``tpc`` and every module and package below it, sorted (not the ``__main__`` modules, which
    run a command when imported)."""
    import tpc

    names = ["tpc"] + [m.name for m in pkgutil.walk_packages(tpc.__path__, prefix="tpc.")]
    return sorted(n for n in names if not n.endswith(".__main__"))


def _objects(module):
    """Every documented object of a pdoc Module, recursively (classes' members too)."""
    for member in module.members.values():
        yield member
        if hasattr(member, "members") and not getattr(member, "kind", "") == "module":
            yield from _objects(member)


def _imported_names(modname: str) -> dict[str, str]:
    """name -> full dotted name of every ``from tpc... import name [as alias]`` in a module's
    source, at any depth (imports inside functions and under TYPE_CHECKING too)."""
    import ast
    import importlib.util

    spec = importlib.util.find_spec(modname)
    if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
        return {}
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    package = modname if spec.submodule_search_locations else modname.rpartition(".")[0]
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative import
                parent = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{parent}.{base}" if base else parent
            for alias in node.names:
                out[alias.asname or alias.name] = f"{base}.{alias.name}"
    return out


def missing_references(all_modules: dict) -> list[str]:
    """Roles naming a ``tpc`` object that ``all_modules`` (name -> pdoc Module) does not hold:
    ``"<where>: <role> <name>"`` for each. A dotted name must resolve as a module, or a module
    plus a qualified name; a bare name must be a member of the class or module it is written in,
    or a name that module imports from ``tpc`` (resolved the same way). Names outside ``tpc``
    (numpy.ndarray, ...) are not checked."""
    from pdoc.render_helpers import possible_sources

    def dotted(name: str) -> bool:
        if name in all_modules:
            return True
        try:
            sources = list(possible_sources(all_modules, name))
        except ValueError:
            return False
        return any(all_modules[mod].get(qual) is not None for mod, qual in sources if mod in all_modules)

    def resolves(name: str, modname: str, module, namespace: str, imported: dict[str, str]) -> bool:
        if name in all_modules:
            return True
        if "." in name:
            return dotted(name) if name.split(".")[0] == "tpc" else True  # outside tpc: not ours to check
        for scope in ([f"{namespace}.{name}"] if namespace else []) + [name]:
            if module.get(scope) is not None:
                return True
        return name in imported and dotted(imported[name])

    problems = []
    for modname, module in sorted(all_modules.items()):
        imported = _imported_names(modname)
        docs = [(modname, "", module.docstring)]
        for obj in _objects(module):
            if obj.taken_from[0] != modname:
                continue  # documented where it is defined
            owner = obj.qualname if obj.kind == "class" else obj.qualname.rpartition(".")[0]
            docs.append((f"{modname}.{obj.qualname}", owner, obj.docstring))
        for where, namespace, text in docs:
            for role, name in ROLE.findall(text or ""):
                if not resolves(name.strip(), modname, module, namespace, imported):
                    problems.append(f"{where}: :{role}:`{name}` names nothing the reference documents")
    return sorted(set(problems))


def build(out: Path) -> list[str]:
    """Render the reference into ``out``; returns the problems (pdoc's warnings, then the missing
    references), empty when the build is clean."""
    import pdoc
    import pdoc.doc
    import pdoc.extract
    import pdoc.render

    sys.path.insert(0, str(ROOT))
    pdoc.render.configure(docformat="numpy", show_source=False, search=True,
                          footer_text="tpc: multi-UAV joint trajectory and power control")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        specs, names = [], set()
        for name in module_names():  # a package without __all__ brings its submodules: name each once
            if name not in names:
                specs.append(name)
                names.update(pdoc.extract.walk_specs([name]))
        pdoc.pdoc(*specs, output_directory=out)
        modules = {name: pdoc.doc.Module.from_name(name) for name in sorted(names)}
        problems = [f"pdoc warning: {str(w.message).splitlines()[0]}" for w in caught
                    if not issubclass(w.category, DeprecationWarning) or "pdoc" in str(w.filename)]
    return problems + missing_references(modules)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "api", help="folder to write (default build/api)")
    args = ap.parse_args(argv)
    problems = build(args.out)
    for line in problems:
        print(f"docs: {line}", file=sys.stderr)
    if problems:
        print(f"docs: {len(problems)} problem(s); the reference in {args.out} is incomplete", file=sys.stderr)
        return 1
    print(f"docs: wrote {args.out / 'index.html'} ({len(module_names())} modules)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
