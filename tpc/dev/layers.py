"""The layers of ``tpc/`` and the check that imports go one way (issue 28).

:data:`LAYERS` lists the layers bottom to top; a module may import modules of its own layer or a
lower one, never a higher one. Every import counts: module level, inside functions (lazy), under
``if TYPE_CHECKING:`` (typing), ``from tpc import x`` resolved to the submodule ``tpc.x``. Every
module of the package must belong to exactly one layer, so a new module cannot slip past the
rule. docs/architecture.md's layer table is tested against this list (tests/test_layers.py).

    python -m tpc.dev.layers            # the layer graph; exit 1 and one line per upward import
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

#: (layer, its packages), bottom to top. An entry ending in ".*" is a package and every module in
#: it; each layer below the entry points is one or two folders of tpc/, so the folders are the
#: layers. The package root ``tpc`` (its lazy public names reach up to the schemes) is an entry point.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("tpc.core.*",)),
    ("model", ("tpc.model.*",)),
    ("processes", ("tpc.run.*",)),
    ("one convex step", ("tpc.conic.*",)),
    ("algorithms", ("tpc.algorithms.*",)),
    ("I/O", ("tpc.io.*",)),
    ("pictures", ("tpc.viz.*",)),
    ("schemes", ("tpc.schemes.*", "tpc.certify.*")),
    ("sweeps", ("tpc.sweep.*",)),
    ("entry points", ("tpc", "tpc.__main__", "tpc.cli.*", "tpc.dev.*")),
)

PACKAGE_ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Upward:
    """One import from a lower layer into a higher one."""

    module: str
    line: int
    imported: str
    layer: str
    imported_layer: str

    def __str__(self) -> str:
        return (f"{self.module}:{self.line} ({self.layer}) imports {self.imported} ({self.imported_layer}), "
                "a higher layer: move the shared code down or the import up (tpc.dev.layers.LAYERS)")


def modules(root: Path = PACKAGE_ROOT) -> dict[str, Path]:
    """Every module of the package at ``root`` (a folder named ``tpc``): dotted name -> file."""
    out = {}
    for f in sorted(root.rglob("*.py")):
        parts = (root.name,) + f.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def imports(name: str, path: Path, known: dict[str, Path]) -> list[tuple[int, str]]:
    """(line, module) for every import of a package module in ``path`` (module ``name``), at any
    level: lazy, typing and relative imports included; ``from pkg import sub`` resolves to
    ``pkg.sub`` when that is a module."""
    root = name.split(".")[0]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            if base != root and not base.startswith(root + "."):
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append((node.lineno, sub if sub in known else base))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name == root or a.name.startswith(root + ".")]
    return [(line, mod) for line, mod in found if mod != name and mod in known]


def layer_of(name: str, layers=LAYERS) -> str | None:
    """The layer that lists ``name`` (itself, or a package entry ``pkg.*`` it is in), else None."""
    for layer, members in layers:
        for entry in members:
            if name == entry or (entry.endswith(".*") and (name == entry[:-2] or name.startswith(entry[:-1]))):
                return layer
    return None


def graph(root: Path = PACKAGE_ROOT) -> dict[str, list[tuple[int, str]]]:
    """Module -> its imports of package modules (:func:`imports`), for every module."""
    known = modules(root)
    return {name: imports(name, path, known) for name, path in known.items()}


def check_layers(root: Path = PACKAGE_ROOT, layers=LAYERS) -> tuple[list[str], list[Upward]]:
    """(modules in no layer, upward imports) of the package at ``root``."""
    rank = {layer: i for i, (layer, _) in enumerate(layers)}
    g = graph(root)
    unplaced = sorted(m for m in g if layer_of(m, layers) is None)
    upward = []
    for name, found in sorted(g.items()):
        mine = layer_of(name, layers)
        for line, mod in sorted(set(found)):
            theirs = layer_of(mod, layers)
            if mine is not None and theirs is not None and rank[theirs] > rank[mine]:
                upward.append(Upward(name, line, mod, mine, theirs))
    return unplaced, upward


def main(argv: list[str] | None = None) -> int:
    """Print the layers, each module with the lower-layer modules it imports; exit 1 on a module
    in no layer or an upward import (one line each), else 0."""
    g = graph()
    for layer, _ in LAYERS:
        names = [m for m in g if layer_of(m) == layer]
        print(f"{layer}:")
        for name in names:
            deps = sorted({mod for _, mod in g[name] if layer_of(mod) != layer})
            print(f"  {name}" + (f" -> {', '.join(deps)}" if deps else ""))
    unplaced, upward = check_layers()
    for name in unplaced:
        print(f"error: {name} is in no layer of tpc.dev.layers.LAYERS: add it to one", file=sys.stderr)
    for up in upward:
        print(f"error: {up}", file=sys.stderr)
    return 1 if unplaced or upward else 0


if __name__ == "__main__":
    raise SystemExit(main())
