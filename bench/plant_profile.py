"""Where one communication step of ExudynCrane goes: time per internal method, in one process.

Full-scale ASPD + beam, sea state 4, tagline commands varying every step, 10 ms steps. Each
method of one ExudynCrane is wrapped with a timer; the rest of do_step is the difference.
docs/exudyn-performance.md section 6 quotes this.

    python bench/plant_profile.py [--steps 2000] [--tolerance 1e-8]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from plant_step import ship_inputs

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import full_scale
from exudyn_model.params import override

METHODS = (
    "_solve_step",
    "_update_outputs",
    "_place_structure",
    "_apply_tensions",
    "_gripper_slip",
    "_advance_winches",
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--tolerance", type=float, default=1e-8, help="Newton relative tolerance")
    args = ap.parse_args()
    p = override(full_scale("aspd", "sbp"), {"newton_relative_tolerance": args.tolerance})
    crane = ExudynCrane(p)
    crane.set_inputs(ship_inputs("full_scale", 0.0))
    tension = 0.5 * p.hook.mass * p.gravity / 10.0
    crane.set_inputs({f"tension_cmd_{j}": tension for j in range(1, 5)})
    crane.setup(0.0, {"tension_0": tension})
    spent = dict.fromkeys(METHODS, 0.0)

    def timed(name: str):
        inner = getattr(crane, name)

        def call(*a: object) -> object:
            start = time.perf_counter()
            result = inner(*a)
            spent[name] += time.perf_counter() - start
            return result

        return call

    for name in METHODS:
        setattr(crane, name, timed(name))
    h, total = 0.01, 0.0
    for k in range(args.steps):
        crane.set_inputs(ship_inputs("full_scale", k * h))
        crane.set_inputs(
            {f"tension_cmd_{j}": tension * (1 + 0.1 * math.sin(k * h + j)) for j in range(1, 5)}
        )
        start = time.perf_counter()
        crane.do_step(k * h, h)
        total += time.perf_counter() - start
    us = 1e6 / args.steps
    for name in METHODS:
        print(f"{name:18s} {spent[name] * us:7.1f} us/step")
    print(f"{'rest of do_step':18s} {(total - sum(spent.values())) * us:7.1f} us/step")
    print(f"{'total':18s} {total * us:7.1f} us/step = {h * args.steps / total:.1f}x real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
