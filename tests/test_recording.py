"""Rerun recordings (tpc.viz.recording): a small solve recorded, read back and compared with the
solver's own histories (summary.json) and result (result.npz); the rerun CLI accepts the file."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import small_toml, tiny
from tpc.schemes.pipeline import solve
from tpc.io.result_folder import write_result
from tpc.model.settings import Settings

rr = pytest.importorskip("rerun")

from tpc.viz.recording import RerunRecorder  # noqa: E402
from tpc.viz.rerun_layout import SCALARS, STATIC_ENTITIES, stage_slug, timeline_of  # noqa: E402
from tpc.viz.rrd_reader import blueprint_count, read_properties, read_rrd  # noqa: E402

FAST = Settings(sca_max_iter=10, hover_max_iter=20)
SMALL_TOML = small_toml("rec-small")
RERUN = Path(sys.executable).with_name("rerun")


def small_k3_asymmetric():
    """K=3, N=61, V_D != V_A: hover, fpp/m, fpp-back/m, flight and flight-back stages (~3 s)."""
    starts = [[0.0, 0.0, 100.0], [30.0, 0.0, 100.0], [0.0, 30.0, 100.0]]
    bss = [[150.0, 0.0, 0.0], [-50.0, 120.0, 0.0], [100.0, 150.0, 0.0]]
    return tiny(K=3, N=61, uav_start_m=starts, bs_m=bss, name="small-k3-asym", v_descend_mps=3.0)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    sc = small_k3_asymmetric()
    path = d / "run.rrd"
    with RerunRecorder(sc, path, properties={"purpose": "test"}) as rec:
        sol = solve(sc, FAST, rec, scheme="pipeline")
        rec.record_final(sol.q, sol.p, sc.slot_s)
    out = write_result(d / "out", sol)
    summary = json.loads((out / "summary.json").read_text())
    with np.load(out / "result.npz") as z:
        arrays = {k: z[k] for k in z.files}
    rows = read_rrd(path)
    by_entity = defaultdict(list)
    for row in rows:
        by_entity[row.entity].append(row)
    return {"scenario": sc, "solution": sol, "path": path, "summary": summary, "arrays": arrays,
            "rows": rows, "by_entity": by_entity, "stages": rec.stages}


def loops_of(summary):
    """Every LoopResult dict in summary.json, in stage order."""
    return [lp for st in summary["stages"].values() for lp in st.get("loops", [])]


def temporal(by_entity, entity, timeline):
    rows = [r for r in by_entity.get(entity, []) if not r.static]
    assert all(timeline in r.times for r in rows), entity
    return sorted(rows, key=lambda r: r.times[timeline])


def as_f32(x):
    return np.asarray(x, dtype=np.float64).astype(np.float32)


def test_every_stage_of_the_solver_is_recorded(recorded):
    names = [lp["stage"] for lp in loops_of(recorded["summary"])]
    assert {"hover", "flight", "flight-back"} <= set(names)
    assert any(n.startswith("fpp/m=") for n in names) and any(n.startswith("fpp-back/m=") for n in names)
    assert recorded["stages"] == names  # same stages, same order, none extra
    assert stage_slug("fpp/m=101") == "fpp_m101" and stage_slug("flight-back") == "flight_back"


def test_iterations_per_stage_equal_the_solver_histories(recorded):
    """One recorded iterate per observer call: the initial point plus every convex subproblem."""
    by = recorded["by_entity"]
    K = recorded["scenario"].K
    for lp in loops_of(recorded["summary"]):
        slug = stage_slug(lp["stage"])
        expected = [h["iteration"] for h in lp["history"]]
        assert len(expected) == lp["iterations"] + 1
        for k in range(1, K + 1):
            rows = temporal(by, f"world/{slug}/uav/{k}/trajectory", timeline_of(slug))
            assert [r.times[timeline_of(slug)] for r in rows] == expected, lp["stage"]
        anchors = temporal(by, f"world/{slug}/anchors", timeline_of(slug))
        assert len(anchors) == len(expected)
    # every temporal row is on exactly one timeline: no stage's time leaks into another's rows
    assert all(len(r.times) == 1 for r in recorded["rows"] if not r.static)


def test_scalars_equal_the_history_values(recorded):
    """Every scalar at every iteration is the IterationRecord value written to summary.json."""
    by = recorded["by_entity"]
    for lp in loops_of(recorded["summary"]):
        slug = stage_slug(lp["stage"])
        tl = timeline_of(slug)
        for field, name in SCALARS.items():
            want = {h["iteration"]: h[field] for h in lp["history"]
                    if isinstance(h[field], float) and math.isfinite(h[field])}
            rows = temporal(by, f"plots/{slug}/{name}", tl)
            got = {r.times[tl]: r.data["Scalars:scalars"] for r in rows}
            assert got == {i: [v] for i, v in want.items()}, (lp["stage"], field)
        if lp["stage"].startswith("fpp"):  # FPP-SCA: a slack sum for every solved subproblem
            assert len(by[f"plots/{slug}/fpp_slack_m2"]) == lp["iterations"] > 0
            assert f"plots/{slug}/true_objective" not in by
        else:  # rate SCA: the true objective at every iteration, the surrogate after the first
            assert len(by[f"plots/{slug}/true_objective"]) == len(lp["history"])
            assert len(by[f"plots/{slug}/surrogate_objective"]) == lp["iterations"]


def test_last_iterate_of_each_loop_is_its_result(recorded):
    """The last recorded trajectory (and power) of a loop is the loop's final iterate, with anchors."""
    by = recorded["by_entity"]
    for report in recorded["solution"].stages.values():
        for loop in report.loops:
            slug = stage_slug(loop.stage)
            tl = timeline_of(slug)
            for k in range(loop.q.shape[1]):
                last = temporal(by, f"world/{slug}/uav/{k + 1}/trajectory", tl)[-1]
                (strip,) = last.data["LineStrips3D:strips"]
                strip = np.array(strip, dtype=np.float32)  # [T, 3], anchors first and last
                assert strip.shape == (loop.q.shape[2] + 2, 3)
                np.testing.assert_array_equal(strip[1:-1], as_f32(loop.q[:, k, :].T))
                if loop.p is not None:
                    bar = temporal(by, f"plots/{slug}/power/uav{k + 1}", tl)[-1]
                    (tensor,) = bar.data["BarChart:values"]
                    assert tensor["buffer"] == loop.p[k].tolist()  # float64, exact
                else:
                    assert f"plots/{slug}/power/uav{k + 1}" not in by


