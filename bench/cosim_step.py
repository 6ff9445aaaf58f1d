"""Co-simulation step cost, measured in one run.

(a) Real-time factor of the full MTAPS co-simulation (ShipMotion FMU -> Exudyn crane ->
    MtapsController FMU, full scale with the ASPD and the slender beam, sea state 4) at 10 ms
    and 1 ms communication steps.
(b) Orchestrator overhead per step for the two FMUs alone (ShipMotion -> MtapsController, the
    four angle/rate links), our Master against libcosim (libcosimpy) stepping the same two
    FMUs with the same step, printed as a ratio.

    python bench/cosim_step.py [--fmus build/fmus] [--seconds 20]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from orchestrator.fmu import FmuComponent
from orchestrator.master import Connection, Master
from orchestrator.run import build_master
from orchestrator.scenario import load_scenario

LINKS = [
    ("roll", "theta1"),
    ("roll_dot", "theta1_dot"),
    ("pitch", "psi1"),
    ("pitch_dot", "psi1_dot"),
]
SCENARIO = """
name = "bench_full_scale_aspd"
[time]
stop = {stop}
step = {step}
[plant]
config = "full_scale"
payload = "sbp"
suspension = "aspd"
[ship]
preset = "sea_state_4"
[controller]
mode = "tension_law"
"""


def full_cosim_rtf(fmus: Path, step: float, seconds: float) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_text(SCENARIO.format(stop=seconds, step=step))
        sc = load_scenario(path, fmus)
        master, params = build_master(sc, [])
        master.initialize(params)
        n = round(seconds / step)
        t0 = time.perf_counter()
        master.run(n)
        wall = time.perf_counter() - t0
        master.terminate()
    return seconds / wall


def ours_two_fmus(fmus: Path, step: float, n: int) -> float:
    ship = FmuComponent(fmus / "ShipMotion.fmu", "ship")
    ctrl = FmuComponent(fmus / "MtapsController.fmu", "controller")
    conns = [Connection(f"ship.{a}", f"controller.{b}") for a, b in LINKS]
    master = Master([ship, ctrl], conns, step)
    master.initialize({})
    t0 = time.perf_counter()
    master.run(n)
    wall = time.perf_counter() - t0
    master.terminate()
    return wall / n * 1e6


def libcosim_two_fmus(fmus: Path, step: float, n: int, per_call: bool) -> float:
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    vr_s = {
        v.name: v.valueReference
        for v in read_model_description(str(fmus / "ShipMotion.fmu")).modelVariables
    }
    vr_c = {
        v.name: v.valueReference
        for v in read_model_description(str(fmus / "MtapsController.fmu")).modelVariables
    }
    ex = CosimExecution.from_step_size(step_size=round(step * 1e9))
    s = ex.add_local_slave(
        CosimLocalSlave(fmu_path=str(fmus / "ShipMotion.fmu"), instance_name="ship")
    )
    c = ex.add_local_slave(
        CosimLocalSlave(fmu_path=str(fmus / "MtapsController.fmu"), instance_name="controller")
    )
    for a, b in LINKS:
        ex.connect_real_variables(s, vr_s[a], c, vr_c[b])
    ex.step(1)  # initialisation happens on the first step
    t0 = time.perf_counter()
    if per_call:
        for _ in range(n):
            ex.step(1)
    else:
        ex.step(n)
    wall = time.perf_counter() - t0
    return wall / n * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", default="build/fmus")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--steps", type=int, default=20000, help="steps for part (b)")
    args = parser.parse_args()
    fmus = Path(args.fmus)
    print("(a) full MTAPS co-simulation, full scale, ASPD + beam, sea state 4")
    for step in (0.01, 0.001):
        seconds = args.seconds if step == 0.01 else args.seconds / 5
        rtf = full_cosim_rtf(fmus, step, seconds)
        print(
            f"    comm step {step * 1000:4.0f} ms: {rtf:7.1f}x real time (target >= 100x at 10 ms)"
        )
    print("(b) two FMUs alone (ShipMotion -> MtapsController), 10 ms steps, per step:")
    ours = ours_two_fmus(fmus, 0.01, args.steps)
    lib_py = libcosim_two_fmus(fmus, 0.01, args.steps, per_call=True)
    lib_c = libcosim_two_fmus(fmus, 0.01, args.steps, per_call=False)
    print(f"    mtaps Master                       {ours:8.2f} us")
    for label, value in (("step(1) from Python", lib_py), ("step(n) in one C++ call", lib_c)):
        print(
            f"    libcosim, {label:24s} {value:8.2f} us   ratio ours/libcosim {ours / value:5.2f}"
        )
    print("    target: ours <= libcosim's (ratio <= 1)")


if __name__ == "__main__":
    main()
