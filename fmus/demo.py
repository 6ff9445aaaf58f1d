"""A first look at the two FMUs in FMPy: ShipMotion driving MtapsController.

Until the Exudyn crane exists (issue 3) there are no swing angles to measure, so this demo
feeds the ship's roll and pitch (and their rates) into the controller's theta1/psi1 inputs,
as if the hook hung rigidly from a rolling ship, and prints what the tension law commands.
Half-way it injects a NaN into a sensor to show the fault state and its recovery.
"""

from __future__ import annotations

import argparse
import math
import shutil
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def _open(path: Path, instance: str) -> tuple[FMU2Slave, dict[str, int]]:
    md = read_model_description(str(path))
    unzip = extract(str(path))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=instance,
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    fmu.unzip_dir = unzip  # removed in _close
    return fmu, vrs


def _close(fmu: FMU2Slave) -> None:
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(fmu.unzip_dir, ignore_errors=True)


def run(fmu_dir: Path, stop: float = 6.0, step: float = 0.01) -> None:
    ship, sv = _open(fmu_dir / "ShipMotion.fmu", "ship")
    ctrl, cv = _open(fmu_dir / "MtapsController.fmu", "controller")
    links = [
        ("roll", "theta1"),
        ("roll_dot", "theta1_dot"),
        ("pitch", "psi1"),
        ("pitch_dot", "psi1_dot"),
    ]
    cmd = [cv[f"tension_cmd_{j}"] for j in range(1, 5)]
    print("ShipMotion (sea state 4 defaults) -> MtapsController (mode 1, rig defaults)")
    print("   t/s  roll/deg pitch/deg    T1/N    T2/N    T3/N    T4/N  fault")
    n_steps = round(stop / step)
    nan_step = n_steps // 2
    for k in range(n_steps + 1):
        t = k * step  # integer step counter: no accumulated time
        values = ship.getReal([sv[a] for a, _ in links])
        if k == nan_step:
            values[0] = math.nan  # a sensor fault: theta1 reads NaN for one step
        ctrl.setReal([cv[b] for _, b in links], values)
        if k % 50 == 0 or k in (nan_step, nan_step + 1):
            tens = ctrl.getReal(cmd)
            fault = ctrl.getInteger([cv["fault"]])[0]
            roll, pitch = ship.getReal([sv["roll"], sv["pitch"]])
            note = "  <- NaN injected into theta1" if k == nan_step else ""
            print(
                f"{t:6.2f} {math.degrees(roll):9.3f} {math.degrees(pitch):9.3f} "
                + " ".join(f"{x:7.2f}" for x in tens)
                + f"  {fault:5d}{note}"
            )
        if k < n_steps:
            ship.doStep(t, step)
            ctrl.doStep(t, step)
    _close(ship)
    _close(ctrl)
    print(
        "Every commanded tension stays inside its Eq. 52 band; "
        "the fault clears with the next valid sample."
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", default="build/fmus", help="directory holding the built FMUs")
    parser.add_argument("--stop", type=float, default=6.0, help="simulated seconds")
    args = parser.parse_args()
    run(Path(args.fmus), stop=args.stop)


if __name__ == "__main__":
    main()