def test_final_trajectory_equals_result_npz(recorded):
    sc, q, p = recorded["scenario"], recorded["arrays"]["q"], recorded["arrays"]["p"]
    by = recorded["by_entity"]
    T = q.shape[2]
    for k in range(sc.K):
        base = f"world/final/uav/{k + 1}"
        (path_row,) = [r for r in by[f"{base}/path"] if r.static]
        (strip,) = path_row.data["LineStrips3D:strips"]
        np.testing.assert_array_equal(np.array(strip, dtype=np.float32), as_f32(q[:, k, :].T))
        rows = temporal(by, f"{base}/position", "time_s")
        assert len(rows) == T
        times_ns = np.array([r.times["time_s"] for r in rows])
        np.testing.assert_allclose(times_ns, np.arange(T) * sc.slot_s * 1e9, atol=1.0)
        pos = np.array([r.data["Points3D:positions"][0] for r in rows], dtype=np.float32)
        np.testing.assert_array_equal(pos, as_f32(q[:, k, :].T))
        power = [r.data["Scalars:scalars"][0] for r in temporal(by, f"plots/final/power/uav{k + 1}", "time_s")]
        assert power == p[k].tolist()
    total = [r.data["Scalars:scalars"][0] for r in temporal(by, "plots/final/sum_rate_bps_hz", "time_s")]
    np.testing.assert_allclose(np.mean(total[1:-1]), recorded["summary"]["final_average_sum_rate_bps_hz"],
                               rtol=1e-9)
    (bars,) = [r for r in by["plots/final/average_rate_bps_hz"] if r.static]  # who is served
    np.testing.assert_allclose(np.asarray(bars.data["BarChart:values"][0]["buffer"], dtype=float),
                               recorded["summary"]["objective"]["average_rates_bps_hz"], rtol=1e-12)


