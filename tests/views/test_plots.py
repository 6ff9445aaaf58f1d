"""The figures' content, not only their files: the data each line holds (angles in degrees,
time in s, the run's own series), axis labels with units, titles naming the scenario, one
legend entry per compared run, the tension bands at their values, the operability cells.

The figure builders return matplotlib Figures (orchestrator.views.plots,
orchestrator.operability.plots); for writers that only save (`mtaps run --plot` through
run_scenario, the gateway report's tension figure), `saved` records every Figure as it is
written."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from scipy.spatial import ConvexHull

from orchestrator.operability.plots import operability_figure
from orchestrator.views.plots import angles_figure, compare_figures, trajectories_figure

REPO = Path(__file__).resolve().parents[2]
KEYS = ("theta1", "psi1", "theta2", "psi2")
#: the panels' titles, in the order of KEYS
TITLES = (
    r"$\theta_1$ hook in-plane",
    r"$\psi_1$ hook out-of-plane",
    r"$\theta_2$ beam in-plane",
    r"$\psi_2$ beam out-of-plane",
)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture
def saved(monkeypatch) -> dict[str, Figure]:
    """file name -> the Figure written to it, for every savefig during the test."""
    out: dict[str, Figure] = {}
    original = Figure.savefig

    def record(self: Figure, fname, *args, **kwargs):
        out[Path(fname).name] = self
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", record)
    return out


def synthetic(stop: float = 10.0, beam: bool = True, scale: float = 1.0) -> dict[str, np.ndarray]:
    """A run's series (SI, rad): each angle its own amplitude and frequency, so a panel
    showing the wrong angle, or radians, differs from the expected data."""
    t = np.linspace(0.0, stop, round(stop / 0.01) + 1)
    s = {"time": t}
    for k, (key, amp_deg) in enumerate(zip(KEYS, (3.0, 2.0, 1.5, 1.0), strict=True)):
        on = beam or k < 2
        s[f"crane.{key}"] = on * scale * math.radians(amp_deg) * np.sin((k + 1) * 0.7 * t)
    s["crane.hook_x"], s["crane.hook_y"] = 0.1 * scale * np.cos(t), 0.05 * np.sin(2 * t)
    s["crane.beam_x"], s["crane.beam_y"] = 0.3 * scale * np.cos(t), 0.2 * np.sin(t)
    return s


def lines_of(ax, label: str) -> list:
    return [ln for ln in ax.get_lines() if ln.get_label() == label]


def check_angle_panels(fig: Figure, runs: dict[str, dict[str, np.ndarray]], keys=KEYS) -> None:
    """Panel k shows angle k of every run in degrees against time in s, with the zero line."""
    axes = fig.axes
    assert len(axes) == len(keys)
    for ax, key in zip(axes, keys, strict=True):
        assert ax.get_title() == TITLES[KEYS.index(key)]
        assert ax.get_ylabel() == "deg"
        for name, s in runs.items():
            (line,) = lines_of(ax, name)
            np.testing.assert_allclose(line.get_xdata(), s["time"], rtol=0, atol=1e-9)
            np.testing.assert_allclose(
                line.get_ydata(), np.degrees(s[f"crane.{key}"]), rtol=1e-12, atol=1e-12
            )
        zero = [ln for ln in ax.get_lines() if list(ln.get_ydata()) == [0.0, 0.0]]
        assert len(zero) == 1  # the target, against which an offset shows
    for ax in axes[-2:]:
        assert ax.get_xlabel() == "time / s"


def test_angle_panels_hold_each_angle_in_degrees_against_time():
    s = synthetic()
    fig = angles_figure({"ss4 with": s}, "ss4 with")
    check_angle_panels(fig, {"ss4 with": s})
    assert fig.get_suptitle() == "ss4 with"
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["ss4 with"]


def test_regular_payload_shows_the_hook_panels_only():
    s = synthetic(beam=False)
    check_angle_panels(angles_figure({"hook": s}, "hook"), {"hook": s}, keys=KEYS[:2])


def write_run(directory: Path, series: dict[str, np.ndarray]) -> Path:
    directory.mkdir(parents=True)
    pd.DataFrame(series).to_csv(directory / "timeseries.csv", index=False, float_format="%.17g")
    return directory


def test_compared_runs_have_a_line_and_a_legend_entry_each(tmp_path):
    """compare_figures (`mtaps run A B --out D --plot`): one line per run in every panel,
    from each run's timeseries.csv, the legend naming them in order, the title both."""
    runs = {"off": synthetic(stop=20.0, scale=2.0), "tension_law": synthetic(stop=20.0)}
    dirs = {name: write_run(tmp_path / name, s) for name, s in runs.items()}
    figs = compare_figures(dirs)
    assert set(figs) == {"compare_angles.png", "compare_trajectories.png"}
    angles = figs["compare_angles.png"]
    check_angle_panels(angles, runs)
    assert angles.get_suptitle() == "off vs tension_law"
    assert [t.get_text() for t in angles.axes[0].get_legend().get_texts()] == list(runs)
    colours = {lines_of(angles.axes[0], name)[0].get_color() for name in runs}
    assert len(colours) == 2
    # the trajectories' window is half the first run: the last 10 s of 20
    trajectories = figs["compare_trajectories.png"]
    assert trajectories.get_suptitle() == "off vs tension_law"
    for ax in trajectories.axes:
        assert [t.get_text() for t in ax.get_legend().get_texts()] == list(runs)
        assert ax.get_title().endswith("(last 10 s)")


