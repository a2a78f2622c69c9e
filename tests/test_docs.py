"""docs/scenario-and-sweep-files.md lists exactly what the loaders accept (issue 13 item 6), and
`make help` lines up (item 11).

The accepted sets come from the code: the Scenario dataclass and the scenario parser's field
table, tpc.model.setting_specs.SPECS, and the sweep parser's SWEEP_TABLES / SWEEP_FIELDS / GRID_FIELDS /
DRAW_FIELDS. Documented fields are then used, all at once, in files that must load.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess

import pytest

from tests.helpers import REPO_ROOT, SEED_K4
from tpc.model import scenario as scenario_module
from tpc import sweep as sw
from tpc.model.scenario import FILE_TABLES, Scenario, load_scenario, read_scenario_file
from tpc.model.setting_specs import SPECS
from tpc.model.settings import defaults, toml_value

DOC = REPO_ROOT / "docs" / "scenario-and-sweep-files.md"
TEXT = DOC.read_text(encoding="utf-8")


def documented_tables() -> dict[tuple[str, str], list[list[str]]]:
    """(section, table heading) -> rows of the markdown table under it, cells stripped, the
    first cell without its backticks: e.g. ("Scenario files", "[scenario]") -> [["name", "yes", ...]]."""
    out: dict[tuple[str, str], list[list[str]]] = {}
    section = heading = ""
    for line in TEXT.splitlines():
        if line.startswith("## "):
            section, heading = line[3:].strip(), ""
        elif line.startswith("### "):
            heading = line[4:].strip().strip("`")
        elif line.startswith("| `") and heading:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            cells[0] = cells[0].strip("`")
            out.setdefault((section, heading), []).append(cells)
    return out


TABLES = documented_tables()


def names(section: str, heading: str) -> list[str]:
    return [row[0] for row in TABLES[(section, heading)]]


def test_every_scenario_field_is_documented_and_every_documented_one_exists():
    fields = [f.name for f in dataclasses.fields(Scenario) if f.name not in scenario_module.FILE_PARTS]
    parsed = list(scenario_module._SCALAR_FIELDS) + list(scenario_module._ARRAY_FIELDS)
    assert set(fields) == set(parsed)  # the dataclass and the TOML parser agree
    assert sorted(names("Scenario files", "[scenario]")) == sorted(fields)
    required = {k for k, (_, req) in scenario_module._SCALAR_FIELDS.items() if req} | set(scenario_module._ARRAY_FIELDS)
    for row in TABLES[("Scenario files", "[scenario]")]:
        assert row[1] == ("yes" if row[0] in required else "no"), row


def test_settings_table_matches_the_settings_specs():
    rows = {row[0]: row for row in TABLES[("Scenario files", "[settings]")]}
    assert list(rows) == list(SPECS)
    for name, default in defaults().items():
        spec = SPECS[name]
        assert rows[name][1:] == [toml_value(default), spec.range_text(), spec.unit or "-"], rows[name]


def test_every_sweep_field_is_documented_and_every_documented_one_exists():
    assert sorted(names("Sweep files", "[sweep]")) == sorted(sw.SWEEP_FIELDS)
    assert sorted(names("Sweep files", "[grid]")) == sorted(sw.GRID_FIELDS)
    assert sorted(names("Sweep files", "[draw]")) == sorted(sw.DRAW_FIELDS)
    required = {"name", "base", "schemes"}
    for row in TABLES[("Sweep files", "[sweep]")]:
        assert row[1] == ("yes" if row[0] in required else "no"), row
    headings = {h for (sec, h) in TABLES if sec == "Sweep files"} | {"[settings]"}
    assert {f"[{t}]" for t in sw.SWEEP_TABLES} == headings
    assert {f"[{t}]" for t in FILE_TABLES} == {h for (sec, h) in TABLES if sec == "Scenario files"}
    for scheme in sw.SCHEMES:
        assert f"`{scheme}`" in dict((r[0], r[3]) for r in TABLES[("Sweep files", "[sweep]")])["schemes"]


def _toml_blocks(section: str) -> list[str]:
    part = TEXT.split(f"## {section}", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```toml\n(.*?)```", part, re.S)


def test_documented_examples_load(tmp_path):
    (scen_text,) = _toml_blocks("Scenario files")
    path = tmp_path / "doc-scenario.toml"
    path.write_text(scen_text)
    sc, table = read_scenario_file(path)
    assert sc.K == 3 and table == {"sca_max_iter": 50}
    (sweep_text,) = _toml_blocks("Sweep files")
    path = tmp_path / "doc-sweep.toml"
    path.write_text(sweep_text.replace('"../scenarios/seed-k4.toml"', f'"{SEED_K4}"'))
    loaded = sw.load_sweep(path)
    assert loaded.draws == 100 and loaded.settings.sca_max_iter == 50


def test_every_documented_field_is_accepted_at_once(tmp_path):
    """A scenario file with every documented [scenario] field and [settings] name, and a sweep
    file with every documented [sweep], [grid] and [draw] field, load."""
    base = load_scenario(SEED_K4)
    table = base.to_dict() | {"allow_slot_above_bound": False}
    assert set(table) == set(names("Scenario files", "[scenario]"))
    settings = "\n".join(f"{k} = {toml_value(v)}" for k, v in defaults().items())
    scen = tmp_path / "all.toml"
    scen.write_text(Scenario(**table).to_toml() + "\n[settings]\n" + settings + "\n")
    assert read_scenario_file(scen)[0] == base
    grid = {f: [getattr(base, f)] for f in names("Sweep files", "[grid]") if f != "K"}
    grid_text = "\n".join(f"{k} = [{v[0]!r}]" for k, v in grid.items()) + "\nK = [2]"
    sweep = tmp_path / "all-sweep.toml"
    sweep.write_text(f"""[sweep]
