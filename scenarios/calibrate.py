"""Calibrate the full-scale plant's unknowns against the paper's UNCONTROLLED rows only.

The paper (Table 1) gives the full-scale crane's jib geometry but not the hoist length L1,
the beam length (2 L2), the slew angle, or where the ship rotates about. This script fits
those to Table 2's "without" column (sea states 4 and 5, taglines detached, 8 amplitudes) and
nothing else: the controlled rows are never looked at, so the control results stay a test of
the model rather than an input to it.

    python scenarios/calibrate.py [--workers 2] [--out scenarios/calibration.json]
    python scenarios/calibrate.py --reduced   # the reduced search the unit test reruns

Method (deterministic, so the result is reproducible):
1. a coarse grid over slew {0, 90 deg} x jib-foot height above the rotation centre x L1 x
   beam length; every point runs both uncontrolled sea-state scenarios through the normal
   scenario path (`orchestrator.sweep.run_point`) on a Dask LocalCluster;
2. Nelder-Mead (fixed start simplex, fixed iteration budget) from the best grid point, slew
   held at that point's value.
Cost: mean squared log-ratio ours/paper over the 8 cells (a factor 2 high or low costs the
same). A run that fails or flips over costs 10.

The result (parameters, every cell ours vs paper, the cost, the evaluation count) goes to
scenarios/calibration.json; exudyn_model/configs.py takes its values from there by hand and a
unit test keeps the two equal.

`--reduced` runs the same search on REDUCED (four grid points, two Nelder-Mead iterations,
10-s runs: seconds, not hours) into tests/data/golden/calibration_reduced.json; the unit test
reruns it and compares, so a change to the search (grid, cost, simplex rules, overrides)
shows in the fast suite. 10-s costs are not the 120-s ones: it checks that the search
reproduces, while tests/paper checks that calibration.json still fits.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.sweep import apply_point, map_on_dask, run_point  # noqa: E402
from orchestrator.tables import load_paper  # noqa: E402

ANGLES = ("theta1", "psi1", "theta2", "psi2")
SEA_STATES = (4, 5)
BASE = REPO / "scenarios" / "paper" / "table2_sea_state_{}_without.toml"
FAILED_COST = 10.0
DEG = math.pi / 180.0

# name -> (scenario override path, grid values, lower bound, upper bound)
PARAMS: dict[str, tuple[str, list[float], float, float]] = {
    "foot_height_m": ("plant.params.base_offset", [-25.0, -15.0, -5.0], -30.0, 30.0),
    "hoist_length_m": ("plant.params.hoist.length", [2.0, 5.0, 10.0], 1.0, 40.0),
    "beam_length_m": ("plant.params.payload.length", [4.0, 10.0], 1.0, 30.0),
}
SLEWS_DEG = [0.0, 90.0]

#: the reduced search (`--reduced`, tests/unit/test_calibration.py): four points of the grid
#: around its stored best, two Nelder-Mead iterations, runs of 10 s judged on their last 5 s
REDUCED: dict[str, Any] = {
    "slews_deg": [0.0, 90.0],
    "grid": {"foot_height_m": [-15.0, -25.0], "hoist_length_m": [2.0], "beam_length_m": [4.0]},
    "iterations": 2,
    "run": {"time.stop": 10.0, "evaluation.window_s": 5.0},
}
REDUCED_OUT = REPO / "tests" / "data" / "golden" / "calibration_reduced.json"


def targets() -> dict[tuple[int, str], float]:
    """Table 2's uncontrolled amplitudes, deg, by (sea state, angle)."""
    out = {}
    for row in load_paper():
        if row.table == 2 and "without" in row.values:
            out[(int(row.case.rsplit("_", 1)[1]), row.angle)] = row.values["without"]
    return out


def point_overrides(slew_deg: float, values: dict[str, float]) -> dict[str, Any]:
    point: dict[str, Any] = {"plant.params.slew": slew_deg * DEG}
    for name, value in values.items():
        path = PARAMS[name][0]
        point[path] = [0.0, 0.0, value] if name == "foot_height_m" else value
    return point


