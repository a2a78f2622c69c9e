"""Blocks of BENCHMARKS.md that one measurement module owns: the text between its BEGIN and END
markers, replaced by that module's renderer and carried unchanged by every other renderer."""

from __future__ import annotations

import dataclasses
from pathlib import Path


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
    """One module's block: its markers, and :func:`strip`, :func:`carried` and :func:`write` on them."""

    begin: str
    end: str

    def strip(self, doc: str) -> str:
        return strip(doc, self.begin, self.end)

    def carried(self, previous: str | None) -> list[str]:
        """The block as it stands in ``previous`` (BENCHMARKS.md), for the other renderers to keep."""
        return carried(previous, self.begin, self.end)

    def write(self, lines: list[str], doc: Path) -> None:
        write(doc, lines, self.begin, self.end)