name = "every-field"
base = "all.toml"
schemes = ["pipeline"]
objectives = ["sum"]
draws = 2
seed = 3
timeout_s = 60.0

[grid]
{grid_text}

[draw]
bs_square_m = 300.0
start_spacing_m = 30.0
bs_center_m = [100.0, 100.0]

[settings]
sca_max_iter = 5
""")
    loaded = sw.load_sweep(sweep)
    assert len(loaded.tasks()) == 2 and set(loaded.grid) == set(names("Sweep files", "[grid]"))
    assert set(names("Sweep files", "[sweep]")) <= set(sweep.read_text().split("[grid]")[0].replace("=", " ").split())


def test_readme_links_the_file_formats():
    readme = (REPO_ROOT / "README.md").read_text(encoding="utf-8")
    assert "docs/scenario-and-sweep-files.md" in readme


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_make_help_lines_up():
    """Item 11: every target's description starts in the same column (bench-scaling did not)."""
    out = subprocess.run(["make", "-s", "help"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = [line for line in out.stdout.splitlines() if line.strip()]
    assert any("bench-scaling" in line for line in lines)
    columns = {re.match(r"\s*make\s+\S+\s+", line).end() for line in lines}
    assert len(columns) == 1, out.stdout


def test_provenance_is_the_same_everywhere():
    """One provenance section (issue 29 item 3): docs/tpc-model.md §9 and REPLICATION.md's "Data
    availability and provenance" hold replication/provenance.py's text word for word; the authors'
    code is cited with its commit, the readings are labelled, and no statement about that code
    calls it unverifiable or 'reported' in the one place while the other states it as fact."""
    from replication.provenance import CODE_COMMIT, CODE_REPO, markdown

    text = markdown()
    model_doc = (REPO_ROOT / "docs" / "tpc-model.md").read_text(encoding="utf-8")
    section9 = model_doc.split("## 9. ", 1)[1].split("\n## ", 1)[0]
    replication_doc = (REPO_ROOT / "REPLICATION.md").read_text(encoding="utf-8")
    provenance = replication_doc.split("## Data availability and provenance", 1)[1].split("\n## ", 1)[0]
    assert text in section9
    assert text in provenance
    assert CODE_REPO in text and CODE_COMMIT[:10] in text
    assert "conjecture" in text and "reading" in text
    for doc in (section9, provenance, replication_doc):
        assert "is reported" not in doc and "public code" not in doc


def test_citation_cites_every_source_the_provenance_names():
    """CITATION.cff (issue 29 item 12): Shen et al. with volume and pages, the seed report with its
    date and where it comes from, and the authors' repository at the commit the provenance section
    was checked against; the DOI, which could not be verified, is not invented."""
    import yaml

    from replication.provenance import CODE_COMMIT, CODE_REPO

    refs = yaml.safe_load((REPO_ROOT / "CITATION.cff").read_text(encoding="utf-8"))["references"]
    by_type = {r["type"]: r for r in refs}
    shen, seed, code = by_type["article"], by_type["report"], by_type["software-code"]
    assert (shen["volume"], shen["start"], shen["end"], shen["year"]) == (68, 843, 858, 2020)
    assert "doi" not in shen and "not verified" in shen["notes"]
    assert (seed["year"], seed["month"]) == (2019, 7) and seed["url"] == CODE_REPO
    assert "3e57de1" in seed["notes"]
    assert code["repository-code"] == CODE_REPO and code["commit"] == CODE_COMMIT


def test_sweep_report_columns_are_documented():
    """Issue 27, item 5: the summary.csv table of docs/scenario-and-sweep-files.md lists exactly
    tpc.sweep.report.SUMMARY_COLUMNS, in order."""
    from tpc.sweep.report import SUMMARY_COLUMNS

    assert names("Sweep reports", "summary.csv") == list(SUMMARY_COLUMNS)


def test_readme_costs_block_is_the_rendering_of_costs_json():
    """Issue 27, item 7: README's measured costs of --record and of a sweep task's process are
    rendered by replication/costs.py from replication/costs.json, never typed."""
    import json

    from replication import costs

    block = costs.block_of((REPO_ROOT / "README.md").read_text())
    data = json.loads(costs.COPY.read_text())
    assert block == costs.render(data)
    assert data["runs"] >= 3 and len(data["record"]["record"]["wall_s"]) == data["runs"]
    assert len(data["task_start"]["noop_s"]) >= 5
