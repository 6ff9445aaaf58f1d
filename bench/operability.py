"""Benchmark of `mtaps operability` on Dask: runs per minute with 1 and 2 LocalCluster workers
on the same small grid, the scaling efficiency, and what a realistic study takes by those rates.

    .venv/bin/python bench/operability.py [--fmus build/fmus] [--spec SPEC.toml]

The grid is the spec's (default: scenarios/operability/full_scale.toml) cut to 2 Hs x 2 Tp x
2 seeds of one controller (tension law), run at two durations (--durations, default 30 and
90 s simulated) with 1 and 2 workers, each into a fresh folder (nothing is resumed). Wall time
includes the cluster's start. Per run, wall = a + b x duration on one worker (b and a from the
two durations: the cluster's start cancels in b and is charged to a). Scaling efficiency =
rate(2 workers) / (2 x rate(1 worker)) at the longer duration. The realistic study (6 Hs x
5 Tp x 10 seeds x 2 controllers, 20 min runs) is estimated as ceil(runs / workers) x
(a + b x 1200) / efficiency, on this machine (2 workers) and on a 32-worker cluster of cores
like these (the 2-worker efficiency assumed to hold: an optimistic figure for 32).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.operability import spec as ops  # noqa: E402
from orchestrator.operability import study as op  # noqa: E402

REALISTIC = {"hs": 6, "tp": 5, "seeds": 10, "controllers": 2, "duration_s": 1200.0}


def small(spec: ops.Spec, duration: float) -> ops.Spec:
    controller = next(c for c in spec.controllers if c.mode == "tension_law")
    return dataclasses.replace(
        spec,
        name=f"bench_{duration:g}",
        hs_m=spec.hs_m[:2],
        tp_s=spec.tp_s[:2],
        heading_deg=spec.heading_deg[:1],
        seeds=spec.seeds[:2],
        controllers=(controller,),
        duration_s=duration,
        window_s=min(spec.window_s, duration),
    )


def timed(spec: ops.Spec, fmus: Path, workers: int, root: Path) -> tuple[float, int]:
    out = root / f"{spec.name}_w{workers}"
    t0 = time.perf_counter()
    result = op.run_study(
        spec, out, fmus, op.StudyOptions(workers=workers, show_progress=False, rerun=True)
    )
    wall = time.perf_counter() - t0
    if result.failed:
        raise SystemExit(f"bench: {len(result.failed)} runs failed: {result.failed[0]['error']}")
    return wall, result.executed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmus", default="build/fmus")
    ap.add_argument("--spec", default=str(REPO / "scenarios/operability/full_scale.toml"))
    ap.add_argument("--durations", type=float, nargs=2, default=(30.0, 90.0), metavar="S")
    args = ap.parse_args()
    base = ops.load_spec(args.spec)
    d1, d2 = args.durations
    load = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} "
          f"{load[2]:.2f} at the start")  # fmt: skip
    walls: dict[tuple[float, int], float] = {}
    with tempfile.TemporaryDirectory(prefix="bench_operability_") as tmp:
        for duration in (d1, d2):
            for workers in (1, 2):
                wall, n = timed(small(base, duration), Path(args.fmus), workers, Path(tmp))
                walls[(duration, workers)] = wall
                print(f"{n} runs of {duration:g} s, {workers} worker(s): {wall:.1f} s wall, "
                      f"{60.0 * n / wall:.1f} runs/min")  # fmt: skip
    n = len(op.plan(small(base, d1)))
    eff = {d: walls[(d, 1)] / (2.0 * walls[(d, 2)]) for d in (d1, d2)}
    print(f"scaling efficiency 1 -> 2 workers: {eff[d1]:.2f} ({d1:g} s runs), "
          f"{eff[d2]:.2f} ({d2:g} s runs)")  # fmt: skip
    b = (walls[(d2, 1)] - walls[(d1, 1)]) / (n * (d2 - d1))
    a = walls[(d1, 1)] / n - b * d1
    print(f"per run on one worker: {a:.2f} s + {b:.4f} s per simulated s "
          f"(real-time factor {1.0 / b:.0f})")  # fmt: skip
    r = REALISTIC
    runs = r["hs"] * r["tp"] * r["seeds"] * r["controllers"]
    per_run = a + b * r["duration_s"]
    print(f"realistic study: {r['hs']} Hs x {r['tp']} Tp x {r['seeds']} seeds x "
          f"{r['controllers']} controllers = {runs} runs of {r['duration_s'] / 60:g} min, "
          f"{per_run:.0f} s each on one worker")  # fmt: skip
    for workers, e in ((2, eff[d2]), (32, eff[d2])):
        hours = math.ceil(runs / workers) * per_run / min(e, 1.0) / 3600.0
        print(f"  on {workers} workers (efficiency {min(e, 1.0):.2f}): {hours:.2f} h")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
