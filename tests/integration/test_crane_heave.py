"""Heave: the crane base's vertical translation in the prescribed ship motion.

- a pure regular heave moves the hook with the ship and the hoist rope's tension by m a;
- heave = 0 given explicitly gives the same bits as the default;
- a sea-fastened hook heaves with the jib (crane-frame position and angles unchanged);
- ShipMotion.fmu's heave reaches the crane through the default wiring;
- a paper scenario's swing angles equal, bit for bit, a snapshot (tests/data/golden/; the
  "tables unchanged" check made when heave was added, rewritten once since, when the rope's
  damper got the jib head's roll/pitch velocity before the initial accelerations, issue 32:
  Table 4 condition 1 moved by at most 4e-6 deg over those 30 s).

Regenerate the snapshot (only when a change is meant to alter the paper's results) with
`PYTHONPATH=. python tests/integration/test_crane_heave.py --write-golden FMU_DIR`.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "data" / "golden" / "table4_condition_1_with_30s.csv"
GOLDEN_SCENARIO = REPO / "scenarios" / "paper" / "table4_condition_1_with.toml"
GOLDEN_STOP_S = 30.0
#: every GOLDEN_EVERY-th communication point goes into the snapshot (0.1 s: 301 rows)
GOLDEN_EVERY = 10
GOLDEN_COLUMNS = ("crane.theta1", "crane.psi1", "crane.theta2", "crane.psi2")


def golden_rows(fmu_dir: Path) -> tuple[list[str], np.ndarray]:
    """The snapshot's columns and rows: time and the swing angles of GOLDEN_SCENARIO run to
    GOLDEN_STOP_S, at every GOLDEN_EVERY-th communication point."""
    from orchestrator.run import Recorder, execute
    from orchestrator.scenario.reader import load_scenario
    from orchestrator.system import build_system

    sc = load_scenario(GOLDEN_SCENARIO, fmu_dir)
    n_steps = round(GOLDEN_STOP_S / sc.step)
    recorder = Recorder(n_steps)
    done = execute(build_system(sc), n_steps, [recorder])
    if done.error is not None:
        raise done.error
    series = recorder.series()
    rows = np.column_stack([series["time"], *(series[c] for c in GOLDEN_COLUMNS)])
    return ["time", *GOLDEN_COLUMNS], rows[::GOLDEN_EVERY]


def read_golden(path: Path = GOLDEN) -> tuple[list[str], np.ndarray]:
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    header = lines[0].split(",")
    rows = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    return header, rows


def write_golden(fmu_dir: Path, path: Path = GOLDEN) -> None:
    """Write the snapshot; its header names the commit and the command that produced it."""
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=REPO
    ).stdout.strip()
    columns, rows = golden_rows(fmu_dir)
    lines = [
        f"# {GOLDEN_SCENARIO.relative_to(REPO)} run to {GOLDEN_STOP_S:g} s, every "
        f"{GOLDEN_EVERY}th communication point; produced at commit {commit}",
        "# by: PYTHONPATH=. python tests/integration/test_crane_heave.py --write-golden FMU_DIR",
        "# values: repr() of the doubles (read back exactly)",
        ",".join(columns),
        *(",".join(repr(float(x)) for x in row) for row in rows),
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


# ---- heave on the plant -------------------------------------------------------------------

#: a regular heave: 0.5 m amplitude, 8 s period (the rig hoist's pendulum period is 2.2 s, its
#: axial mode 0.04 s: the hook follows quasi-statically)
HEAVE_AMPLITUDE, HEAVE_PERIOD = 0.5, 8.0
STEP = 0.01


def heave_motion(t: float, amplitude: float = HEAVE_AMPLITUDE) -> dict[str, float]:
    w = 2 * math.pi / HEAVE_PERIOD
    return {
        "heave": amplitude * math.sin(w * t),
        "heave_dot": amplitude * w * math.cos(w * t),
        "heave_ddot": -amplitude * w * w * math.sin(w * t),
    }


def ship_motion(t: float) -> dict[str, float]:
    """Rig condition 1's roll and pitch (4 deg / 6 s, 3 deg / 10 s)."""
    out = {}
    for axis, amp, period in (("roll", 4.0, 6.0), ("pitch", 3.0, 10.0)):
        a, w = math.radians(amp), 2 * math.pi / period
        out[axis] = a * math.sin(w * t)
        out[f"{axis}_dot"] = a * w * math.cos(w * t)
        out[f"{axis}_ddot"] = -a * w * w * math.sin(w * t)
    return out


