"""REPLICATION.md from its template and the numbers `make replicate` computed.

The template ``replication/REPLICATION.md.in`` holds the prose; every number comes from
``results/numbers.json`` through a placeholder ``{{dotted.path|format}}`` (e.g.
``{{seed.final_sbar|.3f}}``; list items by index, ``{{sensitivity.0.m}}``) or a generated table
(``{{table:claims}}``, ``{{table:sensitivity}}``, ``{{table:versions}}``). A copy of the numbers is
kept in ``replication/numbers.json`` (committed), and ``tests/test_replication_doc.py`` fails when
REPLICATION.md is not exactly the rendering of the template with those numbers.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

from replication.claims import claims_markdown
from replication.common import REPO, RESULTS

TEMPLATE = REPO / "replication" / "REPLICATION.md.in"
NUMBERS = REPO / "replication" / "numbers.json"
OUTPUT = REPO / "REPLICATION.md"
_PLACEHOLDER = re.compile(r"\{\{([^{}|]+)(?:\|([^{}]+))?\}\}")


def lookup(numbers: dict[str, Any], path: str) -> Any:
    value: Any = numbers
    for part in path.strip().split("."):
        if isinstance(value, list):
            value = value[int(part)]
        elif isinstance(value, dict) and part in value:
            value = value[part]
        else:
            raise KeyError(f"REPLICATION.md.in: no number '{path}' in numbers.json")
    return value


def _yn(b: bool) -> str:
    return "yes" if b else "no"


def _table(name: str, numbers: dict[str, Any]) -> str:
    if name == "claims":
        return claims_markdown(numbers["claims"])
    if name == "claims_default":
        return claims_markdown(numbers["claims_default"], "ours, default scheme")
    if name == "claims_by_scheme":
        rows = ["| # | claim | `pipeline` | `seed` | default |", "|---|---|---|---|---|"]

        def cell(v, rob):
            return f"{v}" + (" (fragile)" if rob == "fragile" else "")

        for r in numbers["claims_by_scheme"]:
            rows.append(f"| {r['number']} | {r['claim']} | {cell(r['pipeline'], r['pipeline_robustness'])} | "
                        f"{cell(r['seed'], r['seed_robustness'])} | {cell(r['default'], r['default_robustness'])} |")
        return "\n".join(rows)
    if name == "symmetry":
        rows = ["| start | what it is | start: asymmetry q (m) / p (W) / S-bar | end: asymmetry, transmitting UAVs (m) | "
                "end: aggregate-rate asymmetry | hover run at the peak rate (slots) | iterations | S-bar |",
                "|---|---|---|---|---|---|---|---|"]
        for r in numbers["symmetry"]["rows"]:
            f = r["form"]
            rows.append(f"| {r['start']} | {r['what']} | {r['start_asymmetry_q_m']:.1f} / {r['start_asymmetry_p_w']:.2f} / "
                        f"{r['start_sbar']:.3f} | "
                        f"{f['asymmetry_q_transmitting_m']:.3g} | {100 * f['asymmetry_rate_rel']:.2f}% | "
                        f"{f['hover_run_slots'] if f['max_on_run'] else 'none'} | {r['iterations']} | {r['sbar']:.4f} |")
        return "\n".join(rows)
    if name == "errata":
        from replication.errata import markdown

        return markdown(numbers["errata"])
    if name == "provenance":
        from replication.provenance import markdown

        return markdown()
    if name == "fairness":
        rows = ["| objective | S-bar (bit/s/Hz) | S-bar given up | average rate per UAV (bit/s/Hz) | smallest | silent UAVs |",
                "|---|---|---|---|---|---|"]
        for r in numbers["fairness"]:
            rates = ", ".join(f"{v:.3f}" for v in r["rates"])
            rows.append(f"| {r['objective']} | {r['sbar']:.4f} | {100 * r['sbar_cost']:.1f}% | {rates} | "
                        f"{r['min_rate']:.3f} | {r['silent']} |")
        return "\n".join(rows)
    if name == "schemes":
        rows = ["| scheme | S-bar (bit/s/Hz) | m | flight-phase SCA subproblems |", "|---|---|---|---|"]
        for r in numbers["default"]["schemes"]:
            m = "-" if r["m"] is None else r["m"]
            rows.append(f"| {r['scheme']} | {r['sbar']:.4f} | {m} | {r['flight_iterations']} |")
        return "\n".join(rows)
    if name == "default_sensitivity":
        rows = ["| run | P_max (W) | N | S-bar seed method | S-bar default | gain | m (seed / default) |",
                "|---|---|---|---|---|---|---|"]
        for r in numbers["sensitivity"]["pairs"]:
            note = "" if r["distinct"] else " (same run as above)"
            rows.append(f"| {r['name']}{note} | {r['p_max_w']:g} | {r['slots']} | {r['seed_sbar']:.3f} | "
                        f"{r['joint_sbar']:.3f} | {100 * r['gain']:+.2f}% | {r['seed_m']} / {r['joint_m']} |")
        return "\n".join(rows)
    if name in ("sensitivity", "sensitivity_default"):
        key = "rows" if name == "sensitivity" else "joint_rows"
        rows = ["| run | P_max (W) | N | m | S-bar initial | S-bar final | hover rate (P_max) | links off | "
                "silent UAVs | UAV 1 waits | start descending together | hover near BS at H_min | "
                "hover / flight slots | distinct |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in numbers["sensitivity"][key]:
            distinct = ("copy of " + r["copy_of"] if r["copy_of"] else
                        "flight phase of " + r["flight_phase_of"] if r["flight_phase_of"] else "yes")
            rows.append(
                f"| {r['name']} | {r['p_max_w']:g} | {r['slots']} | {r['m']} | {r['initial_sbar']:.3f} | "
                f"{r['final_sbar']:.3f} | {r['hover_rate']:.3f} ({r['hover_rate_p_max']:.3f}) | "
                f"{r['links_off']} | {', '.join(map(str, r['silent'])) or '-'} | {_yn(r['uav1_waits_at_altitude'])} | "
                f"{_yn(r['descend_almost_together'])} | {_yn(r['hover_near_bs_at_h_min'])} | "
                f"{r['hover_slots']} / {r['flight_slots']} | {distinct} |")
        return "\n".join(rows)
    if name == "sweep":
        from replication.sweep_numbers import markdown

        return markdown(numbers["sweep"])
    if name == "fairness_sweep":
        from replication.sweep_numbers import fairness_markdown

        return fairness_markdown(numbers["sweep"])
    if name == "prune_sweep":
        from replication.sweep_numbers import prune_markdown

        return prune_markdown(numbers["sweep"])
    if name == "sweep_commits":
        c = numbers["sweep"].get("commits")
        if not c:
            return "_No sweep table is cached._"
        rows = ["| sweep | rows | computed by commit |", "|---|---|---|"]
        rows += [f"| {r['sweep']} | {r['rows']} | {', '.join(f'`{x}`' for x in r['git_commit'])} |" for r in c]
        return "\n".join(rows)
    if name == "versions":
        rows = ["| component | version | pinned in requirements.lock |", "|---|---|---|"]
        pinned = numbers["versions_pinned"]
        rows += [f"| {k} | {v} | {_yn(pinned[k]) if k in pinned else '(this package)'} |"
                 for k, v in numbers["versions"].items()]
        return "\n".join(rows)
    if name == "settings":
        rows = ["| setting | value |", "|---|---|"]
        rows += [f"| `{k}` | {v} |" for k, v in numbers["settings"].items()]
        return "\n".join(rows)
    raise KeyError(f"unknown table '{name}'")


def render(template: str, numbers: dict[str, Any], table=None) -> str:
    """``template`` with every placeholder filled from ``numbers``; ``table(name, numbers)`` makes
    the generated tables (default: REPLICATION.md's)."""
    table = table or _table

    def sub(match: re.Match) -> str:
        path, fmt = match.group(1).strip(), match.group(2)
        if path.startswith("table:"):
            return table(path[len("table:"):], numbers)
        value = lookup(numbers, path)
        return format(value, fmt) if fmt else str(value)

    return _PLACEHOLDER.sub(sub, template)


def main() -> None:
    numbers_path = RESULTS / "numbers.json"
    numbers = json.loads(numbers_path.read_text())
    shutil.copyfile(numbers_path, NUMBERS)
    OUTPUT.write_text(render(TEMPLATE.read_text(), numbers))
    print(f"report: wrote {OUTPUT.relative_to(REPO)} from {TEMPLATE.relative_to(REPO)} and {NUMBERS.relative_to(REPO)}")


if __name__ == "__main__":
    main()


def rendered_matches(doc: Path = OUTPUT, numbers_file: Path = NUMBERS) -> bool:
    """True when ``doc`` is exactly the template rendered with ``numbers_file``."""
    return doc.read_text() == render(TEMPLATE.read_text(), json.loads(numbers_file.read_text()))
