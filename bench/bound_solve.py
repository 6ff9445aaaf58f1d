"""`mtaps bound` per paper case: the bound, the LP's size and its solve time (printed figures).

    .venv/bin/python bench/bound_solve.py [--control-dt 0.2] [CASE ...]

CASE names below; each line: average bound reduction (against the Exudyn uncontrolled run and
against the linear model's), LP variables and rows, cutting-plane rounds, LP seconds.
"""

from __future__ import annotations

import argparse

from orchestrator.control.bound import LPSettings, compute_bound

CASES = {
    "rig1_aspd": ("scenarios/paper/table5_condition_1_with.toml", {}),
    "rig2_aspd": (
        "scenarios/paper/table5_condition_1_with.toml",
        {"ship.preset": "rig_condition_2"},
    ),
    "rig1_regular": ("scenarios/paper/table4_condition_1_with.toml", {}),
    "rig2_regular": ("scenarios/paper/table4_condition_2_with.toml", {}),
    "ss4_aspd": ("scenarios/paper/table2_sea_state_4_mtaps.toml", {}),
    "ss5_aspd": ("scenarios/paper/table2_sea_state_5_mtaps.toml", {}),
    "rig1_drop_0.12": ("scenarios/paper/table5_condition_1_with.toml", {"hook.tagline_drop": 0.12}),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--control-dt", type=float, default=0.2)
    args = ap.parse_args()
    settings = LPSettings(control_dt=args.control_dt)
    for name in args.cases:
        path, overrides = CASES[name]
        r = compute_bound(path, overrides, settings=settings)
        lp, av = r.summary["lp"], r.summary["average"]
        print(
            f"{name:16s} bound {100 * av['reduction']:5.1f} % (linear ref. "
            f"{100 * av['reduction_linear']:5.1f} %), pretension only "
            f"{100 * av['pretension_reduction']:5.1f} %; LP {lp['variables']} variables x "
            f"{lp['rows']} rows, {lp['rounds']} rounds, {lp['solve_s']:.1f} s",
            flush=True,
        )


if __name__ == "__main__":
    main()