def test_static_entities_are_logged_exactly_once(recorded):
    sc, by = recorded["scenario"], recorded["by_entity"]
    static_counts = defaultdict(int)
    for row in recorded["rows"]:
        if row.static:
            static_counts[row.entity] += 1
    user = {e: n for e, n in static_counts.items() if not e.startswith("__")}
    assert set(STATIC_ENTITIES) <= set(user)
    assert all(n == 1 for n in user.values()), user
    # per-iteration data is never static; besides the scene, only the final playback has static parts
    assert all(e in STATIC_ENTITIES or e.startswith(("world/final/", "plots/final/")) for e in user), user
    (bs,) = by["world/bs"]
    np.testing.assert_array_equal(np.array(bs.data["Points3D:positions"], dtype=np.float32), as_f32(sc.bs_m))
    assert bs.data["Points3D:labels"] == [f"BS {k + 1}" for k in range(sc.K)]
    (start,) = by["world/start"]
    np.testing.assert_array_equal(np.array(start.data["Points3D:positions"], dtype=np.float32),
                                  as_f32(sc.uav_start_m))
    (band,) = by["world/altitude_band"]
    z = [{pt[2] for pt in strip} for strip in band.data["LineStrips3D:strips"]]
    assert z == [{sc.h_min_m}, {sc.h_max_m}]


def test_recording_metadata_and_blueprint(recorded):
    from rerun.chunk import RrdReader

    path = recorded["path"]
    (store,) = RrdReader(path).recordings()
    assert store.application_id == "tpc"
    assert blueprint_count(path) == 1
    bp = read_rrd(path, blueprint=True)
    (panel,) = [r for r in bp if r.entity == "time_panel"]
    assert panel.data["TimePanelBlueprint:timeline"] == ["iter_flight"]  # opens on the flight SCA
    views = {(r.data.get("ViewBlueprint:class_identifier", [None])[0], r.data["ViewBlueprint:display_name"][0])
             for r in bp if "ViewBlueprint:display_name" in r.data}
    assert ("3D", "flight trajectories") in views and ("TimeSeries", "min pairwise separation (m)") in views
    assert ("3D", "final trajectory") in views
    props = read_properties(path)
    assert props == {"scenario": recorded["scenario"].name, "purpose": "test"}
    RrdReader(path).store()  # the footer/manifest was written: the file is complete


def test_strict_mode_raises_on_a_logging_mistake(tmp_path):
    before = rr.strict_mode()
    sc = tiny(K=2, N=4)
    rec = RerunRecorder(sc, tmp_path / "bad.rrd")
    from tpc.core.records import IterationRecord

    r = IterationRecord(0, 1.0, None, None, 10.0, "initial", True, 0.0, 0.0, 0.0, None)
    with pytest.raises(ValueError, match="3"):
        rec.iteration("hover", r, np.zeros((2, sc.K, 3)), None)  # 2-D points: not loggable as 3-D
    with pytest.raises(ValueError):
        rec.record_final(np.zeros((3, sc.K, 6)), np.zeros((sc.K, 5)), sc.slot_s)
    rec.close()
    rec.close()  # idempotent
    assert rr.strict_mode() == before  # strict mode was scoped to the recorder's calls, not set globally


