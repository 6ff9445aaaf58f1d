"""Parameter sweeps on Dask: `mtaps sweep SWEEP.toml`.

A sweep file names a base scenario and the values to vary, as a grid (cartesian product)
and/or a list of points. A parameter is a dotted path into the scenario's tables:
`plant.suspension`, `controller.mode`, `plant.initial.theta2_deg`, `ship.preset`, and for the
override tables everything after `plant.params.` / `controller.params.` is one name
(`plant.params.hoist.length`). Each point is validated like a scenario file and run on a Dask
cluster: a `distributed.LocalCluster` of worker processes by default (each loads its own FMUs
and Exudyn), or an existing scheduler. A failed point is reported with its parameters and
does not stop the others. Results gather into one CSV plus a plot.

    name = "fig11_ss4"
    base = "fig11_base_ss4.toml"           # relative to the sweep file
    [grid]
    "plant.params.hoist.length" = [4.0, 8.0, 12.0]
    "plant.suspension" = ["hook", "aspd"]
    [[points]]                              # optional extra points
    "plant.params.hoist.length" = 20.0
    [plot]
    x = "plant.params.hoist.length"
    y = "stability_time_s"                  # a dotted path into metrics.json
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.files import FileRefusedError, NotTomlError, read_toml_file
from orchestrator.scenario.reader import ScenarioError, parse_scenario

OVERRIDE_TABLES = ("plant.params.", "controller.params.")
#: a sweep file's and its base scenario's size: our largest sweep
#: (scenarios/sweeps/fig11_ss5_L_decreasing.toml) is 1.5 KB, our largest scenario 682 bytes
MAX_SWEEP_BYTES = 2**20
#: the most points a sweep may run (grid product plus [[points]]): our largest has 10
MAX_SWEEP_POINTS = 10_000


class SweepError(ValueError):
    """An invalid sweep file; `problems` lists every issue."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("\n".join(f"{path}: {p}" for p in problems))


@dataclass(frozen=True)
class Sweep:
    path: Path
    name: str
    base: Path
    base_raw: dict
    points: list[dict[str, Any]]
    x: str | None = None
    y: str = "stability_time_s"
    metrics: list[str] = field(default_factory=list)


def _path_parts(key: str) -> list[str]:
    for prefix in OVERRIDE_TABLES:
        if key.startswith(prefix):
            table, sub = prefix[:-1].split(".")
            return [table, sub, key[len(prefix) :]]
    return key.split(".")


def apply_point(raw: dict, point: dict[str, Any]) -> dict:
    """A copy of the base scenario table with the point's values set."""
    out = copy.deepcopy(raw)
    for key, value in point.items():
        parts = _path_parts(key)
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise KeyError(f"{key}: '{part}' is not a table in the base scenario")
        node[parts[-1]] = value
    return out


SWEEP_KEYS = ("name", "base", "description", "grid", "points", "plot", "metrics")
#: unknown keys listed before the rest are counted
MAX_LISTED = 20


def _bounded(text: str, limit: int = 200) -> str:
    """A key, path or parser message as one bounded line."""
    text = text if text.isprintable() else repr(text)
    return text if len(text) <= limit else text[:limit] + "..."


def _base(base: Path, problems: list[str]) -> dict:
    """The base scenario's TOML ({} with the problem recorded if it cannot be read)."""
    try:
        return read_toml_file(base, MAX_SWEEP_BYTES)
    except FileRefusedError as exc:
        why = "not found" if exc.missing else str(exc)
        problems.append(f"base: scenario {_bounded(str(base))} {why}")
    except NotTomlError as exc:
        problems.append(f"base: {_bounded(str(base))} is not valid TOML: {_bounded(str(exc))}")
    return {}


def load_sweep(path: Path | str) -> Sweep:
    """Read and check a sweep file and its base scenario's TOML (SweepError listing every
    problem); the points are validated when they run."""
    path = Path(path)
    problems: list[str] = []
    try:
        raw = read_toml_file(path, MAX_SWEEP_BYTES)
    except FileRefusedError as exc:
        raise SweepError(path, [str(exc)]) from None
    except NotTomlError as exc:
        raise SweepError(path, [f"not valid TOML: {_bounded(str(exc))}"]) from None
    unknown = [k for k in raw if k not in SWEEP_KEYS]
    problems += [f"{_bounded(key)}: unknown key" for key in unknown[:MAX_LISTED]]
    if len(unknown) > MAX_LISTED:
        problems.append(f"... and {len(unknown) - MAX_LISTED} more unknown keys")
    base = path.parent / str(raw.get("base", ""))
    base_raw = _base(base, problems) if "base" in raw else {}
    if "base" not in raw:
        problems.append("base: required (the scenario file the sweep varies)")
    grid = raw.get("grid", {})
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        problems.append("grid: must be a table of non-empty lists")
        grid = {}
    size = math.prod(len(v) for v in grid.values()) if grid else 0
    extra = raw.get("points", [])
    if size + (len(extra) if isinstance(extra, list) else 0) > MAX_SWEEP_POINTS:
        problems.append(
            f"grid: {size} grid points and {len(extra) if isinstance(extra, list) else 0} "
            f"[[points]], more than the {MAX_SWEEP_POINTS} a sweep may run"
        )
        raise SweepError(path, problems)
    points = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())]
    if not isinstance(extra, list) or not all(isinstance(p, dict) for p in extra):
        problems.append("points: must be an array of tables ([[points]])")
        extra = []
    points += extra
    if not points:
        problems.append("no points: give a [grid] and/or [[points]]")
    plot = raw.get("plot", {})
    metrics = raw.get("metrics", [])
    if problems:
        raise SweepError(path, problems)
    return Sweep(
        path=path,
        name=str(raw.get("name", path.stem)),
        base=base,
        base_raw=base_raw,
        points=points,
        x=plot.get("x"),
        y=plot.get("y", "stability_time_s"),
        metrics=list(metrics),
    )