def run_crane(crane, inputs, seconds: float, probe=None) -> dict[str, np.ndarray]:
    """Step `crane` with inputs(t) set before each step; its outputs (and probe(crane)'s
    values) after set-up and after every step."""
    rows = []
    crane.set_inputs(inputs(0.0))
    for k in range(round(seconds / STEP)):
        t = k * STEP
        crane.set_inputs(inputs(t))
        crane.do_step(t, STEP)
        row = dict(crane.get_outputs())
        if probe:
            row |= probe(crane)
        rows.append(row)
    return {key: np.array([r[key] for r in rows]) for key in rows[0]}


def _hook_probe(crane) -> dict[str, float]:
    """The hook's world height and the hoist rope's tension (not crane outputs)."""
    import exudyn as exu

    ov = exu.OutputVariableType
    hd = crane._handles
    z = float(crane.mbs.GetNodeOutput(hd.hook_node, ov.Position)[2])
    return {
        "hook_world_z": z,
        "rope_tension": float(crane.mbs.GetObjectOutput(hd.hoist, ov.ForceLocal)),
    }


def test_pure_heave_lifts_the_hook_and_loads_the_rope_by_m_a():
    """A regular heave, hook + regular payload, no taglines: the hook rides up and down with
    the ship (hoist length constant, no swing) and the rope carries m (g + heave_ddot)."""
    from exudyn_model.component import ExudynCrane
    from exudyn_model.configs import rig

    p = rig("hook", "regular")
    crane = ExudynCrane(p)
    crane.set_inputs(heave_motion(0.0))
    crane.setup(0.0, {"taglines": 0})
    z0 = _hook_probe(crane)["hook_world_z"]
    length0 = crane.get_outputs()["hoist_length"]
    n = round(16.0 / STEP)  # two heave periods
    out = run_crane(crane, heave_motion, 16.0, _hook_probe)
    t_end = (np.arange(n) + 1) * STEP  # the outputs are at each step's end
    heave = np.array([heave_motion(t)["heave"] for t in t_end])
    accel = np.array([heave_motion(t)["heave_ddot"] for t in t_end])
    m, g, k = p.hanging_mass, p.gravity, p.hoist.stiffness
    # the hook follows the ship in z (to 0.1 mm of a 0.5 m heave); the rope keeps its length
    # but for its elastic stretch under the inertial load, m a / k (12 um here)
    assert np.max(np.abs(out["hook_world_z"] - z0 - heave)) < 1e-4
    assert np.ptp(out["hook_world_z"]) > 1.9 * HEAVE_AMPLITUDE
    assert np.max(np.abs(out["hoist_length"] - length0 - m * accel / k)) < 1e-6
    # a vertical base motion swings nothing
    for a in ("theta1", "psi1"):
        assert np.max(np.abs(out[a])) < 1e-9, a
    # tension: m (g + a), the inertial part (m A w^2 = 4.9 N) to 2 % of its amplitude (the
    # structure's step-end pose is a Taylor step: its O(h^3) error on the stiff rope, and the
    # axial mode at 161 rad/s, leave 0.04 N)
    inertial = m * HEAVE_AMPLITUDE * (2 * math.pi / HEAVE_PERIOD) ** 2
    error = out["rope_tension"] - m * (g + accel)
    assert np.max(np.abs(error)) < 0.02 * inertial, (np.max(np.abs(error)), inertial)
    assert np.ptp(out["rope_tension"]) > 1.9 * inertial  # it does oscillate


def test_sea_fastened_hook_heaves_with_the_jib():
    """Heave with roll and pitch, hook held to the jib: crane-frame hook position and angles
    stay put while the structure moves up and down."""
    from exudyn_model.component import ExudynCrane
    from exudyn_model.configs import rig

    crane = ExudynCrane(rig("hook", "regular"))

    def inputs(t: float) -> dict[str, float]:
        return ship_motion(t) | heave_motion(t)

    crane.set_inputs(inputs(0.0))
    crane.setup(0.0, {"taglines": 0, "sea_fastened": 1})
    start = crane.get_outputs()
    out = run_crane(crane, inputs, 6.0, _hook_probe)
    for c in ("hook_x", "hook_y", "hook_z"):
        assert np.max(np.abs(out[c] - start[c])) < 1e-6, c
    for a in ("theta1", "psi1", "theta1_dot", "psi1_dot"):
        assert np.max(np.abs(out[a])) < 1e-5, a
    assert np.ptp(out["hook_world_z"]) > 1.5 * HEAVE_AMPLITUDE


