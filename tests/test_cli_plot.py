"""``tpc plot`` (tpc.cli.plot): the figure and the ``--animate`` GIF of a result, one-line errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.helpers import REPO_ROOT, small_toml


def _tpc(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tpc.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO_ROOT, timeout=300)


@pytest.fixture(scope="module")
def stay(tmp_path_factory):
    """(scenario file, result folder) of a K = 2, N = 20 stay-at-start result (instant)."""
    from tpc.schemes.pipeline import stay_at_start
    from tpc.io.result_folder import write_result
    from tpc.model.scenario import read_scenario_file
    from tpc.model.settings import Settings

    d = tmp_path_factory.mktemp("plot")
    scen = d / "s.toml"
    scen.write_text(small_toml("plot-gif", slots=20))
    sc = read_scenario_file(scen)[0]
    sol = stay_at_start(sc, Settings(), "pipeline", "test")
    write_result(d / "r", sol)
    return scen, d / "r"


def test_plot_animate_writes_a_gif_with_a_frame_per_slot(stay, tmp_path):
    """`tpc plot SCEN RESULT --animate run.gif`: a GIF (Pillow reads it) with one frame per slot
    0..N+1; with --out too, both are written; the paths are printed."""
    from PIL import Image

    scen, r = stay
    proc = _tpc("plot", scen, r, "--animate", tmp_path / "run.gif", "--out", tmp_path / "run.png")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.split() == ["wrote", str(tmp_path / "run.png"), "wrote", str(tmp_path / "run.gif")]
    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames == 22
    assert (tmp_path / "run.png").read_bytes().startswith(b"\x89PNG")


def test_plot_needs_an_output_and_animate_needs_gif(stay, tmp_path):
    """No --out and no --animate, --animate x.png, or a GIF inside the result folder: exit 2 with
    one line, nothing written."""
    scen, r = stay
    for args, needle in ((("plot", scen, r), "--animate"), (("plot", scen, r, "--animate", tmp_path / "x.png"), ".gif"),
                         (("plot", scen, r, "--animate", r / "x.gif"), "result folder")):
        proc = _tpc(*args)
        err = proc.stderr.strip()
        assert proc.returncode == 2 and len(err.splitlines()) == 1 and needle in err, err
    assert list(tmp_path.iterdir()) == [] and sorted(p.name for p in r.iterdir()) == ["result.npz", "summary.json"]
