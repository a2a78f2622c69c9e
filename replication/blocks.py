"""Blocks of BENCHMARKS.md that one measurement module owns: the text between its BEGIN and END
markers, replaced by that module's renderer and carried unchanged by every other renderer."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from datetime import date
from pathlib import Path
from typing import Any, Callable

#: The document the measurement modules' blocks live in.
BENCHMARKS = Path(__file__).resolve().parents[1] / "BENCHMARKS.md"

#: Where the measurement modules keep their data (one JSON each): tracked in git, so that every
#: block of BENCHMARKS.md can be rendered again from a clone (tests/test_bench_data.py checks that
#: each block with its data stored is that data's render).
DATA = Path(__file__).resolve().parents[1] / "results" / "bench"

#: The modules (``replication.<name>``) that own a block of BENCHMARKS.md; each has ``JSON`` (its
#: data file under :data:`DATA`) and ``BLOCK`` (a :class:`MarkedBlock` with its renderer).
OWNERS = ("bench_quality", "bench_scale", "bench_certify", "bench_steps", "bench_candidates",
          "bench_scale_default", "bench_profile", "bench_objectives", "bench_patience", "bench_objectives_swarm",
          "bench_jump")

#: The blocks whose data is not stored: results/bench/ was not tracked until 2026-12-21, and a
#: fresh checkout of that day had none of it. Each stays as it was rendered then until its module
#: measures it again (``python -m replication.<name>``; it then leaves this list, which the tests
#: check both ways).
UNBACKED = frozenset({"bench_scale", "bench_steps", "bench_candidates",
                      "bench_profile", "bench_patience"})


def strip(doc: str, begin: str, end: str) -> str:
    """``doc`` without the block between ``begin`` and ``end`` (inclusive)."""
    if begin in doc and end in doc:
        a, b = doc.index(begin), doc.index(end) + len(end)
        return (doc[:a].rstrip("\n") + "\n" + doc[b:].lstrip("\n")).rstrip("\n") + "\n"
    return doc


def carried(previous: str | None, begin: str, end: str) -> list[str]:
    """The block as it stands in ``previous`` (a blank line first), for the other renderers to keep."""
    if not previous or begin not in previous or end not in previous:
        return []
    a, b = previous.index(begin), previous.index(end) + len(end)
    return [""] + previous[a:b].split("\n")


def write(doc: Path, lines: list[str], begin: str, end: str) -> None:
    """``doc`` with its block replaced by ``lines`` (which start with ``begin`` and end with ``end``),
    appended at the end."""
    text = strip(doc.read_text(), begin, end) if doc.is_file() else ""
    doc.write_text(text.rstrip("\n") + "\n\n" + "\n".join(lines) + "\n")


@dataclasses.dataclass(frozen=True)
class MarkedBlock:
    """One module's block: its markers and renderer (``render(data) -> lines``), and
    :func:`strip`, :func:`carried` and :func:`write` on them."""

    begin: str
    end: str
    render: Callable[[dict], list[str]] | None = None

    def strip(self, doc: str) -> str:
        return strip(doc, self.begin, self.end)

    def carried(self, previous: str | None) -> list[str]:
        """The block as it stands in ``previous`` (BENCHMARKS.md), for the other renderers to keep."""
        return carried(previous, self.begin, self.end)

    def write(self, lines: list[str], doc: Path) -> None:
        write(doc, lines, self.begin, self.end)

    def write_document(self, data: dict, doc: Path = BENCHMARKS) -> None:
        """BENCHMARKS.md (or ``doc``) with this block rendered from ``data``."""
        self.write(self.render(data), doc)


def run_sections(prog: str, path: Path, sections: dict[str, Callable[..., Any]], write_document: Callable[[dict], None],
                 argv: list[str], call: Callable[..., Any] | None = None) -> None:
    """A measurement module's command line: ``argv`` names sections of ``sections`` to run (all
    without arguments; ``render`` only re-renders). The JSON at ``path`` keeps every other section;
    after each section (and whenever a section calls ``save`` itself, e.g. after every layout) it
    is rewritten with the section's value, the commit it was measured at, the date and the load
    (``load``: at the last save; ``peak_load[section]``: the highest 1-minute load average at any
    save of that section in its run).
    ``call(name, fn, save)`` runs one section (default ``fn()``). Then ``write_document(data)``."""
    from tpc.io.result_folder import git_commit, jsonable

    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.is_file() else {}
    if argv != ["render"]:
        unknown = [n for n in argv if n not in sections]
        if unknown:
            sys.exit(f"{prog}: unknown section(s) {', '.join(unknown)}; known: render, {', '.join(sections)}")
        code = git_commit()
        started: set[str] = set()  # sections this run has saved (their peak load restarts)

        def save(name: str, value: Any) -> None:  # a long run keeps what it measured
            data[name] = value
            data.setdefault("code", {})[name] = code
            data["date"] = date.today().isoformat()
            data["load"] = [round(v, 2) for v in os.getloadavg()]
            peaks = data.setdefault("peak_load", {})  # the highest 1-minute load at any save of the section
            peaks[name] = max(peaks.get(name, 0.0) if name in started else 0.0, data["load"][0])
            started.add(name)
            path.write_text(json.dumps(jsonable(data), indent=2) + "\n")

        for name, fn in sections.items():
            if not argv or name in argv:
                print(f"{prog}: {name}", flush=True)
                save(name, fn() if call is None else call(name, fn, save))
    write_document(data)
