"""Real-time factor of ExudynCrane alone, and where a communication step's time goes.

For hook (MTAS) and ASPD (MTAPS) suspensions with the slender beam, full scale and rig, at
10 ms and 1 ms communication steps, with the ship rolling and pitching (sea state 4 at full
scale, rig condition 1 on the rig) and constant tagline commands. The split: `solver` is
Exudyn's SolveSteps; `I/O` is everything else in do_step (inputs, winches, forces, outputs).

    python bench/plant_step.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import math
import time

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import full_scale, rig

SHIP = {
    "full_scale": (math.radians(6), 13.0, math.radians(1.5), 6.0),  # sea state 4
    "rig": (math.radians(4), 6.0, math.radians(3), 10.0),  # condition 1
}


def ship_inputs(config: str, t: float) -> dict[str, float]:
    ar, tr, ap, tp = SHIP[config]
    wr, wp = 2 * math.pi / tr, 2 * math.pi / tp
    return {
        "roll": ar * math.sin(wr * t),
        "roll_dot": ar * wr * math.cos(wr * t),
        "roll_ddot": -ar * wr * wr * math.sin(wr * t),
        "pitch": ap * math.sin(wp * t),
        "pitch_dot": ap * wp * math.cos(wp * t),
        "pitch_ddot": -ap * wp * wp * math.sin(wp * t),
    }


def measure(config: str, suspension: str, h: float, seconds: float) -> tuple[float, float, float]:
    params = (full_scale if config == "full_scale" else rig)(suspension, "sbp")
    crane = ExudynCrane(params)
    crane.set_inputs(ship_inputs(config, 0.0))
    tension = 0.5 * params.hook.mass * params.gravity / 10.0
    crane.set_inputs({f"tension_cmd_{j}": tension for j in range(1, 5)})
    crane.setup(0.0, {"tension_0": tension})
    solve_time = 0.0
    original = crane._solve_step

    def timed(t0: float, t1: float, t_comm: float) -> None:
        nonlocal solve_time
        start = time.perf_counter()
        original(t0, t1, t_comm)
        solve_time += time.perf_counter() - start

    crane._solve_step = timed  # time the solver step apart from the Python around it
    n = round(seconds / h)
    t0 = time.perf_counter()
    for k in range(n):
        crane.set_inputs(ship_inputs(config, k * h))
        crane.do_step(k * h, h)
        crane.get_outputs()
    wall = time.perf_counter() - t0
    crane.terminate()
    return seconds / wall, solve_time / n * 1e6, (wall - solve_time) / n * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per case")
    args = parser.parse_args()
    print(
        f"{'config':11s} {'suspension':10s} {'comm step':>9s} {'RTF':>8s} "
        f"{'solver us':>10s} {'I/O us':>8s}"
    )
    for config in ("full_scale", "rig"):
        for suspension in ("hook", "aspd"):
            for h in (0.01, 0.001):
                rtf, solve, io = measure(
                    config, suspension, h, args.seconds if h == 0.01 else args.seconds / 4
                )
                row = f"{config:11s} {suspension:10s} {h * 1000:7.0f}ms {rtf:8.1f}"
                print(f"{row} {solve:10.1f} {io:8.1f}")
    from exudyn_model.params import SolverSettings

    st = SolverSettings()
    print(
        f"target: >= 100x real time at 10 ms for full_scale aspd. Solver: inner step <= "
        f"{st.max_inner_step * 1000:g} ms, modified Newton, relative tolerance "
        f"{st.newton_relative_tolerance:g}, spectral radius {st.spectral_radius:g}"
    )


if __name__ == "__main__":
    main()
