"""BENCHMARKS.md against its stored data (replication/blocks.py): results/bench/ is tracked, every
block of the document is owned by one measurement module, and each block whose data is stored is
exactly what that data renders to; the blocks without stored data are the declared ones."""

from __future__ import annotations

import importlib
import json
import re
import shutil
import subprocess

import pytest

from replication import blocks
from tests.helpers import REPO_ROOT


def _owner(name: str):
    return importlib.import_module(f"replication.{name}")


def test_the_benchmarks_data_folder_is_not_ignored_by_git():
    if shutil.which("git") is None or not (REPO_ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    probe = blocks.DATA.relative_to(REPO_ROOT) / "any.json"
    ignored = subprocess.run(["git", "check-ignore", "-q", str(probe)], cwd=REPO_ROOT).returncode == 0
    assert not ignored, f"{probe.parent} must be tracked: BENCHMARKS.md is rendered from it"
    other = subprocess.run(["git", "check-ignore", "-q", "results/seed-k4/summary.json"], cwd=REPO_ROOT).returncode
    assert other == 0, "the rest of results/ (make replicate's outputs) stays untracked"


def test_every_block_of_the_document_has_one_owner_whose_data_lives_in_the_tracked_folder():
    doc = blocks.BENCHMARKS.read_text()
    owners = {name: _owner(name) for name in blocks.OWNERS}
    for name, mod in owners.items():
        assert mod.JSON.parent == blocks.DATA, name
        assert mod.BLOCK.begin in doc and mod.BLOCK.end in doc, f"{name}: its block is not in BENCHMARKS.md"
    begins = set(re.findall(r"<!-- [^>]*: begin[^>]*-->", doc))
    assert begins == {mod.BLOCK.begin for mod in owners.values()}


@pytest.mark.parametrize("name", blocks.OWNERS)
def test_a_block_with_stored_data_is_its_render(name):
    mod = _owner(name)
    if not mod.JSON.is_file():
        assert name in blocks.UNBACKED, f"{name}: {mod.JSON.name} is missing from {blocks.DATA}"
        pytest.skip(f"{name}: no stored data (replication.blocks.UNBACKED)")
    assert name not in blocks.UNBACKED, f"{name}: its data is stored now; take it out of UNBACKED"
    doc = blocks.BENCHMARKS.read_text()
    assert mod.BLOCK.carried(doc)[1:] == mod.BLOCK.render(json.loads(mod.JSON.read_text()))


def test_the_render_check_fails_on_a_changed_number(tmp_path):
    """The comparison above can fail: a block whose text differs from its data's render in one
    figure is told apart."""
    block = blocks.MarkedBlock("<!-- t: begin -->", "<!-- t: end -->",
                               lambda d: ["<!-- t: begin -->", f"value {d['v']:.4f}", "<!-- t: end -->"])
    doc = tmp_path / "B.md"
    doc.write_text("# B\n")
    block.write_document({"v": 1.0}, doc)
    assert block.carried(doc.read_text())[1:] == block.render({"v": 1.0})
    assert block.carried(doc.read_text())[1:] != block.render({"v": 1.0001})


def test_make_bench_render_keeps_every_other_modules_block(monkeypatch):
    """replication/bench.py re-rendering its own issue-5 sections keeps every other owner's block
    (replication.blocks.OWNERS) exactly as it stands in BENCHMARKS.md (the issue-5 render itself
    replaced by a stand-in: its data is not stored)."""
    from replication import bench

    monkeypatch.setattr(bench, "_render_issue5", lambda data: ["# Benchmarks (stand-in)"])
    doc = blocks.BENCHMARKS.read_text()
    out = bench.render({key: {} for key in bench.ISSUE5}, doc)
    assert out.startswith("# Benchmarks (stand-in)")
    for name in blocks.OWNERS:
        if name != "bench_quality":
            block = _owner(name).BLOCK
            assert out.count(block.begin) == 1, name
            assert block.carried(out) == block.carried(doc), name
