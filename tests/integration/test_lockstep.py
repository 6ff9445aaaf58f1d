"""Lock-step HIL: `mtaps rig-sim --lockstep` and `mtaps gateway --lockstep` on loopback.

The virtual rig advances one plant step per gateway cycle over the same Modbus TCP link
(the map's [lockstep] registers, gateway/lockstep.py), through the same map, codec, strict
client, watchdog, FMU and clamp as the real-time loop. So a lock-step run is a function of
its case: two runs write the same bytes, faults included, and it agrees with `mtaps run` of
the same scenario (the Jacobi order of both; what remains is the float32 registers and the
gateway's start, see test_lockstep_agrees_with_mtaps_run). A partner that never answers
ends either side within its bound, in one line, leaving nothing behind.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gateway.loop import FAULT_BITS
from tests.integration.test_gateway import (  # noqa: F401  (_reap_processes: autouse)
    F_S,
    MAP,
    MTAPS,
    PERIOD,
    REPO,
    TOL,
    _free_port,
    _gateway_args,
    _mtaps,
    _output,
    _reap_processes,
    _run_lockstep,
    _start_rig,
    _stop,
)
from tests.records import write_passing_record
from tests.variants import STEP_ERROR_ON_TRIGGER, build_controller_variant

ANGLES = ("theta1", "psi1", "theta2", "psi2")


@pytest.fixture(scope="module")
def validated_fmu(controller_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple:
    """A copy of the controller FMU with a passing validation record for its bytes."""
    d = tmp_path_factory.mktemp("validated")
    fmu = d / "MtapsController.fmu"
    shutil.copyfile(controller_fmu, fmu)
    return fmu, write_passing_record(fmu, d / "validation-record.json")


FAULT_S = 10.0  # plant time of the fault case
T_NAN, T_FREEZE, T_FMU, T_INJ = 3.0, 5.0, 7.0, 0.5  # injections: start, duration (s)


def _fault_case(tmp: Path, fmu: Path) -> tuple[Path, Path]:
    """The fault case in lock-step: the FMU variant that errs while hoist_length > 3 m, a NaN
    theta1, a frozen heartbeat and a hoist_length of 3.25 m, each for T_INJ."""
    injections = (
        f"theta1=nan@{T_NAN}+{T_INJ}",
        f"heartbeat=freeze@{T_FREEZE}+{T_INJ}",
        f"hoist_length=3.25@{T_FMU}+{T_INJ}",
    )
    rig_args = ["--condition", 1, "--payload", "sbp"]
    for inj in injections:
        rig_args += ["--inject", inj]
    return _run_lockstep(tmp, fmu, FAULT_S, tuple(rig_args), ("--allow-unvalidated",))


def test_two_lockstep_runs_write_identical_logs(tmp_path):
    """The same lock-step case twice, faults and an FMU reset included: the rig's and the
    gateway's CSV logs are byte for byte the same, and every fault the case injects shows in
    them (so the watchdog's decisions are part of what repeats)."""
    fmu = build_controller_variant(tmp_path / "variant", STEP_ERROR_ON_TRIGGER)
    runs = []
    for n in (1, 2):
        d = tmp_path / f"run{n}"
        d.mkdir()
        runs.append(_fault_case(d, fmu))
    (rig1, gw1), (rig2, gw2) = runs
    assert rig1.read_bytes() == rig2.read_bytes(), "rig logs differ"
    assert gw1.read_bytes() == gw2.read_bytes(), "gateway logs differ"
    gw = pd.read_csv(gw1)
    assert len(gw) == round(FAULT_S / PERIOD)
    for bit in ("non_finite_input", "heartbeat_stale", "fmu_error"):
        assert (gw.fault & FAULT_BITS[bit] != 0).any(), f"{bit} never raised"
    assert "wall" not in gw.columns and "wall" not in pd.read_csv(rig1).columns
    summary = json.loads(gw1.with_suffix(".summary.json").read_text())
    assert summary["mode"] == "lockstep" and summary["fmu_resets"] >= 1, summary
    print(
        f"lock-step: {len(gw)} cycles, logs identical ({gw1.stat().st_size} + "
        f"{rig1.stat().st_size} bytes)"
    )


def test_lockstep_safe_state_in_the_cycle_that_reads_the_fault(tmp_path):
    """In lock-step the reaction is exact, in cycles: the cycle that reads the NaN (plant
    time k h in the injection window) flags it and commands the safe pretensions, no other
    cycle flags it, and the rig's next step applies those pretensions with the fault
    register raised (Jacobi: step k + 1 applies cycle k's command)."""
    fmu = build_controller_variant(tmp_path / "variant", STEP_ERROR_ON_TRIGGER)
    rig_log, gw_log = _fault_case(tmp_path, fmu)
    gw, rig = pd.read_csv(gw_log), pd.read_csv(rig_log)
    t = gw.k * PERIOD
    in_window = (t >= T_NAN - 1e-9) & (t < T_NAN + T_INJ - 1e-9)
    flagged = gw.fault & FAULT_BITS["non_finite_input"] != 0
    assert (flagged == in_window).all(), gw[flagged != in_window][["k", "fault"]]
    assert gw[in_window].theta1.isna().all()
    for j in range(1, 5):
        assert (gw[in_window][f"tension_cmd_{j}"] - F_S[j - 1]).abs().max() < TOL
    steps = rig.set_index(np.round(rig.t / PERIOD).astype(int))
    applied = steps.loc[gw[in_window].k.to_numpy() + 1]
    assert (applied.fault_register.astype(int) & FAULT_BITS["non_finite_input"] != 0).all()
    for j in range(1, 5):
        assert (applied[f"applied_{j}"] - F_S[j - 1]).abs().max() < TOL
    # the FMU error: flagged from the first cycle that reads hoist_length > 3 m, the FMU
    # re-instantiated, commanding again after the injection
    fmu_err = gw[gw.fault & FAULT_BITS["fmu_error"] != 0]
    assert abs(fmu_err.k.min() * PERIOD - T_FMU) < 1e-9, fmu_err.k.min()
    after = gw[(gw.k * PERIOD > T_FMU + T_INJ + 1.0) & (gw.fault == 0)]
    assert len(after) > 50, "not commanding again after the FMU error"


def _agreement_scenario(tmp: Path, safe: list[float], algorithm: str = "jacobi") -> Path:
    """The lock-step case as an `mtaps run` scenario: the rig, the beam in the ASPD,
    condition 1, MtapsPositioner with its deployed design, 20 s; and the gateway's start as
    input overrides: the first step on the pretensions F_s (no command yet), the next four
    on the safe command (the first read's heartbeat counts as stale until it moves, then 3
    recovering cycles)."""
    design = REPO / "scenarios" / "designs" / "rig_condition_1_sbp" / "controller_params.toml"
    text = f"""name = "lockstep_agreement"
description = "The lock-step HIL case as a scenario."

[master]
algorithm = "{algorithm}"

[time]
stop = 20.0
step = 0.01

[evaluation]
window_s = 10.0

[plant]
config = "rig"
payload = "sbp"
suspension = "aspd"

[ship]
preset = "rig_condition_1"

[controller]
mode = "positioning"
params_file = "{design}"
"""
    for j in range(1, 5):
        for start, until, value in ((0.0, 0.01, F_S[j - 1]), (0.01, 0.05, safe[j - 1])):
            text += (
                f'\n[[events]]\ntime = {start}\ntarget = "crane.tension_cmd_{j}"\n'
                f'kind = "input"\nvalue = {value!r}\nuntil = {until}\n'
            )
    path = tmp / f"agreement_{algorithm}.toml"
    path.write_text(text)
    return path


def _mtaps_run(scenario: Path, out: Path, fmu_dir: Path) -> pd.DataFrame:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    r = subprocess.run(
        [*MTAPS, "run", scenario, "--out", out, "--fmus", fmu_dir],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    return pd.read_csv(out / "timeseries.csv")


def _angle_gaps(rig: pd.DataFrame, run: pd.DataFrame) -> tuple[float, float]:
    """Largest |angle difference| (deg, all four angles) over the whole run and over its
    last 10 s: the rig's row at t holds the sensors at t + h."""
    rig = rig.assign(k=np.round(rig.t / PERIOD).astype(int) + 1)
    run = run.assign(k=np.round(run.time / PERIOD).astype(int))
    both = rig.merge(run, on="k")
    assert len(both) == len(rig)
    gap = np.degrees(np.max([np.abs(both[a] - both[f"crane.{a}"]) for a in ANGLES], axis=0))
    return float(gap.max()), float(gap[both.k.to_numpy() >= 1000].max())


#: lock-step HIL against `mtaps run` (deg, every angle): measured 0.0195 over the run and
#: 6.6e-4 over its last 10 s; the same run in Gauss-Seidel order (a step-order slip)
#: differs by 0.097 and 0.046
AGREE_ALL_DEG = 0.03
AGREE_LATE_DEG = 0.003


def test_lockstep_agrees_with_mtaps_run(fmu_dir, tmp_path):
    """MtapsPositioner through the gateway in lock-step against `mtaps run` of the same case
    (same FMU bytes, same plant, the scenario's design = the FMU's deployed start values):
    every angle within AGREE_ALL_DEG over the 20 s and AGREE_LATE_DEG over the last 10 s.
    The step order is the same (Jacobi: the command computed from the sensors of t_k
    reaches the winches in the step from t_(k+1)), and the gateway's start (F_s, then four
    safe-command steps) is in the scenario as input overrides. Not bit-identical: the
    sensors and commands cross float32 registers (deg for the angles), and the gateway does
    not step the FMU in its first cycle (the heartbeat has not moved yet), so its state runs
    one update behind at the start. A Gauss-Seidel `mtaps run` misses the limits by far."""
    from fmpy import read_model_description

    fmu = fmu_dir / "MtapsPositioner.fmu"
    starts = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}
    delta = (15.0, 12.0, 12.0, 15.0)
    safe = [
        min(max(float(starts[f"u0[{j}]"]), F_S[j - 1] - delta[j - 1]), F_S[j - 1] + delta[j - 1])
        for j in range(1, 5)
    ]
    rig_log, _ = _run_lockstep(
        tmp_path, fmu, 20.0, ("--condition", 1, "--payload", "sbp"), ("--allow-unvalidated",)
    )
    rig = pd.read_csv(rig_log)
    jacobi = _mtaps_run(_agreement_scenario(tmp_path, safe), tmp_path / "run", fmu_dir)
    whole, late = _angle_gaps(rig, jacobi)
    gs = _mtaps_run(
        _agreement_scenario(tmp_path, safe, "gauss-seidel"), tmp_path / "run_gs", fmu_dir
    )
    gs_whole, gs_late = _angle_gaps(rig, gs)
    print(
        f"lock-step vs mtaps run (Jacobi): max |angle gap| {whole:.3g} deg over 20 s, "
        f"{late:.3g} deg over the last 10 s; vs Gauss-Seidel {gs_whole:.3g} / {gs_late:.3g} deg"
    )
    assert whole <= AGREE_ALL_DEG and late <= AGREE_LATE_DEG, (whole, late)
    assert gs_whole > 2 * AGREE_ALL_DEG and gs_late > 5 * AGREE_LATE_DEG, (gs_whole, gs_late)


# ---- a partner that never answers ------------------------------------------------------------


def _env(tmpdir: Path) -> dict[str, str]:
    """The subprocess environment with its own temp folder (to see what it leaves there)."""
    tmpdir.mkdir(exist_ok=True)
    return {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(tmpdir)}


def _run(args: list, tmpdir: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*MTAPS, *map(str, args)],
        cwd=REPO,
        env=_env(tmpdir),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


def test_gateway_without_ack_ends_in_one_line(validated_fmu, tmp_path):
    """A lock-step gateway against a real-time rig-sim (whose ack register stays 0): cycle 0
    goes through, cycle 1 is never acknowledged: exit 1 within the bound, one line naming
    the cycle, the log and summary written, nothing left in its temp folder."""
    fmu, record = validated_fmu
    port = _free_port()
    rig = _start_rig(tmp_path, "rig", port, "--duration", 60)
    log = tmp_path / "gw.csv"
    args = _gateway_args(
        fmu, port, log, None, "--lockstep", "--lockstep-timeout", 1, "--record", record
    )
    r = _run(args, tmp_path / "tmp")
    _stop(rig)
    assert r.returncode == 1, r.stdout + r.stderr
    line = _one_line(r.stderr)
    assert "did not acknowledge cycle 1" in line and "within 1 s" in line, line
    assert "rig-sim --lockstep" in line, line
    assert len(pd.read_csv(log)) == 1
    assert json.loads(log.with_suffix(".summary.json").read_text())["failure"] in line
    assert not list((tmp_path / "tmp").iterdir())


def test_gateway_without_plc_ends_in_one_line(validated_fmu, tmp_path):
    fmu, record = validated_fmu
    args = _gateway_args(
        fmu,
        _free_port(),
        tmp_path / "gw.csv",
        None,
        "--lockstep",
        "--lockstep-timeout",
        0.5,
        "--record",
        record,
    )
    r = _run(args, tmp_path / "tmp")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "no reply from a PLC at 127.0.0.1" in _one_line(r.stderr)
    assert not list((tmp_path / "tmp").iterdir())


def test_rig_without_gateway_ends_in_one_line(tmp_path):
    """A lock-step rig-sim that no gateway ever commands: exit 1 within the bound, one line
    naming the step it waited for, the port free again, nothing left in its temp folder."""
    port = _free_port()
    args = [
        "rig-sim",
        "--lockstep",
        "--lockstep-timeout",
        1,
        "--listen",
        f"127.0.0.1:{port}",
        "--log",
        tmp_path / "rig.csv",
        "--duration",
        5,
    ]
    r = _run(args, tmp_path / "tmp")
    assert r.returncode == 1, r.stdout + r.stderr
    line = _one_line(r.stderr)
    assert "no command block with cycle 1" in line and "plant step 0" in line, line
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0, "the Modbus server still listens"
    assert not list((tmp_path / "tmp").iterdir())


def test_rig_ends_cleanly_when_the_gateway_stops(validated_fmu, tmp_path):
    """A lock-step rig-sim without --duration ends (exit 0) when the gateway's last block
    says `stopped`, instead of waiting for its bound."""
    fmu, record = validated_fmu
    port = _free_port()
    rig = _start_rig(tmp_path, "rig", port, "--lockstep", "--lockstep-timeout", 600)
    gw = _mtaps(
        _gateway_args(fmu, port, tmp_path / "gw.csv", 1.0, "--lockstep", "--record", record),
        tmp_path / "gw.csv",
    )
    assert gw.wait(120) == 0, _output(tmp_path, "gw")
    assert rig.wait(60) == 0, _output(tmp_path, "rig")
    assert "ended: the gateway stopped" in _output(tmp_path, "rig")
    assert "100 steps" in _output(tmp_path, "rig")


@pytest.mark.parametrize("command", ["gateway", "rig-sim"])
def test_lockstep_needs_the_registers(controller_fmu, tmp_path, command):
    """A map without [lockstep] is refused for --lockstep: exit 2, one line."""
    text = MAP.read_text()
    start, end = text.index("[lockstep.ack]"), text.index("[inputs.theta1]")
    bare = tmp_path / "bare.toml"
    bare.write_text(text[:start] + text[end:])
    if command == "gateway":
        args = _gateway_args(
            controller_fmu,
            _free_port(),
            tmp_path / "gw.csv",
            1.0,
            "--lockstep",
            "--allow-unvalidated",
        )
        args[args.index("--map") + 1] = bare
    else:
        args = ["rig-sim", "--lockstep", "--map", bare, "--listen", f"127.0.0.1:{_free_port()}"]
    r = _run(args, Path(tempfile.mkdtemp(dir=tmp_path)))
    assert r.returncode == 2, r.stdout + r.stderr
    assert "no [lockstep] registers" in r.stderr.strip().splitlines()[-1], r.stderr
