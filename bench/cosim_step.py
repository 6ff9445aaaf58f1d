"""Co-simulation step cost, measured in one run.

(a) Real-time factor of the full MTAPS co-simulation (ShipMotion FMU -> Exudyn crane ->
    MtapsController FMU, full scale with the ASPD and the slender beam, sea state 4) at 10 ms
    and 1 ms communication steps.
(b) Orchestrator overhead per step for the two FMUs alone (ShipMotion -> MtapsController, the
    four angle/rate links), our Master against libcosim (libcosimpy) stepping the same two
    FMUs with the same step, printed as a ratio.
(c) The whole system exported by `mtaps export-osp` (ShipMotion + Crane.fmu + MtapsController,
    the rig's Table 4 condition 1 'with' scenario) run in libcosim beside `mtaps run` of the
    same scenario: CPU time of each and the ratio libcosim / mtaps run, and the maximum angle
    difference between the two. Needs Crane.fmu in --fmus (skipped without it).

    python bench/cosim_step.py [--fmus build/fmus] [--seconds 20] [--export-seconds 30]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from orchestrator.fmu import FmuComponent
from orchestrator.master import Connection, Master
from orchestrator.run import build_master
from orchestrator.scenario.reader import load_scenario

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


def exported_vs_mtaps_run(fmus: Path, seconds: float) -> tuple[float, float, float]:
    """(CPU s of `mtaps run`, CPU s of libcosim on the exported folder, max angle difference
    in deg) for the Table 4 condition 1 'with' scenario shortened to `seconds`."""
    import math

    from orchestrator.osp.export_osp import export_scenario
    from orchestrator.osp.run import run_exported
    from orchestrator.run import Recorder, execute
    from orchestrator.system import build_system

    src = Path(__file__).resolve().parents[1] / "scenarios/paper/table4_condition_1_with.toml"
    text = src.read_text().replace("stop = 120.0", f"stop = {seconds!r}")
    text = text.replace("window_s = 60.0", f"window_s = {seconds!r}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / src.name
        path.write_text(text)
        sc = load_scenario(path, fmus)
        export_scenario(sc, fmus, Path(tmp) / "osp")
        recorder = Recorder(sc.n_steps)
        system = build_system(sc)
        t0 = time.process_time()
        done = execute(system, sc.n_steps, [recorder])
        ours = time.process_time() - t0
        if done.error is not None:
            raise RuntimeError(str(done.error))
        t0 = time.process_time()
        frame = run_exported(Path(tmp) / "osp")
        theirs = time.process_time() - t0
    series = recorder.series()
    diff = max(
        float(abs(series[f"crane.{a}"] - frame[f"crane.{a}"].to_numpy()).max())
        for a in ("theta1", "psi1", "theta2", "psi2")
    )
    return ours, theirs, math.degrees(diff)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmus", default="build/fmus")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--steps", type=int, default=20000, help="steps for part (b)")
    parser.add_argument(
        "--export-seconds", type=float, default=30.0, help="simulated seconds for part (c)"
    )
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
    print(
        f"(c) exported system (mtaps export-osp) in libcosim vs mtaps run, rig Table 4 "
        f"condition 1 'with', {args.export_seconds:g} s, CPU time:"
    )
    if not (fmus / "Crane.fmu").is_file():
        print(f"    skipped: no Crane.fmu in {fmus} (mtaps build-fmus builds it)")
        return
    ours_s, lib_s, diff = exported_vs_mtaps_run(fmus, args.export_seconds)
    n = round(args.export_seconds / 0.01)
    print(f"    mtaps run        {ours_s:7.2f} s  ({ours_s / n * 1e6:7.1f} us per step)")
    print(f"    libcosim         {lib_s:7.2f} s  ({lib_s / n * 1e6:7.1f} us per step)")
    print(f"    ratio libcosim / mtaps run {lib_s / ours_s:5.2f}")
    print(f"    max angle difference libcosim - mtaps run {diff:.2g} deg")


if __name__ == "__main__":
    main()
