"""The operability diagram of one controller: Hs rows x Tp columns, one panel per heading,
each cell coloured pass (green) or fail (red) and labelled with the first criterion's value
(the cell's failing criteria by number, and the failed runs, under it). Headless (Agg)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_operability(spec: Any, cells: list[dict[str, Any]], controller: str, out: Path) -> Path:
    """Write out/operability_<controller>.png (`operability_figure`) and return its path."""
    fig = operability_figure(spec, cells, controller)
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = Path(out) / f"operability_{controller}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def operability_figure(spec: Any, cells: list[dict[str, Any]], controller: str) -> Figure:
    """The diagram as a matplotlib Figure (what `plot_operability` writes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    headings = list(spec.heading_deg)
    fig, axes = plt.subplots(
        1,
        len(headings),
        figsize=(1.6 + 1.25 * len(spec.tp_s) * len(headings), 1.4 + 0.8 * len(spec.hs_m)),
        squeeze=False,
    )
    cmap = ListedColormap(["#d9534f", "#5cb85c", "#cccccc"])  # fail, pass, no cell
    label = spec.criteria[0].label if spec.criteria else "no criteria"
    for ax, heading in zip(axes[0], headings, strict=True):
        grid = [[2.0] * len(spec.tp_s) for _ in spec.hs_m]
        for i, hs in enumerate(spec.hs_m):
            for j, tp in enumerate(spec.tp_s):
                c = find_cell(cells, controller, hs, tp, heading)
                if c is None:
                    continue
                grid[i][j] = 1.0 if c["verdict"] == "pass" else 0.0
                value = c.get("criterion_1", math.nan) if spec.criteria else math.nan
                text = "-" if value != value else f"{value:.3g}"
                failing = [
                    str(n)
                    for n in range(1, len(spec.criteria) + 1)
                    if c.get(f"criterion_{n}_pass") == "fail"
                ]
                notes = []
                if failing:
                    notes.append("#" + ",".join(failing))
                if c["failed_runs"]:
                    notes.append(f"{c['failed_runs']} err")
                if notes:
                    text += "\n" + " ".join(notes)
                ax.text(j, i, text, ha="center", va="center", fontsize=8)
        ax.imshow(grid, cmap=cmap, vmin=0, vmax=2, origin="lower", aspect="auto")
        ax.set_xticks(range(len(spec.tp_s)), [f"{tp:g}" for tp in spec.tp_s])
        ax.set_yticks(range(len(spec.hs_m)), [f"{hs:g}" for hs in spec.hs_m])
        ax.set_xlabel("Tp / s")
        ax.set_ylabel("Hs / m")
        ax.set_title("" if heading is None else f"heading {heading:g} deg", fontsize=9)
    fig.suptitle(f"{spec.name}: {controller} (green pass, red fail)\n{label}", fontsize=9)
    return fig


def find_cell(
    cells: list[dict], controller: str, hs: float, tp: float, heading: float | None
) -> dict | None:
    """The cell of `controller` at (hs, tp, heading), or None."""
    for c in cells:
        if (c["controller"], c["hs_m"], c["tp_s"]) == (controller, hs, tp) and heading_of(
            c["heading_deg"]
        ) == heading:
            return c
    return None


def heading_of(value: float | None) -> float | None:
    """A cell's heading: None for a grid without headings (NaN in the tables)."""
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else value