class Evaluator:
    """Runs candidate parameter sets (both sea states each) on one Dask cluster, or one
    after another in this process with workers = 0. `run_overrides` (scenario keys, e.g.
    "time.stop") apply to every run."""

    def __init__(
        self,
        workers: int,
        fmu_dir: Path,
        out_dir: Path,
        run_overrides: dict[str, Any] | None = None,
    ) -> None:
        self.workers, self.fmu_dir, self.out_dir = workers, fmu_dir, out_dir
        self.run_overrides = dict(run_overrides or {})
        self.target = targets()
        self.history: list[dict[str, Any]] = []
        self.base = {ss: tomllib.loads(Path(str(BASE).format(ss)).read_text()) for ss in SEA_STATES}

    def run(self, candidates: list[tuple[float, dict[str, float]]]) -> list[float]:
        args = []
        for slew, values in candidates:
            for ss in SEA_STATES:
                k = len(self.history) * 2 + len(args)
                point = {**self.run_overrides, **point_overrides(slew, values)}
                raw = apply_point(self.base[ss], point)
                raw["name"] = f"calibrate_{k:04d}"
                args.append((k, raw, str(BASE).format(ss), str(self.fmu_dir), str(self.out_dir)))
        if self.workers == 0:
            results = [run_point(*a) for a in args]
        else:
            results = map_on_dask(run_point, args, self.workers, None)
        costs = []
        for i, (slew, values) in enumerate(candidates):
            amps: dict[str, float] = {}
            errors = []
            for j, ss in enumerate(SEA_STATES):
                res = results[2 * i + j]
                if res["error"]:
                    errors.append(f"sea state {ss}: {res['error']}")
                    continue
                for a in ANGLES:
                    amps[f"ss{ss}.{a}"] = res["metrics"]["angles_deg"][a]["amplitude"]
            cost = self.cost(amps) if not errors else FAILED_COST
            self.history.append(
                {"slew_deg": slew, **values, "cost": cost, "amplitudes_deg": amps, "errors": errors}
            )
            costs.append(cost)
        return costs

    def cost(self, amps: dict[str, float]) -> float:
        terms = []
        for (ss, angle), paper in self.target.items():
            ours = amps[f"ss{ss}.{angle}"]
            if not (math.isfinite(ours) and ours > 0) or ours > 90.0:
                return FAILED_COST  # flipped over or diverged
            terms.append(math.log(ours / paper) ** 2)
        return sum(terms) / len(terms)


def clip(values: dict[str, float]) -> dict[str, float]:
    return {k: min(max(v, PARAMS[k][2]), PARAMS[k][3]) for k, v in values.items()}


def nelder_mead(
    ev: Evaluator, slew: float, start: dict[str, float], iterations: int
) -> tuple[dict[str, float], float]:
    """Plain Nelder-Mead on the continuous parameters (batched: each step's trial points go
    to the cluster together, so two workers stay busy)."""
    names = list(start)
    x0 = [start[n] for n in names]
    simplex = [x0] + [
        [x0[i] + (0.25 * abs(x0[i]) + 1.0 if i == j else 0.0) for i in range(len(x0))]
        for j in range(len(x0))
    ]

    def as_values(x: list[float]) -> dict[str, float]:
        return clip(dict(zip(names, x, strict=True)))

    costs = ev.run([(slew, as_values(x)) for x in simplex])
    for _ in range(iterations):
        order = sorted(range(len(simplex)), key=lambda i: costs[i])
        simplex, costs = [simplex[i] for i in order], [costs[i] for i in order]
        centroid = [sum(v[i] for v in simplex[:-1]) / len(names) for i in range(len(names))]
        worst = simplex[-1]
        reflect = [c + (c - w) for c, w in zip(centroid, worst, strict=True)]
        expand = [c + 2.0 * (c - w) for c, w in zip(centroid, worst, strict=True)]
        contract = [c + 0.5 * (w - c) for c, w in zip(centroid, worst, strict=True)]
        c_r, c_e, c_c = ev.run([(slew, as_values(x)) for x in (reflect, expand, contract)])
        if c_e < c_r and c_e < costs[0]:
            simplex[-1], costs[-1] = expand, c_e
        elif c_r < costs[-2]:
            simplex[-1], costs[-1] = reflect, c_r
        elif c_c < costs[-1]:
            simplex[-1], costs[-1] = contract, c_c
        else:  # shrink toward the best
            best = simplex[0]
            simplex = [best] + [
                [b + 0.5 * (v - b) for b, v in zip(best, x, strict=True)] for x in simplex[1:]
            ]
            costs = [costs[0], *ev.run([(slew, as_values(x)) for x in simplex[1:]])]
    i = min(range(len(simplex)), key=lambda k: costs[k])
    return as_values(simplex[i]), costs[i]