def test_ship_motion_fmu_heave_reaches_the_crane(ship_fmu):
    """End to end: ShipMotion.fmu's regular heave, wired by the default SHIP_TO_CRANE,
    lifts the hook with the ship and loads the rope by m (g + a)."""
    from exudyn_model.component import ExudynCrane
    from exudyn_model.configs import rig
    from orchestrator.fmu import FmuComponent
    from orchestrator.master import Connection, Master
    from orchestrator.system import SHIP_TO_CRANE

    p = rig("hook", "regular")
    ship, crane = FmuComponent(ship_fmu, "ship"), ExudynCrane(p, "crane")
    master = Master([ship, crane], [Connection(s, t) for s, t in SHIP_TO_CRANE], STEP)
    motion = {"roll_amplitude": 0.0, "pitch_amplitude": 0.0}  # heave alone
    motion |= {"heave_amplitude": HEAVE_AMPLITUDE, "heave_period": HEAVE_PERIOD}
    master.initialize({"ship": motion, "crane": {"taglines": 0}})
    try:
        z0 = _hook_probe(crane)["hook_world_z"]
        rows = []
        for _ in range(round(HEAVE_PERIOD / STEP)):
            master.step()
            rows.append(_hook_probe(crane) | {"heave": ship.get_outputs()["heave"]})
    finally:
        ship.terminate()
        crane.terminate()
    z = np.array([r["hook_world_z"] for r in rows])
    heave = np.array([r["heave"] for r in rows])
    assert np.ptp(heave) > 1.9 * HEAVE_AMPLITUDE  # the FMU heaves
    # Jacobi: the crane steps from the ship's values at the step's start, so the hook lags
    # the ship's output by up to one step's heave (A w h = 4 mm)
    lag = HEAVE_AMPLITUDE * 2 * math.pi / HEAVE_PERIOD * STEP
    assert np.max(np.abs(z - z0 - heave)) < 1.1 * lag
    tension = np.array([r["rope_tension"] for r in rows])
    inertial = p.hanging_mass * HEAVE_AMPLITUDE * (2 * math.pi / HEAVE_PERIOD) ** 2
    assert np.ptp(tension) == pytest.approx(2 * inertial, rel=0.03)


def _zero_heave_run(heave: dict[str, float] | None) -> dict[str, np.ndarray]:
    """ASPD + beam with taglines under rig condition 1's roll and pitch; `heave` (or none)
    given with every input."""
    from exudyn_model.component import ExudynCrane
    from exudyn_model.configs import rig

    crane = ExudynCrane(rig("aspd", "sbp"))

    def inputs(t: float) -> dict[str, float]:
        u = ship_motion(t) | {f"tension_cmd_{j}": 20.0 + j for j in range(1, 5)}
        return u | heave if heave is not None else u

    crane.set_inputs(inputs(0.0))
    crane.setup(0.0, {"taglines": 1, "tension_0": 20.0, "theta1_0": 0.02, "psi2_0": 0.01})
    out = run_crane(crane, inputs, 3.0)
    crane.terminate()
    return out


def test_zero_heave_given_explicitly_is_bit_identical_to_the_default():
    """heave = 0 (as +0.0 or -0.0, which a ship model's 0 * sin gives) leaves every output's
    bits as they are without a heave input."""
    default = _zero_heave_run(None)
    assert np.ptp(default["theta1"]) > 1e-3  # the plant moves
    for zero in (0.0, -0.0):
        given = _zero_heave_run({"heave": zero, "heave_dot": -zero, "heave_ddot": zero})
        assert given.keys() == default.keys()
        for name, values in default.items():
            assert np.array_equal(_bits(given[name]), _bits(values)), (zero, name)


def _bits(a: np.ndarray) -> np.ndarray:
    """The doubles' bit patterns (tells -0.0 from 0.0, unlike ==)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def test_paper_scenario_angles_are_bit_identical_to_the_snapshot(fmu_dir):
    """The paper's results do not move: the snapshot was written by the code before heave
    was part of the ship motion and rewritten with the t0 rope-damper fix (its header names
    the commit)."""
    header, expected = read_golden()
    columns, rows = golden_rows(fmu_dir)
    assert header == columns
    assert rows.shape == expected.shape
    differ = np.flatnonzero((_bits(rows) != _bits(expected)).any(axis=1))
    assert differ.size == 0, (
        f"{differ.size} rows differ, first at t = {rows[differ[0], 0]} s: "
        f"{rows[differ[0]].tolist()} vs {expected[differ[0]].tolist()}"
    )


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "--write-golden":
        sys.exit("usage: test_crane_heave.py --write-golden FMU_DIR")
    write_golden(Path(sys.argv[2]))
    print(f"wrote {GOLDEN}")
    sys.exit(0)
