"""Figures like the paper's: swing angles over time (Figs. 8/9, 13, 16, 20) and the hook
and beam horizontal trajectories with their convex hulls (Figs. 10, 17, 21). Degrees only
here, at the edge.

Each figure has a builder that returns the matplotlib Figure (`angles_figure`,
`trajectories_figure`, `run_figures`, `compare_figures`: what a test or an interactive caller
inspects) and a writer that saves and closes it (`plot_*`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from orchestrator.metrics import convex_hull, window_mask

ANGLES = (
    ("theta1", r"$\theta_1$ hook in-plane"),
    ("psi1", r"$\psi_1$ hook out-of-plane"),
    ("theta2", r"$\theta_2$ beam in-plane"),
    ("psi2", r"$\psi_2$ beam out-of-plane"),
)


def _save(fig: plt.Figure, path: Path) -> Path:
    """Lay out, write and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def angles_figure(runs: Mapping[str, Mapping[str, np.ndarray]], title: str) -> plt.Figure:
    """One panel per angle; one line per run (e.g. without / with control). The beam's
    panels are left out when no run has a beam (regular payload)."""
    has_beam = any(
        np.any(s["crane.theta2"] != 0) or np.any(s["crane.psi2"] != 0) for s in runs.values()
    )
    angles = ANGLES if has_beam else ANGLES[:2]
    rows = 2 if has_beam else 1
    fig, axes = plt.subplots(rows, 2, figsize=(11, 3.3 * rows + 0.5), sharex=True, squeeze=False)
    for ax, (key, label) in zip(axes.flat, angles, strict=True):
        for run_label, s in runs.items():
            ax.plot(s["time"], np.degrees(s[f"crane.{key}"]), lw=1.0, label=run_label)
        ax.axhline(0.0, color="k", lw=0.6, ls=":")  # the target: an offset shows against it
        ax.set_title(label)
        ax.set_ylabel("deg")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time / s")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    return fig


def plot_angles(runs: Mapping[str, Mapping[str, np.ndarray]], path: Path, title: str) -> Path:
    """`angles_figure` written to `path`."""
    return _save(angles_figure(runs, title), path)


def trajectories_figure(
    runs: Mapping[str, Mapping[str, np.ndarray]], title: str, window_s: float
) -> plt.Figure:
    """Horizontal (crane-frame x2-y2) paths of hook and beam CoM over the evaluation window."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, body in zip(axes, ("hook", "beam"), strict=True):
        for run_label, s in runs.items():
            w = window_mask(s["time"], window_s)
            x, y = s[f"crane.{body}_x"][w], s[f"crane.{body}_y"][w]
            (line,) = ax.plot(x, y, lw=0.8, label=run_label)
            hull = convex_hull(np.column_stack([x, y]))
            if len(hull) >= 3:
                closed = np.vstack([hull, hull[:1]])
                ax.fill(closed[:, 0], closed[:, 1], alpha=0.15, color=line.get_color())
        ax.set_title(f"{body} (last {window_s:g} s)")
        ax.set_xlabel("x2 / m")
        ax.set_ylabel("y2 / m")
        ax.axis("equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return fig


def plot_trajectories(
    runs: Mapping[str, Mapping[str, np.ndarray]], path: Path, title: str, window_s: float
) -> Path:
    """`trajectories_figure` written to `path`."""
    return _save(trajectories_figure(runs, title, window_s), path)


def run_figures(
    series: Mapping[str, np.ndarray], name: str, window_s: float
) -> dict[str, plt.Figure]:
    """One run's figures by file name, each titled with the scenario's name."""
    return {
        "angles.png": angles_figure({name: series}, name),
        "trajectories.png": trajectories_figure({name: series}, name, window_s),
    }


def plot_run(
    series: Mapping[str, np.ndarray], out_dir: Path, name: str, window_s: float
) -> list[Path]:
    """`run_figures` written into `out_dir`."""
    out_dir = Path(out_dir)
    return [_save(fig, out_dir / file) for file, fig in run_figures(series, name, window_s).items()]


def compare_figures(run_dirs: Mapping[str, Path]) -> dict[str, plt.Figure]:
    """Several runs (e.g. without and with control) in the same figures, by file name; the
    trajectories' window is half the first run's length."""
    import pandas as pd

    runs = {}
    window = None
    for name, d in run_dirs.items():
        frame = pd.read_csv(Path(d) / "timeseries.csv")
        runs[name] = {c: frame[c].to_numpy() for c in frame.columns}
        window = window or float(frame["time"].iloc[-1]) / 2
    title = " vs ".join(runs)
    return {
        "compare_angles.png": angles_figure(runs, title),
        "compare_trajectories.png": trajectories_figure(runs, title, window),
    }


def plot_compare(run_dirs: Mapping[str, Path], out_dir: Path) -> list[Path]:
    """`compare_figures` written into `out_dir`."""
    out_dir = Path(out_dir)
    return [_save(fig, out_dir / file) for file, fig in compare_figures(run_dirs).items()]