def grid_points(
    grid: dict[str, Sequence[float]], slews_deg: Sequence[float]
) -> list[tuple[float, dict[str, float]]]:
    """Stage 1's points: every slew x the product of the parameters' grid values."""
    names = list(grid)
    return [
        (slew, dict(zip(names, combo, strict=True)))
        for slew in slews_deg
        for combo in itertools.product(*(grid[n] for n in names))
    ]


def search(
    ev: Evaluator, grid: list[tuple[float, dict[str, float]]], iterations: int
) -> dict[str, Any]:
    """Stage 1 (the grid) then stage 2 (Nelder-Mead from its best point, slew held), unrounded:
    the fitted slew, values and cost, the final point's amplitudes, every grid point's cost,
    the grid's best point, every point evaluated (the search's path) and their count."""
    print(f"stage 1: {len(grid)} grid points x {len(SEA_STATES)} sea states", flush=True)
    grid_costs = ev.run(grid)
    best = min(range(len(grid)), key=lambda i: grid_costs[i])
    slew, start = grid[best]
    print(f"best grid point: slew {slew} deg, {start}, cost {grid_costs[best]:.4f}", flush=True)
    print(f"stage 2: Nelder-Mead, {iterations} iterations", flush=True)
    values, cost = nelder_mead(ev, slew, start, iterations)
    final = next(h for h in ev.history if h["cost"] == cost and h["slew_deg"] == slew)
    return {
        "slew_deg": slew,
        "values": values,
        "cost": cost,
        "amplitudes_deg": final["amplitudes_deg"],
        "grid": [
            {"slew_deg": s, **v, "cost": c} for (s, v), c in zip(grid, grid_costs, strict=True)
        ],
        "grid_best": {"slew_deg": slew, **start, "cost": grid_costs[best]},
        "trials": [{k: v for k, v in h.items() if k != "amplitudes_deg"} for h in ev.history],
        "evaluations": len(ev.history),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2, help="0: in this process, no cluster")
    ap.add_argument("--iterations", type=int, default=15, help="Nelder-Mead iterations")
    ap.add_argument("--fmus", default=str(REPO / "build" / "fmus"))
    ap.add_argument("--work", default="/tmp/mtaps-calibrate", help="scratch directory")
    ap.add_argument("--out", help="default scenarios/calibration.json (--reduced: REDUCED_OUT)")
    ap.add_argument("--reduced", action="store_true", help="the reduced search (REDUCED)")
    args = ap.parse_args(argv)

    if args.reduced:
        ev = Evaluator(args.workers, Path(args.fmus).resolve(), Path(args.work), REDUCED["run"])
        grid = grid_points(REDUCED["grid"], REDUCED["slews_deg"])
        found = search(ev, grid, REDUCED["iterations"])
        reduced = {
            "what": "calibrate.py's search on its REDUCED grid (a reproducibility check)",
            "command": "python scenarios/calibrate.py --reduced",
            "reduced": REDUCED,
            **found,
        }
        Path(args.out or REDUCED_OUT).write_text(json.dumps(reduced, indent=2) + "\n")
        print(json.dumps(reduced, indent=2))
        return 0

    ev = Evaluator(args.workers, Path(args.fmus).resolve(), Path(args.work))
    found = search(ev, grid_points({n: PARAMS[n][1] for n in PARAMS}, SLEWS_DEG), args.iterations)
    slew, values, cost = found["slew_deg"], found["values"], found["cost"]
    cells = {
        f"ss{ss}.{a}": {
            "paper_deg": paper,
            "ours_deg": round(found["amplitudes_deg"][f"ss{ss}.{a}"], 3),
        }
        for (ss, a), paper in ev.target.items()
    }
    result = {
        "what": "full-scale plant unknowns fitted to Table 2's uncontrolled column only",
        "command": "python scenarios/calibrate.py",
        "cost": "mean squared log-ratio ours/paper over the 8 cells",
        "slew_deg": slew,
        **{k: round(v, 3) for k, v in values.items()},
        "final_cost": round(cost, 5),
        "rms_ratio_error_pct": round(100 * (math.exp(math.sqrt(cost)) - 1), 1),
        "cells": cells,
        "evaluations": len(ev.history),
        "grid_best": {**found["grid_best"], "cost": round(found["grid_best"]["cost"], 5)},
    }
    Path(args.out or REPO / "scenarios" / "calibration.json").write_text(
        json.dumps(result, indent=2) + "\n"
    )
    Path(args.work, "history.json").write_text(json.dumps(ev.history, indent=1))
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