@pytest.mark.skipif(not RERUN.is_file() and shutil.which("rerun") is None, reason="rerun CLI not installed")
def test_rerun_cli_verifies_and_summarises_the_file(recorded):
    exe = str(RERUN) if RERUN.is_file() else shutil.which("rerun")
    verify = subprocess.run([exe, "rrd", "verify", str(recorded["path"])], capture_output=True, text=True,
                            timeout=60)
    assert verify.returncode == 0, verify.stderr
    assert "verified without error" in verify.stdout + verify.stderr
    stats = subprocess.run([exe, "rrd", "stats", str(recorded["path"])], capture_output=True, text=True,
                           timeout=60)
    assert stats.returncode == 0, stats.stderr
    assert "/world/bs" in stats.stdout and "num_chunks" in stats.stdout


def test_cli_solve_record_with_benchmark(tmp_path):
    from tpc.cli import main

    scen = tmp_path / "small.toml"
    scen.write_text(SMALL_TOML)
    rrd = tmp_path / "run.rrd"
    args = ["solve", str(scen), "--out", str(tmp_path / "out"), "--quiet", "--max-iter", "5",
            "--benchmark", "--record", str(rrd)]
    assert main(args) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    loops = loops_of(summary) + loops_of(summary["benchmark"])
    assert "full-horizon" in [lp["stage"] for lp in loops]
    rows = read_rrd(rrd)
    for lp in loops:
        tl = timeline_of(stage_slug(lp["stage"]))
        got = sorted(r.times[tl] for r in rows
                     if r.entity == f"world/{stage_slug(lp['stage'])}/uav/1/trajectory")
        assert got == [h["iteration"] for h in lp["history"]]
    with np.load(tmp_path / "out" / "result.npz") as z:
        q = z["q"]
    (path_row,) = [r for r in rows if r.entity == "world/final/uav/1/path"]
    np.testing.assert_array_equal(np.array(path_row.data["LineStrips3D:strips"][0], dtype=np.float32),
                                  as_f32(q[:, 0, :].T))
    # an existing recording is refused without --overwrite (exit 2), like the result folder
    args[3] = str(tmp_path / "out2")
    assert main(args) == 2