def test_trajectory_panels_hold_the_window_and_its_convex_hull():
    s = synthetic(stop=10.0)
    fig = trajectories_figure({"run": s}, "run", window_s=4.0)
    assert fig.get_suptitle() == "run"
    inside = s["time"] >= 6.0 - 1e-9
    for ax, body in zip(fig.axes, ("hook", "beam"), strict=True):
        assert ax.get_title() == f"{body} (last 4 s)"
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("x2 / m", "y2 / m")
        (line,) = lines_of(ax, "run")
        x, y = s[f"crane.{body}_x"][inside], s[f"crane.{body}_y"][inside]
        np.testing.assert_array_equal(line.get_xdata(), x)
        np.testing.assert_array_equal(line.get_ydata(), y)
        (patch,) = ax.patches
        drawn = patch.get_xy()
        points = np.column_stack([x, y])
        hull = points[ConvexHull(points).vertices]
        assert len(drawn) == len(hull) + 1  # closed polygon
        assert {tuple(p) for p in np.round(drawn, 12)} == {tuple(p) for p in np.round(hull, 12)}


def test_run_plot_holds_the_runs_own_series(tmp_path, fmu_dir, saved):
    """`mtaps run --plot` (run_scenario(plot=True)): angles.png holds timeseries.csv's angles
    in degrees against its time, titled with the scenario's name; trajectories.png its
    horizontal paths over the scenario's window."""
    from orchestrator.run import run_scenario
    from orchestrator.scenario.reader import load_scenario

    path = tmp_path / "plotted.toml"
    path.write_text(
        'name = "plotted"\n[time]\nstop = 3.0\nstep = 0.01\n[evaluation]\nwindow_s = 2.0\n'
        '[plant]\nconfig = "rig"\npayload = "sbp"\nsuspension = "aspd"\n'
        '[ship]\npreset = "rig_condition_1"\n[controller]\nmode = "tension_law"\n'
    )
    result = run_scenario(load_scenario(path, fmu_dir), tmp_path / "out", plot=True, progress=False)
    assert result.error is None
    assert set(saved) == {"angles.png", "trajectories.png"}
    ts = pd.read_csv(tmp_path / "out" / "timeseries.csv")
    run = {"plotted": {c: ts[c].to_numpy() for c in ts.columns}}
    assert np.ptp(ts["crane.theta2"]) > 0  # a beam: all four panels
    check_angle_panels(saved["angles.png"], run)
    assert saved["angles.png"].get_suptitle() == "plotted"
    trajectories = saved["trajectories.png"]
    assert trajectories.get_suptitle() == "plotted"
    inside = ts["time"] >= 1.0 - 1e-9
    for ax, body in zip(trajectories.axes, ("hook", "beam"), strict=True):
        assert ax.get_title() == f"{body} (last 2 s)"
        (line,) = lines_of(ax, "plotted")
        np.testing.assert_array_equal(line.get_xdata(), ts[f"crane.{body}_x"][inside])
        np.testing.assert_array_equal(line.get_ydata(), ts[f"crane.{body}_y"][inside])


