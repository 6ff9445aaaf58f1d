"""`mtaps run --record-geometry` and `mtaps animate` on short runs of the rig's beam in the
ASPD (condition 1), without and with the tension law: what is recorded, what a frame's
artists hold, the GIF's frames and size, side by side, and the refusals (exit 2, one line)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import matplotlib
import matplotlib.animation
import numpy as np
import pytest
from PIL import Image

from orchestrator.run import run_scenario
from orchestrator.scenario.reader import load_scenario
from orchestrator.views.animate import (
    RenderOptions,
    build_figure,
    frame_size,
    render,
    tension_cmap,
)
from orchestrator.views.geometry import load_geometry
from tests.conftest import REPO, run_mtaps

WITH = REPO / "scenarios/paper/table5_condition_1_with.toml"
WITHOUT = REPO / "scenarios/paper/table5_condition_1_without.toml"
STOP = 2.0


@pytest.fixture(scope="module")
def runs(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Both runs to 2 s with geometry, and the tension-law run again without it."""
    out = tmp_path_factory.mktemp("animate")
    dirs = {}
    for key, path, record in (("with", WITH, True), ("without", WITHOUT, True)):
        sc = load_scenario(path, fmu_dir)
        res = run_scenario(sc, out / key, stop=STOP, progress=False, record_geometry=record)
        assert res.error is None
        dirs[key] = out / key
    sc = load_scenario(WITH, fmu_dir)
    assert run_scenario(sc, out / "plain", stop=STOP, progress=False).error is None
    dirs["plain"] = out / "plain"
    return dirs


def _rows(path: Path) -> list[dict[str, float]]:
    with path.open() as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _row_at(rows: list[dict[str, float]], t: float) -> dict[str, float]:
    (row,) = [r for r in rows if abs(r["time"] - t) < 1e-9]
    return row


def _xyz(row: dict[str, float], name: str) -> list[float]:
    return [row[f"{name}_{c}"] for c in "xyz"]


def test_geometry_is_recorded_beside_an_unchanged_time_series(runs):
    """geometry.csv has a row per time-series row at the same times, its tensions and angles
    are the time series' (to its 10 digits); the manifest describes it with the controller's
    bands (F_s -+ delta: 30 -+ 15, 25 -+ 12 N); without the flag the manifest says null and the
    time series is the same bytes."""
    series = _rows(runs["with"] / "timeseries.csv")
    geom = _rows(runs["with"] / "geometry.csv")
    assert len(geom) == len(series) == round(STOP / 0.01) + 1
    for s, g in zip(series, geom, strict=True):
        assert g["time"] == s["time"]
        for j in range(1, 5):
            assert g[f"tension_{j}"] == pytest.approx(s[f"crane.tension_meas_{j}"], rel=1e-9)
        assert g["theta2"] == pytest.approx(s["crane.theta2"], rel=1e-9, abs=1e-15)
    meta = json.loads((runs["with"] / "manifest.json").read_text())["geometry"]
    assert meta["file"] == "geometry.csv" and meta["rows"] == len(geom)
    assert meta["tension_bands_N"] == [[15.0, 45.0], [13.0, 37.0], [13.0, 37.0], [15.0, 45.0]]
    assert meta["suspension"] == "aspd" and meta["payload"] == "sbp"
    assert meta["taglines_attached"] is True
    off = json.loads((runs["without"] / "manifest.json").read_text())["geometry"]
    assert off["taglines_attached"] is False
    assert json.loads((runs["plain"] / "manifest.json").read_text())["geometry"] is None
    assert not (runs["plain"] / "geometry.csv").exists()
    plain = (runs["plain"] / "timeseries.csv").read_bytes()
    assert plain == (runs["with"] / "timeseries.csv").read_bytes()


def test_a_frames_artists_hold_the_recorded_positions_at_that_time(runs):
    """At t = 0.73 s the tagline, rope and beam lines are the geometry rows' points, the
    tagline colours its tension's place in its band, the text the time series' angles."""
    t = 0.73
    figure = build_figure([load_geometry(runs["with"])], dpi=20)
    figure.draw(t)
    art = figure.panels[0].artists
    row = _row_at(_rows(runs["with"] / "geometry.csv"), t)
    series = _row_at(_rows(runs["with"] / "timeseries.csv"), t)
    for j, anchor in enumerate("FSNK", 1):
        x, y, z = art[f"tagline_{j}"].get_data_3d()
        expected = np.array([_xyz(row, anchor), _xyz(row, f"attach_{j}")])
        np.testing.assert_allclose(np.column_stack([x, y, z]), expected, rtol=0, atol=1e-12)
        assert art[f"tagline_{j}"].get_visible()
    lo, hi = ([15.0, 45.0], [13.0, 37.0], [13.0, 37.0], [15.0, 45.0])[0]
    fraction = (series["crane.tension_meas_1"] - lo) / (hi - lo)
    cmap = tension_cmap()
    assert matplotlib.colors.to_rgba(art["tagline_1"].get_color()) == pytest.approx(
        cmap(fraction), abs=1e-6
    )
    np.testing.assert_allclose(
        np.column_stack(art["hoist"].get_data_3d()),
        [_xyz(row, "D"), _xyz(row, "hoist_end")],
        atol=1e-12,
    )
    np.testing.assert_allclose(
        np.column_stack(art["beam"].get_data_3d()),
        [_xyz(row, "beam_top"), _xyz(row, "beam_bottom")],
        atol=1e-12,
    )
    text = art["text"].get_text()
    assert "t =    0.73 s" in text
    theta1 = np.degrees(series["crane.theta1"])
    psi2 = np.degrees(series["crane.psi2"])
    assert f"θ1 {theta1:+6.2f}°" in text and f"ψ2 {psi2:+6.2f}°" in text