def test_recording_off_never_imports_rerun():
    """Zero cost when off: the solver, the CLI and the result writer do not even import rerun."""
    code = ("import sys, tpc.schemes.pipeline, tpc.cli, tpc.io.result_folder, tpc.model.observe; "
            "sys.exit(1 if 'rerun' in sys.modules or 'tpc.viz.recording' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0


def _file_size_limit(limit_bytes: int):
    """A preexec_fn: RLIMIT_FSIZE of ``limit_bytes`` (Python ignores SIGXFSZ, so a write beyond it
    fails with EFBIG, as on a full disk)."""
    def apply() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return apply


def test_recording_that_cannot_be_written_keeps_the_result(tmp_path):
    """Issue 25 item 7: under a file-size limit the recording (~470 KB) cannot be written but the
    result folder (~35 KB) can: the folder is written and passes `tpc check`, the recording's
    failure is one line on stderr, its partial file is gone, and the exit code is 5 (README)."""
    from tpc.core.exits import DEGRADED

    scen = tmp_path / "small.toml"
    scen.write_text(small_toml("rec-full", 21))
    out, rrd = tmp_path / "out", tmp_path / "run.rrd"
    env = {k: v for k, v in __import__("os").environ.items() if k != "RUST_LOG"}
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    done = subprocess.run([sys.executable, "-m", "tpc", "solve", str(scen), "--out", str(out), "--quiet",
                           "--scheme", "pipeline", "--record", str(rrd)], cwd=Path(__file__).resolve().parents[1],
                          env=env, capture_output=True, text=True, timeout=300,
                          preexec_fn=_file_size_limit(96 * 1024))
    assert done.returncode == DEGRADED, done.stdout + done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["result.npz", "summary.json"]
    assert json.loads((out / "summary.json").read_text())["outcome"] == "ok"  # the result itself is fine
    assert not rrd.exists() and not list(tmp_path.glob(".*tmp"))
    lines = [ln for ln in done.stderr.strip().splitlines() if not ln.startswith("tpc: note:")]  # who is served
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"tpc: warning: recording '{rrd}' could not be written") and "removed" in lines[0]
    assert "recording FAILED" in done.stdout and "outcome ok" in done.stdout
    check = subprocess.run([sys.executable, "-m", "tpc", "check", str(scen), str(out)], capture_output=True,
                           text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    # the same run without the limit: exit 0 and a recording (so the limit, not the run, failed it)
    again = subprocess.run([sys.executable, "-m", "tpc", "solve", str(scen), "--out", str(tmp_path / "o2"),
                            "--quiet", "--scheme", "pipeline", "--record", str(tmp_path / "r2.rrd")],
                           env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and (tmp_path / "r2.rrd").stat().st_size > 96 * 1024, again.stderr


def test_a_logging_mistake_still_raises_at_close(tmp_path, monkeypatch):
    """close() turns only a failed file write into RerunRecorder.error; a blueprint that cannot be
    built (a bug) still raises, and the file is kept."""
    sc = tiny()
    rec = RerunRecorder(sc, tmp_path / "r.rrd")
    monkeypatch.setattr(rec, "blueprint", lambda: (_ for _ in ()).throw(ValueError("bad blueprint")))
    with pytest.raises(ValueError, match="bad blueprint"):
        rec.close()
    assert rec.error is None and (tmp_path / "r.rrd").is_file()


# ---- batched recording, bounded flush (issue 27, item 7) -------------------------------------------


def test_a_recorder_imports_rerun_only_when_it_writes_so_workers_still_fork():
    """Until the recording is written, the recorder holds the iterates and Rerun is not imported,
    so the solve's local workers fork (tpc.run.pool.start_method) instead of waiting for a fork
    server; the file written at close holds every iteration, one column per entity."""
    code = ("import sys, numpy as np; from tests.helpers import tiny; from tpc.viz.recording import RerunRecorder; from tpc.viz.rrd_reader import read_rrd; "
            "from tpc.core.records import IterationRecord; from tpc.run.pool import start_method; "
            "sc = tiny(K=2, N=4); path = sys.argv[1]; rec = RerunRecorder(sc, path); rec.stage_started('flight', {}); "
            "[rec.iteration('flight', IterationRecord(i, 1.0 + i, None, None, 10.0, 'ok', True, 0.0, 0.0, 0.0, None), "
            "np.full((3, 2, 6), float(i)), np.full((2, 6), 0.1 * i)) for i in range(5)]; "
            "rec.stage_finished('flight', 'converged', {}); "
            "before = ('rerun' in sys.modules, start_method(True)); rec.close(); "
            "rows = [r for r in read_rrd(path) if r.entity == 'world/flight/uav/2/trajectory']; "
            "print(before, 'rerun' in sys.modules, rec.writes, sorted(r.times['iter_flight'] for r in rows), "
            "sorted(r.data['LineStrips3D:strips'][0][0][0] for r in rows))")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code, f"{tmp}/r.rrd"], capture_output=True, text=True,
                             timeout=120, cwd=Path(__file__).resolve().parents[1])
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[0] == "(False, 'fork') True 1 [0, 1, 2, 3, 4] [0.0, 1.0, 2.0, 3.0, 4.0]"


def test_a_small_buffer_writes_as_it_goes_and_loses_nothing(tmp_path):
    """buffer_bytes bounds what the recorder holds: with 1 byte it writes after every iteration,
    and the file holds the same rows as one written at close."""
    sc = tiny(K=2, N=21)
    settings = Settings(sca_max_iter=4, hover_max_iter=10, hover_candidates=1, candidate_workers=1)
    rows = {}
    for name, limit in (("held", 10**12), ("streamed", 1)):
        with RerunRecorder(sc, tmp_path / f"{name}.rrd", recording_id="same", buffer_bytes=limit) as rec:
            sol = solve(sc, settings, rec, scheme="pipeline")
            rec.record_final(sol.q, sol.p, sc.slot_s)
        calls = sum(len(lp.history) for st in sol.stages.values() for lp in st.loops)
        assert rec.writes == (1 if name == "held" else calls + 1), (name, rec.writes, calls)
        timed = ("/solve_time_s", "/wall_time_s")  # measured times differ between the two solves
        rows[name] = sorted((r.entity, r.static, tuple(sorted(r.times.items())),
                             "" if r.entity.endswith(timed) else repr(sorted(r.data.items()))
                             if not r.entity.startswith("logs/") else repr(r.data["TextLog:level"]))
                            for r in read_rrd(tmp_path / f"{name}.rrd") if not r.entity.startswith("__"))
    assert rows["held"] == rows["streamed"] and len(rows["held"]) > 50