def _metric(metrics: dict, dotted: str) -> float:
    value: Any = metrics
    for part in dotted.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return float(value) if isinstance(value, int | float) else math.nan


DEFAULT_METRICS = [
    "stability_time_s",
    "angles_deg.theta1.amplitude",
    "angles_deg.psi1.amplitude",
    "angles_deg.theta2.amplitude",
    "angles_deg.psi2.amplitude",
    "projected_area_m2.hook",
    "projected_area_m2.beam",
]


def run_point(
    index: int,
    raw: dict,
    anchor: str,
    fmu_dir: str,
    out_dir: str,
    post: Callable[[Any, Any], dict] | None = None,
) -> dict[str, Any]:
    """Worker side: validate and run one point; never raises (errors are results).

    `post(scenario, run_result)`, if given (a module-level function, so it pickles), runs on
    the worker after a completed run and its dict is returned under "extra" (mtaps
    operability computes its per-run statistics from the timeseries there)."""
    from orchestrator.run import run_scenario

    try:
        sc = parse_scenario(raw, Path(anchor), fmu_dir)
    except ScenarioError as exc:
        return {"index": index, "error": "; ".join(exc.problems)}
    try:
        res = run_scenario(sc, Path(out_dir) / f"point_{index:03d}", progress=False)
    except Exception as exc:
        return {"index": index, "error": f"{type(exc).__name__}: {exc}"}
    if res.error is not None:
        return {"index": index, "error": str(res.error)}
    out: dict[str, Any] = {"index": index, "error": "", "metrics": res.metrics}
    if post is not None:
        try:
            out["extra"] = post(sc, res)
        except Exception as exc:
            return {"index": index, "error": f"{type(exc).__name__}: {exc}"}
    return out


def map_on_dask(
    fn: Callable,
    args: Sequence[tuple],
    workers: int,
    scheduler: str | None,
    progress: Callable[[], None] | None = None,
    on_result: Callable[[int, Any], None] | None = None,
    on_error: Callable[[int, BaseException], Any] | None = None,
) -> list[Any]:
    """Run fn(*a) for every a on a Dask cluster; results in the order of `args`.

    `on_result(k, result)` is called on the client as each result arrives (a caller that
    writes each one at once can resume after an interruption). A task that raises (a worker
    that died) raises here, unless `on_error(k, exc)` is given: its return is that result."""
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="20s")
    else:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=40,
        )
        client = Client(cluster)
    try:
        futures = [client.submit(fn, *a, pure=False) for a in args]
        order = {f.key: k for k, f in enumerate(futures)}
        results: list[Any] = [None] * len(futures)
        for fut in as_completed(futures):
            k = order[fut.key]
            if on_error is None:
                results[k] = fut.result()
            else:
                try:
                    results[k] = fut.result()
                except Exception as exc:
                    results[k] = on_error(k, exc)
            if on_result:
                on_result(k, results[k])
            if progress:
                progress()
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    fmu_dir: Path,
    workers: int = 2,
    scheduler: str | None = None,
    show_progress: bool = True,
) -> list[dict[str, Any]]:
    """Every point's parameters, metrics (or error), written to out_dir/sweep.csv."""
    from tqdm import tqdm

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    args = []
    for k, point in enumerate(sweep.points):
        raw = apply_point(sweep.base_raw, point)
        raw["name"] = f"{sweep.name}_{k:03d}"
        args.append((k, raw, str(sweep.base), str(Path(fmu_dir).resolve()), str(out_dir.resolve())))
    bar = tqdm(total=len(args), desc=sweep.name, unit="run", disable=not show_progress)
    results = map_on_dask(run_point, args, workers, scheduler, progress=lambda: bar.update(1))
    bar.close()
    rows = []
    names = sweep.metrics or DEFAULT_METRICS
    for point, res in zip(sweep.points, results, strict=True):
        row = {"point": res["index"], **point}
        for m in names:
            row[m] = _metric(res.get("metrics") or {}, m)
        row["error"] = res["error"]
        rows.append(row)
    _write_csv(rows, out_dir / "sweep.csv")
    if sweep.x:
        plot_sweep(rows, sweep.x, sweep.y, out_dir / "sweep.png", sweep.name)
    return rows


def _write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    import pandas as pd

    pd.DataFrame(rows).to_csv(path, index=False)


def plot_sweep(rows: list[dict[str, Any]], x: str, y: str, path: Path, title: str) -> Path:
    """y against x, one line per combination of the other swept parameters."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = [
        k
        for k in rows[0]
        if k not in {"point", "error", x}
        and k not in DEFAULT_METRICS
        and "." in k
        and not k.startswith(("angles_deg", "projected_area"))
    ]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if not r["error"]:
            groups.setdefault(tuple(r.get(p) for p in params), []).append(r)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for key, members in sorted(groups.items(), key=lambda kv: str(kv[0])):
        members.sort(key=lambda r: r[x])
        label = ", ".join(f"{p.rsplit('.', 1)[-1]}={v}" for p, v in zip(params, key, strict=True))
        ax.plot([r[x] for r in members], [r[y] for r in members], "o-", label=label or y)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
