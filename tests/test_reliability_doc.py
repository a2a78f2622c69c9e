"""`make test` writes no tracked file (issue 14): replication.reliability only compares
RELIABILITY.md with the run's tallies; `make replicate` rewrites it, and only when it changes."""

from __future__ import annotations

import json

import pytest

from replication import reliability


@pytest.fixture
def paths(tmp_path, monkeypatch):
    results = tmp_path / "results"
    results.mkdir()
    monkeypatch.setattr(reliability, "RESULTS", results)
    monkeypatch.setattr(reliability, "FULL", results / "reliability-full.json")
    monkeypatch.setattr(reliability, "DOC", tmp_path / "RELIABILITY.md")
    return results


def _tally(results, n: int) -> dict:
    data = {"exit_status": 0, "classes": {"[12.1] a class": {"exit 2": n}}}
    (results / "reliability.json").write_text(json.dumps(data))
    return data


def test_check_never_writes_the_document_and_write_only_when_it_changes(paths, capsys):
    doc = reliability.DOC
    data = _tally(paths, 3)
    assert reliability.main([]) == 0
    assert not doc.exists() and "differ" in capsys.readouterr().out
    assert json.loads(reliability.FULL.read_text()) == data  # kept for make replicate
    assert reliability.main(["--write"]) == 0
    assert doc.read_text() == reliability.render(data) and "| [12.1] a class | 3 | exit 2 (3) |" in doc.read_text()
    stamp = doc.stat().st_mtime_ns
    assert reliability.main(["--write"]) == 0 and "up to date" in capsys.readouterr().out
    assert doc.stat().st_mtime_ns == stamp  # same content: not rewritten
    assert reliability.main([]) == 0 and "matches" in capsys.readouterr().out
    _tally(paths, 4)  # a partial or later pytest session: the document is not touched by the check
    assert reliability.main([]) == 0 and doc.read_text() == reliability.render(data)


def test_write_without_a_whole_test_run_leaves_the_document(paths, capsys):
    reliability.DOC.write_text("kept\n")
    assert reliability.main(["--write"]) == 0
    assert reliability.DOC.read_text() == "kept\n" and "left as it is" in capsys.readouterr().out


def test_the_committed_document_is_a_rendering():
    """RELIABILITY.md in the tree has the generator's header (it is written by render, not by hand)."""
    text = (reliability.REPO / "RELIABILITY.md").read_text()
    assert text.startswith(reliability.render({"exit_status": 0, "classes": {}}).splitlines()[0] + "\n")