def test_close_gives_up_on_a_file_writer_that_takes_nothing(tmp_path, monkeypatch):
    """A recording whose file takes no data (a FIFO that nobody reads: the writer blocks, as on
    a stuck network file system) used to hang close() in Rerun's flush forever: the flush now has
    a timeout and close() reports a failed write in one line; Rerun's exit handler, which would
    wait for that writer at exit (a `tpc solve` that printed its last line and never ended), is
    taken off."""
    import os
    import threading
    import time

    import rerun

    unregistered: list[bool] = []
    monkeypatch.setattr(rerun, "unregister_shutdown", lambda: unregistered.append(True))

    fifo = tmp_path / "stuck.rrd"
    os.mkfifo(fifo)
    opened = {}
    threading.Thread(target=lambda: opened.setdefault("fd", os.open(fifo, os.O_RDONLY)), daemon=True).start()
    sc = tiny(K=2, N=40)
    rec = RerunRecorder(sc, fifo, flush_timeout_s=1.0)
    q = np.zeros((3, sc.K, 42))
    from tpc.core.records import IterationRecord

    for i in range(300):  # a few MB: more than a pipe's buffer
        rec.iteration("flight", IterationRecord(i, 1.0, None, None, 10.0, "ok", True, 0.0, 0.0, 0.0, None),
                      q + i, np.ones((sc.K, 42)))
    t0 = time.monotonic()
    rec.close()
    waited = time.monotonic() - t0
    try:
        assert rec.error is not None and "within 1 s" in rec.error and "removed" in rec.error, rec.error
        assert unregistered
        assert "\n" not in rec.error
        assert waited < 60  # bounded (the flush's 1 s and the disconnect's wait), not forever
    finally:  # let the writer finish, so that nothing of it outlives the test
        fd = opened.get("fd")
        if fd is not None:
            threading.Thread(target=lambda: [None for _ in iter(lambda: os.read(fd, 1 << 16), b"")],
                             daemon=True).start()


def test_close_is_bounded_when_rerun_flush_ignores_its_own_timeout(tmp_path, monkeypatch):
    """Rerun 0.41's flush(timeout_sec=...) can block past its timeout when its file writer died
    (seen about 1 run in 16 of test_recording_that_cannot_be_written_keeps_the_result: stuck in
    FileSink::flush_blocking for good). close() waits a bounded time all the same, reports a
    failed write in one line, removes the file, and takes Rerun's exit handler (which would
    flush that stream again at exit, and hang) off."""
    import threading
    import time

    import rerun

    unregistered: list[bool] = []
    monkeypatch.setattr(rerun, "unregister_shutdown", lambda: unregistered.append(True))
    sc = tiny(K=2, N=40)
    path = tmp_path / "run.rrd"
    rec = RerunRecorder(sc, path, flush_timeout_s=0.5)
    from tpc.core.records import IterationRecord

    rec.iteration("flight", IterationRecord(0, 1.0, None, None, 10.0, "ok", True, 0.0, 0.0, 0.0, None),
                  np.zeros((3, sc.K, 42)), np.ones((sc.K, 42)))
    stream = rec._open()
    never = threading.Event()
    monkeypatch.setattr(stream, "flush", lambda **kw: never.wait(), raising=False)
    t0 = time.monotonic()
    rec.close()
    waited = time.monotonic() - t0
    assert rec.error is not None and "within 0.5 s" in rec.error and "removed" in rec.error, rec.error
    assert unregistered and not path.exists()
    assert waited < 30  # the flush's 0.5 s and the join's margin, not forever
