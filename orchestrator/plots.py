"""Figures like the paper's: swing angles over time (Figs. 8/9, 13, 16, 20) and the hook
and beam horizontal trajectories with their convex hulls (Figs. 10, 17, 21). Degrees only
here, at the edge."""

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


def _save(fig: plt.Figure, title: str, path: Path) -> Path:
    """Title, lay out, write and close a figure."""
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_angles(runs: Mapping[str, Mapping[str, np.ndarray]], path: Path, title: str) -> Path:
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
    return _save(fig, title, path)


def plot_trajectories(
    runs: Mapping[str, Mapping[str, np.ndarray]], path: Path, title: str, window_s: float
) -> Path:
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
    return _save(fig, title, path)


def plot_run(
    series: Mapping[str, np.ndarray], out_dir: Path, name: str, window_s: float
) -> list[Path]:
    out_dir = Path(out_dir)
    return [
        plot_angles({name: series}, out_dir / "angles.png", name),
        plot_trajectories({name: series}, out_dir / "trajectories.png", name, window_s),
    ]


def plot_compare(run_dirs: Mapping[str, Path], out_dir: Path) -> list[Path]:
    """Several runs (e.g. without and with control) in the same figures."""
    import pandas as pd

    runs = {}
    window = None
    for name, d in run_dirs.items():
        frame = pd.read_csv(Path(d) / "timeseries.csv")
        runs[name] = {c: frame[c].to_numpy() for c in frame.columns}
        window = window or float(frame["time"].iloc[-1]) / 2
    out_dir = Path(out_dir)
    return [
        plot_angles(runs, out_dir / "compare_angles.png", " vs ".join(runs)),
        plot_trajectories(runs, out_dir / "compare_trajectories.png", " vs ".join(runs), window),
    ]