def test_gateway_tension_figure_draws_each_taglines_band_at_its_values(tmp_path, saved):
    """`mtaps validate`'s tension figure: per tagline the commanded and measured tensions and
    dashed lines at F_s -+ delta, the paper's rig bands (section 5), and the slack limit."""
    from gateway.validation.report import plot_tensions
    from gateway.validation.rigfile import load_rig

    rig = load_rig(REPO / "gateway" / "data" / "paper_rig.toml")
    t = np.linspace(0.0, 5.0, 501)
    series = {"time": t}
    for j in range(1, 5):
        series[f"controller.tension_cmd_{j}"] = 25.0 + j + 5.0 * np.sin(j * t)
        series[f"crane.tension_meas_{j}"] = 24.0 + j + 4.0 * np.cos(j * t)
    plot_tensions(series, rig, tmp_path / "tensions.png", "condition 1")
    fig = saved["tensions.png"]
    assert fig.get_suptitle() == "condition 1: tagline tensions"
    paper_bands = ((15.0, 45.0), (13.0, 37.0), (13.0, 37.0), (15.0, 45.0))
    for j, (ax, band) in enumerate(zip(fig.axes, paper_bands, strict=True), start=1):
        assert ax.get_title() == f"tagline {j}"
        assert ax.get_ylabel() == "N"
        for label, column in (
            ("commanded", "controller.tension_cmd"),
            ("measured", "crane.tension_meas"),
        ):
            (line,) = lines_of(ax, label)
            np.testing.assert_array_equal(line.get_xdata(), t)
            np.testing.assert_array_equal(line.get_ydata(), series[f"{column}_{j}"])
        dashed = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--")
        assert dashed == list(band)
        (slack,) = lines_of(ax, "slack limit")
        assert list(slack.get_ydata()) == [rig.min_tension] * 2 == [5.0, 5.0]
    for ax in fig.axes[-2:]:
        assert ax.get_xlabel() == "time / s"


def operability_case():
    """The rig study's spec on a 2 x 3 grid with two headings, and hand-made cells: a pass,
    fails naming their criteria and failed runs, one missing cell, another controller's cell."""
    from orchestrator.operability.spec import load_spec

    spec = dataclasses.replace(
        load_spec(REPO / "scenarios" / "operability" / "rig.toml"),
        hs_m=(1.5, 2.5),
        tp_s=(8.0, 10.0, 12.0),
        heading_deg=(90.0, 120.0),
    )
    # another controller's cell first: the diagram of tension_law must not show it
    cells = [{"controller": "off", "hs_m": 1.5, "tp_s": 8.0, "heading_deg": 90.0,
              "verdict": "fail", "criterion_1": 99.0, "failed_runs": 0}]  # fmt: skip
    for heading in spec.heading_deg:
        for hs in spec.hs_m:
            for tp in spec.tp_s:
                if (heading, hs, tp) == (120.0, 2.5, 12.0):
                    continue  # no cell: grey
                fail = hs > 2.0 and tp < 11.0
                cells.append({
                    "controller": "tension_law", "hs_m": hs, "tp_s": tp, "heading_deg": heading,
                    "verdict": "fail" if fail else "pass",
                    "criterion_1": hs + tp / 100 + (heading - 90.0) / 1000,
                    "criterion_1_pass": "fail" if fail else "pass",
                    "criterion_3_pass": "fail" if fail and tp == 8.0 else "pass",
                    "failed_runs": 1 if fail and tp == 10.0 else 0,
                })  # fmt: skip
    return spec, cells


def test_operability_diagram_colours_and_labels_each_cell():
    spec, cells = operability_case()
    fig = operability_figure(spec, cells, "tension_law")
    assert fig.get_suptitle() == (
        "rig_operability: tension_law (green pass, red fail)\nmean(mpm_inertial_deg.theta2) <= 4"
    )
    # rows Hs 1.5, 2.5 (origin lower); columns Tp 8, 10, 12; 1 pass, 0 fail, 2 no cell
    expected = {
        90.0: ([[1, 1, 1], [0, 0, 1]],
               [["1.58", "1.6", "1.62"], ["2.58\n#1,3", "2.6\n#1 1 err", "2.62"]]),
        120.0: ([[1, 1, 1], [0, 0, 2]],
                [["1.61", "1.63", "1.65"], ["2.61\n#1,3", "2.63\n#1 1 err", None]]),
    }  # fmt: skip
    for ax, heading in zip(fig.axes, spec.heading_deg, strict=True):
        grid, texts = expected[heading]
        assert ax.get_title() == f"heading {heading:g} deg"
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("Tp / s", "Hs / m")
        assert [t.get_text() for t in ax.get_xticklabels()] == ["8", "10", "12"]
        assert [t.get_text() for t in ax.get_yticklabels()] == ["1.5", "2.5"]
        (image,) = ax.images
        np.testing.assert_array_equal(np.asarray(image.get_array()), grid)
        assert image.origin == "lower"
        drawn = {(round(t.get_position()[1]), round(t.get_position()[0])): t.get_text()
                 for t in ax.texts}  # fmt: skip
        want = {(i, j): v for i, row in enumerate(texts) for j, v in enumerate(row) if v}
        assert drawn == want
