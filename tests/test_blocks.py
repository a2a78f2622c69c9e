"""replication.blocks.run_sections: the JSON of a measurement module keeps, per section, the
commit, and the highest 1-minute load average seen at any save of the section's run (a long run's
walls are only as good as the load they were taken at)."""

from __future__ import annotations

import json

from replication import blocks


def test_run_sections_records_each_sections_peak_load(tmp_path, monkeypatch):
    loads = iter([(3.0, 1, 1), (5.5, 1, 1), (2.0, 1, 1), (1.0, 1, 1), (0.5, 1, 1)])
    monkeypatch.setattr(blocks.os, "getloadavg", lambda: next(loads))
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"old": 1, "peak_load": {"old": 9.0, "long": 99.0}}))

    def long(save):  # saves twice itself (as a per-layout save does), then once at the end
        save("long", [1])
        save("long", [1, 2])
        return [1, 2, 3]

    sections = {"long": long, "short": lambda: "s"}
    written = []
    blocks.run_sections("t", path, sections, written.append, [], call=lambda name, fn, save: fn(lambda n, v: save(n, v))
                        if name == "long" else fn())
    data = json.loads(path.read_text())
    assert data["long"] == [1, 2, 3] and data["short"] == "s" and data["old"] == 1
    assert data["peak_load"] == {"old": 9.0, "long": 5.5, "short": 1.0}  # this run's peak, not the stored 99
    assert data["load"] == [1.0, 1, 1] and written and written[-1]["short"] == "s"
