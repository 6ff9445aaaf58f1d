"""The periodic bound's LP time, state-space form against the dense cutting planes (a ratio).

    .venv/bin/python bench/bound_speed.py [--control-dt 0.4] [--dense] [CASE ...]

CASE: the cases `mtaps tables --bound` computes (the positioning scenarios). Each line: the
state-space form's bound (against the linear model's uncontrolled run, so no Exudyn run is
timed) and its LP seconds; with --dense also the dense form's, in the same process, and the
ratio dense / state-space of the LP seconds and the difference of the bounds in points. The
dense form takes minutes a case (sea state 4: 300 s at load 8), hence off by default.
"""

from __future__ import annotations

import argparse
import os
import time

from orchestrator.control.bound import LPSettings, compute_bound

CASES = {
    "ss4": "scenarios/paper/table2_sea_state_4_positioning.toml",
    "ss5": "scenarios/paper/table2_sea_state_5_positioning.toml",
    "rig1_hook": "scenarios/paper/table4_condition_1_positioning.toml",
    "rig2_hook": "scenarios/paper/table4_condition_2_positioning.toml",
    "rig1_aspd": "scenarios/paper/table5_condition_1_positioning.toml",
}


def _run(path: str, control_dt: float, form: str) -> tuple[float, float, float]:
    """(average reduction against the linear model, LP seconds, wall seconds)."""
    t0 = time.perf_counter()
    r = compute_bound(path, {}, reference="linear", settings=LPSettings(control_dt, form=form))
    return r.average_reduction, r.summary["lp"]["solve_s"], time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--control-dt", type=float, default=0.4, help="as `mtaps tables` (0.4 s)")
    ap.add_argument("--dense", action="store_true", help="also the dense form (slow)")
    args = ap.parse_args()
    print(f"load {os.getloadavg()[0]:.1f}", flush=True)
    for name in args.cases:
        red, lp_s, wall = _run(CASES[name], args.control_dt, "auto")
        line = f"{name:10s} state-space {100 * red:6.2f} %, LP {lp_s:6.2f} s (wall {wall:6.2f} s)"
        if args.dense:
            red_d, lp_d, _ = _run(CASES[name], args.control_dt, "dense")
            line += (
                f"; dense {100 * red_d:6.2f} %, LP {lp_d:7.2f} s: ratio {lp_d / lp_s:5.1f}x, "
                f"difference {100 * (red - red_d):+.3f} points"
            )
        print(line, flush=True)


if __name__ == "__main__":
    main()