def test_side_by_side_panels_share_the_time_and_show_their_own_run(runs):
    """Two folders: two panels titled with the scenario names; at one time each panel's rope
    ends where its own run's hook is (the runs differ there), detached taglines hidden."""
    t = 1.5
    figure = build_figure([load_geometry(runs["without"]), load_geometry(runs["with"])], dpi=20)
    figure.draw(t)
    titles = [p.ax.get_title() for p in figure.panels]
    assert titles == ["table5_condition_1_without", "table5_condition_1_with"]
    ends = []
    for panel, key in zip(figure.panels, ("without", "with"), strict=True):
        row = _row_at(_rows(runs[key] / "geometry.csv"), t)
        end = np.column_stack(panel.artists["hoist"].get_data_3d())[1]
        np.testing.assert_allclose(end, _xyz(row, "hoist_end"), atol=1e-12)
        assert "t =    1.50 s" in panel.artists["text"].get_text()
        ends.append(end)
    assert np.linalg.norm(ends[0] - ends[1]) > 1e-4
    assert not figure.panels[0].artists["tagline_1"].get_visible()
    assert "taglines detached" in figure.panels[0].artists["text"].get_text()
    # 10.4 in x 64 dpi = 665.6 px: the canvas (and frame_size) cut it to 665
    figure = build_figure([load_geometry(runs["without"]), load_geometry(runs["with"])], dpi=64)
    figure.draw(t)
    height, width = np.asarray(figure.fig.canvas.buffer_rgba()).shape[:2]
    assert (width, height) == frame_size(2, 64) == (665, 256)


def test_the_gif_has_a_frame_per_tenth_of_a_second_at_the_figures_size(runs, tmp_path):
    """1 s at 10 fps: 11 frames; one panel at 20 dpi is (4.8 + 0.8) x 4.0 in = 112 x 80 px,
    two panels 208 x 80."""
    out = tmp_path / "one.gif"
    info = render([runs["with"]], out, RenderOptions(fps=10, end=1.0, dpi=20))
    with Image.open(out) as im:
        assert (im.n_frames, im.size) == (11, (112, 80))
        assert im.info["duration"] == 100
    assert info.frames == 11 and info.size == frame_size(1, 20) == (112, 80)
    out2 = tmp_path / "two.gif"
    render(
        [runs["without"], runs["with"]], out2, RenderOptions(fps=5, speed=2.0, dpi=20)
    )  # 2 s in 1 s
    with Image.open(out2) as im:
        assert (im.n_frames, im.size) == (6, (208, 80))


def _one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mtaps animate: error: "), proc.stderr
    return lines[0]


def test_animate_refuses_what_it_cannot_draw_in_one_line(runs, tmp_path):
    line = _one_line_error(run_mtaps("animate", runs["plain"], "--out", tmp_path / "x.gif"))
    assert "no geometry" in line and "mtaps run SCENARIO --out DIR --record-geometry" in line
    line = _one_line_error(run_mtaps("animate", tmp_path / "nowhere", "--out", tmp_path / "x.gif"))
    assert "no such results folder" in line
    line = _one_line_error(run_mtaps("animate", runs["with"], "--out", tmp_path / "x.avi"))
    assert "unknown format '.avi'" in line and ".gif, .mp4 or .png" in line
    if matplotlib.animation.writers.is_available("ffmpeg"):
        pytest.skip("ffmpeg is installed here: the MP4 refusal cannot be seen")
    line = _one_line_error(run_mtaps("animate", runs["with"], "--out", tmp_path / "x.mp4"))
    assert "MP4 needs ffmpeg" in line and "write a .gif instead" in line
    assert not any(tmp_path.glob("x.*"))


def test_show_without_a_display_says_so_and_runs_on(fmu_dir, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = str(REPO)
    proc = subprocess.run(
        [
            *(sys.executable, "-m", "orchestrator.cli", "run", str(WITH), "--stop", "0.05"),
            *("--out", str(tmp_path / "r"), "--fmus", str(fmu_dir), "--show", "--quiet"),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == (
        "mtaps run: --show: no display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
        "running without the 3D view"
    )
    assert (tmp_path / "r" / "timeseries.csv").is_file()
