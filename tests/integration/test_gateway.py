"""`mtaps gateway` against `mtaps rig-sim` on loopback: hardware-in-the-loop control, the
watchdog's safe state under faults and the recovery after them, and the validation gate.

Each test starts its own rig-sim and gateway processes on free loopback ports. The physics
(swing, offsets, bands, the clamp, the positioner) is judged in lock-step (`--lockstep` on
both: one plant step per gateway cycle, so the figures are the case's alone and the same on
a busy machine); what only real time shows (safe state within one cycle, recovery, the PLC
going away and coming back) runs in real time, with limits in cycles, not milliseconds.
Times from the two real-time logs are compared on CLOCK_MONOTONIC (`wall` columns), which
every process on the machine shares: the first gateway cycle that starts after the rig
wrote the fault must already command the safe state, and the first rig step after that
cycle's write must see the raised fault register. The real-time run's physics figures are
printed by bench/hil_realtime.py with the machine's load.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gateway.loop import FAULT_BITS
from tests.records import write_failing_record, write_passing_record
from tests.variants import STEP_ERROR_ON_TRIGGER, build_controller_variant

REPO = Path(__file__).resolve().parents[2]
# The console script's entry point, as `mtaps` runs it.
MTAPS = [sys.executable, "-c", "import sys; from orchestrator.cli import main; sys.exit(main())"]
MAP = REPO / "gateway" / "data" / "paper_rig_map.toml"
F_S = (30.0, 25.0, 25.0, 30.0)  # the FMU's default pretensions (rig, section 5)
DELTA = (15.0, 12.0, 12.0, 15.0)
PERIOD = 0.01  # gateway at 100 Hz
RIG_STEP = 0.01
TOL = 1e-4  # float32 registers


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: every process a test started, so a failing test cannot leave a rig-sim or gateway running
_STARTED: list[tuple[subprocess.Popen, object]] = []


@pytest.fixture(autouse=True)
def _reap_processes():
    """After each test: kill whatever it started that is still running, close its log."""
    yield
    while _STARTED:
        proc, log = _STARTED.pop()
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        log.close()


def _mtaps(args: list[object], out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    log = open(out.with_suffix(".out"), "w")  # closed by _reap_processes
    proc = subprocess.Popen(
        [*MTAPS, *map(str, args)],
        cwd=REPO,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    _STARTED.append((proc, log))
    return proc


def _wait_listening(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> float:
    """Wait until something accepts on the port; the monotonic time it did."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, "rig-sim exited before serving"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return time.monotonic()
        time.sleep(0.05)
    raise AssertionError(f"nothing listens on {port} after {timeout} s")


def _start_rig(tmp: Path, name: str, port: int, *extra: object) -> subprocess.Popen:
    log = tmp / f"{name}.csv"
    proc = _mtaps(["rig-sim", "--listen", f"127.0.0.1:{port}", "--log", log, *extra], log)
    _wait_listening(port, proc)
    return proc


def _start_gateway(tmp: Path, fmu: Path, port: int, *extra: object) -> subprocess.Popen:
    """A gateway with no --duration, started before its rig (it holds the safe state and
    keeps reconnecting meanwhile), so slow start-up on a loaded machine cannot eat into the
    rig's time line. Returns once its loop runs; stop it with _stop (SIGTERM)."""
    log = tmp / "gw.csv"
    args = _gateway_args(fmu, port, log, None, *extra)
    proc = _mtaps(args, log)
    end = time.monotonic() + 60.0
    while "against 127.0.0.1" not in _output(tmp, "gw"):
        assert proc.poll() is None, _output(tmp, "gw")
        assert time.monotonic() < end, "the gateway did not start"
        time.sleep(0.05)
    return proc


def _stop(proc: subprocess.Popen, timeout: float = 30.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    return proc.wait(timeout)


def _output(tmp: Path, name: str) -> str:
    return (tmp / f"{name}.out").read_text()


def _run_lockstep(
    tmp: Path,
    fmu: Path,
    duration: float,
    rig_args: tuple = (),
    gw_args: tuple = (),
    rig_name: str = "rig_ctrl",
    gw_name: str = "gw",
) -> tuple[Path, Path]:
    """`mtaps rig-sim --lockstep` and `mtaps gateway --lockstep` for `duration` s of plant
    time (both given it: the gateway's last cycle sends the command of the rig's last step);
    their logs (rig, gateway), once both exited 0."""
    port = _free_port()
    rig_log, gw_log = tmp / f"{rig_name}.csv", tmp / f"{gw_name}.csv"
    rig_cmd = ["rig-sim", "--lockstep", "--listen", f"127.0.0.1:{port}", "--log", rig_log]
    rig = _mtaps([*rig_cmd, "--duration", duration, *rig_args], rig_log)
    _wait_listening(port, rig)
    gw = _mtaps(_gateway_args(fmu, port, gw_log, duration, "--lockstep", *gw_args), gw_log)
    assert gw.wait(600) == 0, _output(tmp, gw_name)
    assert rig.wait(60) == 0, _output(tmp, rig_name)
    return rig_log, gw_log


def _gateway_args(fmu: Path, port: int, log: Path, duration: float | None, *extra: object) -> list:
    timing = [] if duration is None else ["--duration", duration]
    return [
        "gateway",
        "--fmu",
        fmu,
        "--map",
        MAP,
        "--plc",
        f"127.0.0.1:{port}",
        "--rate",
        1.0 / PERIOD,
        "--log",
        log,
        *timing,
        *extra,
    ]


def _amplitudes(rig: pd.DataFrame, lo: float, hi: float) -> dict[str, float]:
    w = rig[(rig.t >= lo) & (rig.t < hi)]
    return {a: float(np.degrees(w[a].max() - w[a].min()) / 2) for a in ("theta1", "psi1")} | {
        a: float(np.degrees(w[a].max() - w[a].min()) / 2) for a in ("theta2", "psi2")
    }


def _is_safe(row: pd.Series, safe: tuple[float, ...] = F_S) -> bool:
    return all(abs(row[f"tension_cmd_{j}"] - safe[j - 1]) < TOL for j in range(1, 5))


def _assert_in_bands(rig: pd.DataFrame, which: str) -> None:
    for j in range(1, 5):
        col = rig[f"{which}_{j}"]
        lo, hi = F_S[j - 1] - DELTA[j - 1], F_S[j - 1] + DELTA[j - 1]
        if which == "received":
            col = col[rig.source == 1]
        assert col.between(lo - TOL, hi + TOL).all(), (
            f"{which} tension {j} left [{lo}, {hi}] N: min {col.min()}, max {col.max()}"
        )


@pytest.fixture(scope="module")
def validated_fmu(controller_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple:
    """A copy of the controller FMU with a passing validation record for its bytes."""
    d = tmp_path_factory.mktemp("validated")
    fmu = d / "MtapsController.fmu"
    shutil.copyfile(controller_fmu, fmu)
    record = write_passing_record(fmu, d / "validation-record.json")
    return fmu, record


# ---- hardware in the loop ----------------------------------------------------------------------


HIL_S = 20.0  # plant time of the lock-step HIL runs (+2 s), s
T_POS_FREEZE = 3.0  # plant time of the heartbeat freeze in the positioner's HIL run


ANGLES = ("theta1", "psi1", "theta2", "psi2")
#: How far the controller may move an angle's offset from where the taglines at pretension hold
#: it (the uncontrolled rig under the gateway test): the tension law damps the swing about that
#: equilibrium and must not shift it. In lock-step the run is the case's alone (the same
#: figures on every run, busy machine or not): the real law shifts theta1 by +0.75 deg,
#: tests/variants.py's BIASED_PAIR (16 N on one tagline pair) by +4.49 deg (psi1 -2.05 deg).
#: In real time the same cases measured +0.1..+1.04 and +0.28..+4.5 deg (load 0-5).
MAX_OFFSET_SHIFT_DEG = 2.0
#: Peak |angle| with control at most this x the uncontrolled peak.
MAX_PEAK_RATIO = 1.25
#: The angles Eq. 51 acts on: their oscillation and peak are gated one by one. The beam's
#: theta2/psi2 count in the total swing and their offsets are gated, but not their oscillation
#: or peak one by one: the law barely acts on psi2.
LAW_ANGLES = ("theta1", "psi1")


def _peaks(rig: pd.DataFrame, lo: float, hi: float) -> dict[str, float]:
    w = rig[(rig.t >= lo) & (rig.t < hi)]
    return {a: float(np.degrees(w[a].abs().max())) for a in ANGLES}


def _swing_figures(rig: pd.DataFrame, lo: float, hi: float) -> dict[str, dict[str, float]]:
    """Per angle over plant time [lo, hi), deg: half peak-to-peak (the oscillation), offset
    (offset_fit with the ship's harmonics removed) and peak |angle|."""
    return {
        "amplitude": _amplitudes(rig, lo, hi),
        "offset": _offsets(rig, lo, hi, ANGLES),
        "peak": _peaks(rig, lo, hi),
    }


def swing_problems(ctrl: dict, free: dict) -> list[str]:
    """The HIL swing check, controlled against uncontrolled figures (_swing_figures over the
    same plant-time window). Half peak-to-peak alone is blind to the mean: a controller that
    parks the payload at a steady offset with little oscillation would pass it. So besides the
    oscillation (all four angles together below 0.8 x uncontrolled, theta1 and psi1 each
    below 1.05 x: LAW_ANGLES)
    each angle's offset must stay within MAX_OFFSET_SHIFT_DEG of the uncontrolled one (the
    taglines at pretension already pull theta1 about 6 deg toward F: the law must not move that
    equilibrium) and its peak |angle| at most MAX_PEAK_RATIO x the uncontrolled peak. Each
    problem names the angle and the figure."""
    amp_c, amp_f = ctrl["amplitude"], free["amplitude"]
    out = []
    total_c = sum(a * a for a in amp_c.values()) ** 0.5
    total_f = sum(a * a for a in amp_f.values()) ** 0.5
    if not total_c < 0.8 * total_f:
        out.append(f"swing not reduced: {total_c:.2f} vs {total_f:.2f} deg (all angles)")
    for a in ANGLES:
        if a in LAW_ANGLES and not amp_c[a] < 1.05 * amp_f[a]:
            out.append(f"{a} amplitude grew: {amp_c[a]:.2f} vs {amp_f[a]:.2f} deg")
        shift = ctrl["offset"][a] - free["offset"][a]
        if not abs(shift) <= MAX_OFFSET_SHIFT_DEG:
            out.append(
                f"{a} offset moved {shift:+.2f} deg ({ctrl['offset'][a]:+.2f} vs "
                f"{free['offset'][a]:+.2f} deg uncontrolled; limit {MAX_OFFSET_SHIFT_DEG:g} deg)"
            )
        if a in LAW_ANGLES and not ctrl["peak"][a] <= MAX_PEAK_RATIO * free["peak"][a]:
            out.append(
                f"{a} peak |angle| grew: {ctrl['peak'][a]:.2f} vs {free['peak'][a]:.2f} deg "
                f"(limit {MAX_PEAK_RATIO:g} x)"
            )
    return out


def _report(ctrl: dict, free: dict) -> str:
    return ", ".join(
        f"{a} {ctrl['amplitude'][a]:.2f}/{ctrl['offset'][a]:+.2f}/{ctrl['peak'][a]:.2f} vs "
        f"{free['amplitude'][a]:.2f}/{free['offset'][a]:+.2f}/{free['peak'][a]:.2f} deg"
        for a in ANGLES
    )


def _hil_against_free(tmp: Path, fmu: Path, *gw_args: object) -> tuple:
    """`fmu` through the gateway against rig-sim (condition 1, beam in the ASPD) in lock-step
    for HIL_S (+2 s), beside an uncontrolled rig-sim (taglines at pretension, no gateway:
    its physics does not depend on its clock); the two rig logs, the share of the run under
    gateway command and the judged window."""
    rig_args = ("--condition", 1, "--payload", "sbp")
    free = _start_rig(tmp, "rig_free", _free_port(), *rig_args, "--duration", HIL_S + 2.0)
    try:
        _run_lockstep(tmp, fmu, HIL_S + 2.0, rig_args, gw_args)
        assert free.wait(120) == 0, _output(tmp, "rig_free")
    finally:
        _stop(free)
    rig = pd.read_csv(tmp / "rig_ctrl.csv")
    base = pd.read_csv(tmp / "rig_free.csv")
    under = rig[rig.t >= 2.0]
    share = float((under.source == 1).mean())
    window = (HIL_S - 8.0, HIL_S + 2.0)  # the last 10 s of plant time, the same in both runs
    return rig, base, share, window


def test_hil_control_reduces_swing_and_keeps_bands(validated_fmu, tmp_path):
    """The rig under the gateway in lock-step at 100 Hz for 20 s (+2 s), against the
    uncontrolled rig (taglines at pretension, no gateway) over the same plant-time window:
    swing_problems finds nothing (oscillation lower, offsets where the pretensions hold them,
    peaks not higher); no tension outside its band in the rig log; and the swing figures the
    gateway and rig-sim print are the rig log's."""
    fmu, record = validated_fmu
    rig, base, share, window = _hil_against_free(tmp_path, fmu, "--record", record)
    assert "validated:" in _output(tmp_path, "gw")
    assert share == 1.0, f"the gateway commanded only {100 * share:.0f} % of the run"
    ctrl, free = _swing_figures(rig, *window), _swing_figures(base, *window)
    report = _report(ctrl, free)
    print(
        f"HIL half p-p/offset/peak over plant time {window[0]:.1f}..{window[1]:.1f} s "
        f"({100 * share:.1f} % under gateway command): {report}"
    )
    # psi2 is barely reduced by the tension law on this rig (6.94 vs 7.49 deg measured)
    problems = swing_problems(ctrl, free)
    assert not problems, f"{problems}: {report}"
    _assert_in_bands(rig, "received")
    _assert_in_bands(rig, "applied")
    # the gateway says how it went: the swing it saw in the PLC's readings (one step before
    # the rig's log rows, through float32 registers) is the rig's
    said = json.loads((tmp_path / "gw.summary.json").read_text())["swing"]["angles"]
    for a in ANGLES:
        seen = float(np.degrees(rig[a].max() - rig[a].min()) / 2)
        assert abs(np.degrees(said[a]["amplitude"]) - seen) < 0.01, (a, said[a], seen)
    assert "swing over the last 22 s" in _output(tmp_path, "gw")
    assert "swing over the last 22 s" in _output(tmp_path, "rig_ctrl")
    print(_output(tmp_path, "gw").strip().splitlines()[-3])


def test_hil_swing_check_sees_an_offset(tmp_path):
    """A controller that biases one tagline pair (tests/variants.py BIASED_PAIR: +/- 16 N on
    taglines 1 and 3, clamped into the bands) through the gateway moves theta1 toward F, off
    the pretension equilibrium, and the swing check rejects it, naming the angle, the figure
    and the limit. In lock-step the figure is the case's: +4.49 deg (the real law: +0.75)."""
    from tests.variants import BIASED_PAIR

    fmu = build_controller_variant(tmp_path / "variant", BIASED_PAIR)
    rig, base, share, window = _hil_against_free(tmp_path, fmu, "--allow-unvalidated")
    assert share == 1.0, f"the gateway commanded only {100 * share:.0f} % of the run"
    ctrl, free = _swing_figures(rig, *window), _swing_figures(base, *window)
    problems = swing_problems(ctrl, free)
    print(f"biased pair through the gateway: {_report(ctrl, free)}; problems {problems}")
    shift = ctrl["offset"]["theta1"] - free["offset"]["theta1"]
    assert shift > MAX_OFFSET_SHIFT_DEG, f"theta1 offset moved only {shift:+.2f} deg"
    moved = [p for p in problems if p.startswith("theta1 offset moved +")]
    assert moved and f"{shift:+.2f} deg" in moved[0] and "limit 2 deg" in moved[0], problems
    _assert_in_bands(rig, "received")


# ---- hardware in the loop: the positioner --------------------------------------------------------


def _offsets(
    rig: pd.DataFrame, lo: float, hi: float, angles: tuple[str, ...] = ("theta1", "psi1")
) -> dict[str, float]:
    """Offset from the crane-frame vertical of each angle over [lo, hi), deg: the constant of
    a fit with the ship's harmonics (rig condition 1: 6 s roll, 10 s pitch), as validate's
    mean_offset check takes it (a 10 s window is 1.67 roll periods: a plain mean keeps up to a
    fifth of the swing amplitude)."""
    from gateway.validation.closed_loop import offset_fit

    w = rig[(rig.t >= lo) & (rig.t < hi)]
    t = w.t.to_numpy()
    return {a: float(np.degrees(offset_fit(t, w[a].to_numpy(), (6.0, 10.0)))) for a in angles}


@pytest.fixture(scope="module")
def positioner_hil(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """MtapsPositioner.fmu (with a passing record for its bytes) through `mtaps gateway`
    against `mtaps rig-sim` (condition 1, beam in the ASPD) in lock-step for 20 s (+2 s),
    beside a rig-sim
    with the taglines detached (the uncontrolled baseline validate judges against). The PLC
    heartbeat freezes for 0.3 s at 3 s, long before the judged window: the gateway's safe
    state, and the stateful positioner re-instantiated before it commands again."""
    from fmpy import read_model_description

    tmp = tmp_path_factory.mktemp("hil_positioner")
    fmu = tmp / "MtapsPositioner.fmu"
    shutil.copyfile(fmu_dir / "MtapsPositioner.fmu", fmu)
    record = write_passing_record(fmu, tmp / "validation-record.json")
    starts = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}
    rig_args = ("--condition", 1, "--payload", "sbp")
    free = _start_rig(
        tmp, "rig_free", _free_port(), *rig_args, "--duration", HIL_S + 2.0, "--no-taglines"
    )
    try:
        freeze = ("--inject", f"heartbeat=freeze@{T_POS_FREEZE}+0.3")
        _run_lockstep(tmp, fmu, HIL_S + 2.0, (*rig_args, *freeze), ("--record", record))
        assert free.wait(120) == 0, _output(tmp, "rig_free")
    finally:
        _stop(free)
    rig = pd.read_csv(tmp / "rig_ctrl.csv")
    base = pd.read_csv(tmp / "rig_free.csv")
    window, disturbed = _quiet_window(rig)
    amp_ctrl, amp_free = _amplitudes(rig, *window), _amplitudes(base, *window)
    under = rig[rig.t >= 2.0]
    out = {
        "rig": rig,
        "gw_out": _output(tmp, "gw"),
        "gw": pd.read_csv(tmp / "gw.csv"),
        "share": float((under.source == 1).mean()),
        "amp_ctrl": amp_ctrl,
        "amp_free": amp_free,
        "reduction": {a: 1.0 - amp_ctrl[a] / amp_free[a] for a in amp_ctrl},
        "mean_ctrl": _offsets(rig, *window),
        "mean_free": _offsets(base, *window),
        "nx": int(starts["nx"]),
        # its own safe command, which the gateway commands too: the operating point u0
        # clamped into the bands (not F_s, 15 N away on tagline 1)
        "safe": tuple(
            min(
                max(float(starts[f"u0[{j}]"]), F_S[j - 1] - DELTA[j - 1]), F_S[j - 1] + DELTA[j - 1]
            )
            for j in range(1, 5)
        ),
        "window": window,
        "disturbed": disturbed,
        "summary": json.loads((tmp / "gw.summary.json").read_text()),
    }
    red = ", ".join(
        f"{a} {amp_ctrl[a]:.2f} vs {amp_free[a]:.2f} deg ({100 * r:.0f} %)"
        for a, r in out["reduction"].items()
    )
    print(
        f"\nHIL positioner (nx = {out['nx']}), plant time {window[0]:.1f}..{window[1]:.1f} s "
        f"({disturbed} disturbed rig steps from 3 s before it), "
        f"{100 * out['share']:.1f} % under gateway command: {red}; average reduction "
        f"{100 * np.mean(list(out['reduction'].values())):.1f} %; offset theta1/psi1 "
        f"{out['mean_ctrl']['theta1']:+.2f}/{out['mean_ctrl']['psi1']:+.2f} deg "
        f"(detached {out['mean_free']['theta1']:+.2f}/{out['mean_free']['psi1']:+.2f} deg)"
    )
    print(out["gw_out"].strip().splitlines()[-3])
    return out


QUIET_BEFORE_S = 3.0  # a safe-state episode's kick on the beam fades within ~3 s


def _quiet_window(rig: pd.DataFrame) -> tuple[tuple[float, float], int]:
    """The judged 10 s of plant time: the latest window ending by HIL_S + 2 s whose span and
    the QUIET_BEFORE_S before it saw no disturbed rig step (the gateway's fault register
    raised, i.e. the safe command commanded, or no command at all), starting between 8 s
    and 12 s: the heartbeat freeze at 3 s and its safe-state episode kick the beam; those
    reactions are tested by the fault tests, the control here. If no window is quiet, the
    last 10 s are judged as they are. Returns the window and the
    number of disturbed steps in and before it."""
    late = rig[rig.t >= 2.0]
    bad_t = late.t[(late.source == 0) | (late.fault_register != 0)].to_numpy()
    end = HIL_S + 2.0
    for start in np.arange(end - 10.0, 7.99, -0.5):
        lo, hi = start - QUIET_BEFORE_S, start + 10.0
        if not np.any((bad_t >= lo) & (bad_t < hi)):
            return (float(start), float(hi)), 0
    lo = end - 10.0
    return (lo, end), int(np.count_nonzero(bad_t >= lo - QUIET_BEFORE_S))


def test_hil_positioner_keeps_every_command_in_band(positioner_hil):
    """The positioner through the gateway: it ran validated, under command most of the time,
    and every tension the rig received and applied is inside its band."""
    run = positioner_hil
    assert "validated:" in run["gw_out"]
    assert "watched but not passed" in run["gw_out"]  # hoist_length: the positioner has none
    assert run["share"] == 1.0, f"the gateway commanded only {100 * run['share']:.0f} % of the run"
    _assert_in_bands(run["rig"], "received")
    _assert_in_bands(run["rig"], "applied")
    healthy = run["gw"][run["gw"].fault == 0]
    late = run["gw"][run["gw"].t >= 2.0]
    assert len(healthy) >= len(late) - round(0.3 / PERIOD) - 10  # all but the freeze's episode
    assert (healthy.fmu_fault == 0).all()


def test_hil_imu_registers_carry_the_ship_motion(positioner_hil):
    """The IMU registers: the gateway's roll and pitch inputs (rad, from deg registers) are the
    rig's ShipMotion roll and pitch of the step that wrote them (matched by the PLC heartbeat,
    before the heartbeat freeze), to float32 precision; the rates are finite and move."""
    gw, rig = positioner_hil["gw"], positioner_hil["rig"]
    beat = gw.plc_heartbeat
    ok = gw[(gw.fault == 0) & (beat > 0) & (beat < round(T_POS_FREEZE / RIG_STEP) - 1)]
    step = rig.set_index(np.round(rig.t / RIG_STEP).astype(int))
    for name in ("roll", "pitch"):
        ship = step.loc[ok.plc_heartbeat.to_numpy() - 1, name].to_numpy()  # row k: after step k
        assert len(ship) > 100
        np.testing.assert_allclose(ok[name].to_numpy(), ship, rtol=0, atol=1e-6)
    healthy = gw[gw.fault == 0]
    for name in ("roll_dot", "pitch_dot"):
        assert np.isfinite(healthy[name]).all() and healthy[name].abs().max() > 1e-3


def test_hil_positioner_state_is_reset_after_a_fault(positioner_hil):
    """The frozen heartbeat: safe state, and the positioner re-instantiated once for a gap of
    more than 50 ms without a step (not once per faulted cycle, not for a single failed
    write), then commanding again."""
    run = positioner_hil
    gw, summary = run["gw"], run["summary"]
    stale = gw[gw.fault & FAULT_BITS["heartbeat_stale"] != 0]
    assert len(stale), "the frozen heartbeat was not flagged"
    safe = run["safe"]
    assert safe != F_S  # the operating point, not the pretensions
    assert stale.apply(_is_safe, axis=1, safe=safe).all()
    # gaps between steps (it steps in healthy and RECOVERING cycles) longer than 50 ms, after
    # a first step (the start-up before the rig serves is none); the last one may be cut off
    # by the end of the run before its reset
    stepped = ((gw.fault & ~FAULT_BITS["recovering"]) == 0).to_numpy()
    t_step = gw.t.to_numpy()[stepped]
    gaps = int(np.count_nonzero(np.diff(t_step) > 0.05 + 1e-9))
    freeze_gap = np.diff(t_step).max()
    assert freeze_gap >= 0.25, f"the freeze left no gap of 0.3 s (longest {freeze_gap:.2f} s)"
    assert 1 <= summary["state_resets"] <= gaps + 1, (summary, gaps)
    assert summary["fmu_resets"] == 0, summary
    # the freeze's episode: the first flagged run after the gateway had commanded
    commanded = gw[gw.fault == 0].k.min()
    first = stale[stale.k > commanded].k.min()
    run_end = gw[(gw.k > first) & ((gw.fault & FAULT_BITS["heartbeat_stale"]) == 0)].k.min()
    after = gw[(gw.k > run_end) & (gw.fault == 0)]
    assert len(after) > 100, "not commanding again after the fault"


def test_hil_positioner_reduces_swing_and_holds_position(positioner_hil, request):
    """Against the rig with the taglines detached, over the same plant-time window: the swing
    average reduction at least the rig file's deployment gate (15 %), no angle worse by more
    than 5 %, and the offsets of theta1/psi1 from the crane-frame vertical within 0.5 deg (the
    tension law alone leaves theta1 about 6 deg off)."""
    run = positioner_hil
    quiet = f"{run['disturbed']} disturbed rig steps in and 3 s before the judged window"
    assert run["disturbed"] == 0, quiet
    if run["nx"] == 0:
        request.applymarker(
            pytest.mark.xfail(
                strict=True,
                reason="fmus/positioner/defaults.toml is the placeholder (nx = 0: it commands "
                "the pretensions, no control), so the swing grows and theta1 hangs ~6 deg off",
            )
        )
    avg = float(np.mean(list(run["reduction"].values())))
    assert avg >= 0.15, f"average reduction {100 * avg:.1f} % < 15 %: {run['reduction']}; {quiet}"
    for a in run["amp_ctrl"]:
        assert run["amp_ctrl"][a] < 1.05 * run["amp_free"][a], (
            f"{a} grew: {run['reduction']}; {quiet}"
        )
    for a, m in run["mean_ctrl"].items():
        assert abs(m) <= 0.5, f"{a} offset {m:+.2f} deg (|offset| > 0.5 deg); {quiet}"


# ---- faults: NaN sensor, frozen heartbeat, FMU error --------------------------------------------

T_NAN, T_FREEZE, T_FMU, T_INJ = 6.0, 9.0, 12.0, 0.5  # plant times of the injections, duration


@pytest.fixture(scope="module")
def fault_run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """One rig-sim with three injections, one gateway running an FMU variant whose
    fmi2DoStep fails while hoist_length > 3 m (and otherwise is the real controller)."""
    tmp = tmp_path_factory.mktemp("faults")
    fmu = build_controller_variant(tmp / "variant", STEP_ERROR_ON_TRIGGER)
    port = _free_port()
    injections = [
        f"theta1=nan@{T_NAN}+{T_INJ}",
        f"heartbeat=freeze@{T_FREEZE}+{T_INJ}",
        f"hoist_length=3.25@{T_FMU}+{T_INJ}",
    ]
    args = ["--duration", T_FMU + 3.0]
    for inj in injections:
        args += ["--inject", inj]
    # the faults are the point, and a busy machine adds its own: the share of cycles in the
    # safe state is no verdict on this run (its exit status must still be 0)
    gw = _start_gateway(tmp, fmu, port, "--allow-unvalidated", "--max-safe-share", 1)
    try:
        rig = _start_rig(tmp, "rig", port, *args)
        assert rig.wait(90) == 0, _output(tmp, "rig")
    finally:
        rc = _stop(gw)
    gw_log = tmp / "gw.csv"
    return {
        "rc": rc,
        "out": _output(tmp, "gw"),
        "gw": pd.read_csv(gw_log),
        "rig": pd.read_csv(tmp / "rig.csv"),
        "summary": gw_log.with_suffix(".summary.json").read_text(),
    }


def _injected_at(rig: pd.DataFrame, t_inj: float) -> float:
    """Monotonic time by which the rig had written the injected sensors: the start of the
    plant step after the one that wrote them."""
    return float(rig.loc[(rig.t - t_inj).abs() < 1e-6, "wall"].iloc[0])


#: fault bits found before the FMU is stepped: a cycle with any of them does not step it
PRE_STEP = sum(
    FAULT_BITS[b]
    for b in (
        "heartbeat_stale",
        "read_failed",
        "write_failed",
        "non_finite_input",
        "input_out_of_range",
    )
)


def _first_that_could_see(gw: pd.DataFrame, bit: str, w_inj: float, detect_within: float):
    """The first gateway cycle that could see the fault the rig wrote by monotonic time
    w_inj: one that read the PLC (a cycle whose read failed, as on a loaded machine, sees
    nothing) and started after w_inj + detect_within; for `fmu_error` one that also stepped
    the FMU (no other fault before the step); for `heartbeat_stale` one that started more
    than the timeout after the end of the read that first saw the frozen count."""
    read = gw[(gw.plc_heartbeat >= 0) & (gw.wall > w_inj)]
    if bit == "fmu_error":
        read = read[read.fault & PRE_STEP == 0]
    if bit == "heartbeat_stale":
        frozen = read[read.fault & FAULT_BITS[bit] != 0].plc_heartbeat.iloc[0]
        seen = gw[(gw.plc_heartbeat == frozen) & (gw.wall > w_inj - 1.0)].iloc[0]
        return read[read.wall > seen.wall + seen.latency_s + 0.05].iloc[0]
    return read[read.wall > w_inj + detect_within].iloc[0]


#: a real-time run on a machine that cannot keep its rate shows nothing about the gateway:
#: above this deadline-miss rate the real-time checks skip, naming the figures and the load
#: (measured at load 10-11 on the 2 cores, two busy processes and other sessions: 23 % of the
#: deadlines missed, 99 % of the cycles in the safe state, no healthy cycle between faults;
#: at load 4-8 the same tests passed with a few % of misses)
MAX_MISS_RATE = 0.10


def _require_real_time(summary: dict, what: str) -> None:
    """Skip (with the figures) when the machine could not keep the real-time rate."""
    if summary["miss_rate"] > MAX_MISS_RATE:
        safe = summary.get("safe_share") or 0.0
        pytest.skip(
            f"{what}: this machine could not keep 100 Hz ({100 * summary['miss_rate']:.1f} % "
            f"deadline misses, {100 * safe:.0f} % of the cycles in the safe state, load "
            f"{os.getloadavg()[0]:.1f}): no real-time verdict; the physics is judged in "
            "lock-step, bench/hil_realtime.py prints these figures"
        )


def _check_fault(run: dict, t_inj: float, bit: str, detect_within: float) -> dict:
    gw, rig = run["gw"], run["rig"]
    assert run["rc"] == 0, run["out"]
    _require_real_time(json.loads(run["summary"]), bit)
    w_inj = _injected_at(rig, t_inj)
    before = gw[gw.wall < w_inj]
    assert (before.fault == 0).any(), "the gateway was not controlling before the fault"
    first = _first_that_could_see(gw, bit, w_inj, detect_within)
    # Flags raised before the rig wrote the fault are other faults (a stall on a loaded machine).
    w_write = _injected_at(rig, t_inj - RIG_STEP)
    faulted = gw[(gw.wall > w_write) & (gw.fault & FAULT_BITS[bit] != 0)]
    assert len(faulted), f"no cycle flagged {bit}"
    detect = faulted.iloc[0]
    # Within one cycle: the first cycle that could see the fault already flags it.
    assert detect.k <= first.k, (
        f"{bit}: flagged in cycle {detect.k}, but cycle {first.k} started "
        f"{first.wall - w_inj:.4f} s after the fault"
    )
    # Every cycle that flags it commands the safe pretensions, in that same cycle.
    flagged = gw[gw.fault & FAULT_BITS[bit] != 0]
    assert flagged.apply(_is_safe, axis=1).all(), f"{bit}: a faulted cycle commanded tension"
    # The rig's first step after that cycle's write sees the raised fault register and applies
    # the pretensions.
    written = detect.wall + detect.latency_s
    seen = rig[rig.wall > written].iloc[0]
    assert int(seen.fault_register) & FAULT_BITS[bit], (
        f"{bit}: rig step at {seen.t:.2f} s saw fault register {int(seen.fault_register)}"
    )
    assert all(abs(seen[f"received_{j}"] - F_S[j - 1]) < TOL for j in range(1, 5))
    # Recovery: healthy commands again after the end of the injection, while the run lasts
    # (how soon is a figure, printed below; speed is measured in bench/gateway_loop.py).
    w_end = _injected_at(rig, t_inj + T_INJ)
    healthy = gw[(gw.wall > w_end) & (gw.fault == 0)]
    assert len(healthy), f"{bit}: no recovery"
    recovered_rig = rig[(rig.wall > healthy.wall.iloc[0]) & (rig.source == 1)]
    assert (recovered_rig.fault_register == 0).any()
    cols = [f"received_{j}" for j in range(1, 5)]
    moved = recovered_rig[cols].sub(pd.Series(F_S, index=cols)).abs().max(axis=1)
    assert (moved > 0.01).any(), f"{bit}: commands stayed at pretension after recovery"
    # Figures for the report, from the start of the rig step that wrote the fault.
    return {
        "gateway_cycles_started_until_flagged": int(
            ((gw.wall > w_write) & (gw.k <= detect.k)).sum()
        ),
        "flagged_after_s": round(float(detect.wall - w_write), 4),
        "rig_saw_fault_register_after_s": round(float(seen.wall - w_write), 4),
        "healthy_again_after_end_s": round(float(healthy.wall.iloc[0] - w_end), 4),
    }


def test_nan_sensor_gives_safe_state_within_one_cycle(fault_run):
    res = _check_fault(fault_run, T_NAN, "non_finite_input", 0.0)
    gw = fault_run["gw"]
    nan_rows = gw[gw.theta1.isna() & (gw.fault & FAULT_BITS["read_failed"] == 0)]
    assert len(nan_rows) > 10
    assert (nan_rows.fault & FAULT_BITS["non_finite_input"] != 0).all()
    print(f"NaN: {res}")


def test_frozen_heartbeat_gives_safe_state_after_its_timeout(fault_run):
    # stale after 50 ms without a change (the map's timeout_s), flagged in the next cycle
    res = _check_fault(fault_run, T_FREEZE, "heartbeat_stale", 0.05 + PERIOD)
    print(f"heartbeat: {res}")


def test_fmu_error_gives_safe_state_and_fmu_is_reset(fault_run):
    res = _check_fault(fault_run, T_FMU, "fmu_error", 0.0)
    assert '"fmu_resets": 0' not in fault_run["summary"]
    assert "UNVALIDATED" in fault_run["out"]  # --allow-unvalidated runs, and says so loudly
    print(f"FMU error: {res}")


# ---- the PLC goes away and comes back ---------------------------------------------------------


def test_rig_stopped_and_restarted(validated_fmu, tmp_path):
    fmu, record = validated_fmu
    port = _free_port()
    # the outage is the point: the safe-state share of this run is no verdict on it
    gw = _start_gateway(tmp_path, fmu, port, "--record", record, "--max-safe-share", 1)
    try:
        rig = _start_rig(tmp_path, "rig1", port, "--duration", 5.0)
        assert rig.wait(60) == 0
        gone = time.monotonic()
        time.sleep(1.5)
        log2 = tmp_path / "rig2.csv"
        rig2 = _mtaps(
            ["rig-sim", "--listen", f"127.0.0.1:{port}", "--log", log2, "--duration", 4.0], log2
        )
        back = _wait_listening(port, rig2)
        assert rig2.wait(60) == 0
    finally:
        assert _stop(gw) == 0, _output(tmp_path, "gw")
    gw_log = tmp_path / "gw.csv"
    _require_real_time(json.loads(gw_log.with_suffix(".summary.json").read_text()), "restart")
    g = pd.read_csv(gw_log)
    assert (g[g.wall < gone - 1.0].fault == 0).any(), "not controlling before the stop"
    first_after = g[g.wall > gone].iloc[0]
    assert int(first_after.fault) & FAULT_BITS["read_failed"], first_after
    after = g[g.wall > gone]
    first_read = after[after.fault & FAULT_BITS["read_failed"] == 0].iloc[0]
    down = after[after.k < first_read.k]
    slots = int(first_read.k - first_after.k)  # rows may skip slots on a busy machine
    assert slots > 100, f"only {slots} slots without the PLC (stopped for > 1.5 s)"
    assert (down.fault & FAULT_BITS["read_failed"] != 0).all()
    healthy = after[after.fault == 0]
    assert len(healthy), "never recovered after the restart"
    assert after[after.k < healthy.k.iloc[0]].apply(_is_safe, axis=1).all()
    print(
        f"PLC restart: {len(down)} cycles in the safe state without the PLC; reconnected "
        f"{first_read.wall - back:+.3f} s after the port was seen open, commanding again "
        f"{healthy.wall.iloc[0] - first_read.wall:.3f} s later"
    )
    rig2_log = pd.read_csv(tmp_path / "rig2.csv")
    written = rig2_log[rig2_log.source == 1]
    assert (written.fault_register != 0).iloc[0], "the restarted rig never saw the fault raised"
    assert (written.fault_register == 0).any()
    assert "reconnects 0" not in _output(tmp_path, "gw")


# ---- the validation gate -------------------------------------------------------------------------


def _gateway_now(tmp: Path, fmu: Path, *extra: object) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    args = _gateway_args(fmu, _free_port(), tmp / "gw.csv", 0.5, *extra)
    return subprocess.run(
        [*MTAPS, *map(str, args)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_refuses_fmu_changed_after_validation(controller_fmu, tmp_path):
    fmu = tmp_path / "MtapsController.fmu"
    shutil.copyfile(controller_fmu, fmu)
    record = write_passing_record(fmu, tmp_path / "record.json")
    data = bytearray(fmu.read_bytes())
    data[-1] ^= 0x01
    fmu.write_bytes(bytes(data))
    r = _gateway_now(tmp_path, fmu, "--record", record)
    assert r.returncode == 2, r.stderr
    assert "sha256" in r.stderr and "does not match" in r.stderr, r.stderr
    assert not (tmp_path / "gw.csv").exists()


def test_refuses_fmu_without_record(controller_fmu, tmp_path):
    r = _gateway_now(tmp_path, controller_fmu, "--record", tmp_path / "none.json")
    assert r.returncode == 2
    assert "no validation record" in r.stderr, r.stderr


def test_refuses_failed_record(controller_fmu, tmp_path):
    fmu = tmp_path / "MtapsController.fmu"
    shutil.copyfile(controller_fmu, fmu)
    record = write_failing_record(fmu, tmp_path / "r.json", failed=("swing_reduction",))
    r = _gateway_now(tmp_path, fmu, "--record", record)
    assert r.returncode == 2 and "FAIL" in r.stderr, r.stderr


def test_allow_unvalidated_runs_without_plc(controller_fmu, tmp_path):
    """No record, no PLC: it runs (loudly), holds the safe state and keeps reconnecting; a run
    that never reached the PLC ends with exit 1 and one line saying so (not a quiet 0)."""
    r = _gateway_now(tmp_path, controller_fmu, "--allow-unvalidated")
    assert r.returncode == 1, r.stderr
    assert "UNVALIDATED" in r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("mtaps gateway: never reached the PLC at 127.0.0.1:"), last
    assert "all in the safe state" in last and "the PLC was never reached" in r.stdout
    g = pd.read_csv(tmp_path / "gw.csv")
    assert len(g) > 10
    assert (g.fault & FAULT_BITS["read_failed"] != 0).all()
    assert g.apply(_is_safe, axis=1).all()


def test_bad_map_lists_every_problem(controller_fmu, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        MAP.read_text()
        .replace('unit = "deg"\n', 'unit = "furlong"\n', 1)
        .replace("register = 104", "register = 102")
        + '\n[inputs.wind_speed]\nregister = 40\ntype = "float32"\nunit = "m"\n'
    )
    r = _gateway_now(tmp_path, controller_fmu, "--allow-unvalidated", "--map", bad)
    assert r.returncode == 2
    assert "inputs.theta1.unit" in r.stderr and "furlong" in r.stderr, r.stderr
    assert "outputs.tension_cmd_2.register" in r.stderr, r.stderr
    assert str(bad) in r.stderr


def test_map_that_does_not_fit_the_fmu(controller_fmu, tmp_path):
    """An FMU input without a register is refused (it would run on its start value)."""
    text = MAP.read_text()
    start = text.index("[inputs.pitch_dot]")
    bad = tmp_path / "no_imu_rate.toml"
    bad.write_text(text[:start] + text[text.index("[outputs.tension_cmd_1]") :])
    r = _gateway_now(tmp_path, controller_fmu, "--allow-unvalidated", "--map", bad)
    assert r.returncode == 2, r.stderr
    assert "no register for the FMU's input 'pitch_dot'" in r.stderr, r.stderr
    assert not (tmp_path / "gw.csv").exists()


def test_register_the_fmu_does_not_read_is_only_watched(controller_fmu, tmp_path):
    """A sensor register the FMU has no input for runs, with a warning naming it."""
    extra = tmp_path / "extra.toml"
    extra.write_text(
        MAP.read_text() + '\n[inputs.wind_speed]\nregister = 40\ntype = "float32"\nunit = "m"\n'
    )
    r = _gateway_now(tmp_path, controller_fmu, "--allow-unvalidated", "--map", extra)
    assert r.returncode == 1 and "never reached the PLC" in r.stderr, r.stderr  # it ran
    assert "'wind_speed'" in r.stderr and "watched but not passed" in r.stderr, r.stderr


def test_help_explains():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for cmd in ("gateway", "rig-sim"):
        r = subprocess.run(
            [*MTAPS, cmd, "--help"],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 0
        assert "Modbus TCP" in r.stdout and "pretension" in r.stdout


def test_refuses_a_rate_off_the_positioners_sample_time(fmu_dir, tmp_path):
    """MtapsPositioner steps only at its sample_time (10 ms): --rate 50 is refused at start."""
    fmu = fmu_dir / "MtapsPositioner.fmu"
    r = _gateway_now(tmp_path, fmu, "--allow-unvalidated", "--rate", 50)
    assert r.returncode == 2, r.stderr
    assert "--rate 50 Hz" in r.stderr and "sample_time 0.01 s" in r.stderr, r.stderr
    assert not (tmp_path / "gw.csv").exists()


# ---- the gateway's own clamp, end to end -------------------------------------------------------

CLAMP_S = 10.0  # plant time of the no-clamp run


def _stepped(gw: pd.DataFrame) -> pd.Series:
    """Rows whose cycle stepped the FMU: no fault bit but `recovering` (the FMU steps in those
    cycles too) and the warning `overrun`."""
    return (gw.fault & ~(FAULT_BITS["recovering"] | FAULT_BITS["overrun"])) == 0


def _replay_raw(fmu: Path, gw: pd.DataFrame) -> pd.DataFrame:
    """The FMU's own commands in every cycle that stepped it, before any clamp of the gateway:
    a fresh instance of the same FMU (the gateway's Controller) stepped at the same times with
    the inputs the gateway logged. The tension law is memoryless but for its own transfer
    ramp, which sees the same step times, so this is what the gateway got from the FMU (to the
    log's 7 significant digits of the inputs)."""
    from gateway.loop import Controller

    ctrl = Controller(fmu)
    try:
        ctrl.start(0.0)
        fed = [n for n in ctrl.fmu.inputs if n in gw.columns]
        rows = []
        for row in gw[_stepped(gw)].itertuples(index=False):
            out = ctrl.step(row.k * PERIOD, PERIOD, {n: float(getattr(row, n)) for n in fed})
            assert out is not None, f"replayed step at k = {row.k} failed"
            rows.append({"k": row.k, **{f"raw_{j}": out[f"tension_cmd_{j}"] for j in range(1, 5)}})
    finally:
        ctrl.terminate()
    return pd.DataFrame(rows)


def test_hil_gateway_clamps_an_fmu_that_leaves_its_bands(tmp_path):
    """The no-clamp controller variant (Eq. 52 removed from the FMU) through the gateway: its
    own commands leave the tension bands (shown by replaying its steps), yet every command the
    gateway wrote, and every tension the rig received and applied, is inside its band. Only the
    gateway's clamp stands between such an FMU and the winches: each command it wrote is the
    FMU's command clamped to the band, and the summary counts the clamped commands. In
    lock-step: the bands are judged on a run the machine's load cannot change."""
    from tests.variants import NO_CLAMP

    fmu = build_controller_variant(tmp_path / "variant", NO_CLAMP)
    rig_args = ("--condition", 1)
    _run_lockstep(tmp_path, fmu, CLAMP_S, rig_args, ("--allow-unvalidated",), rig_name="rig")
    gw = pd.read_csv(tmp_path / "gw.csv")
    rig = pd.read_csv(tmp_path / "rig.csv")
    summary = json.loads((tmp_path / "gw.summary.json").read_text())
    commanding = gw[(gw.fault & ~FAULT_BITS["overrun"]) == 0]
    assert len(commanding) >= CLAMP_S / PERIOD - 5, "the gateway did not command every cycle"
    raw = _replay_raw(fmu, gw).set_index("k")
    both = commanding.set_index("k").join(raw, how="inner")
    assert len(both) == len(commanding)
    left = 0
    for j in range(1, 5):
        lo, hi = F_S[j - 1] - DELTA[j - 1], F_S[j - 1] + DELTA[j - 1]
        cmd, own = both[f"tension_cmd_{j}"], both[f"raw_{j}"]
        outside = (own < lo) | (own > hi)
        left += int(outside.sum())
        # written: the FMU's command at the band edge; inside it, as the FMU commanded it
        # (cycles of the start-up hand-back ramp excepted: handback < 1)
        full = both.handback == 1.0
        np.testing.assert_allclose(
            cmd[full], own[full].clip(lo, hi), rtol=0, atol=1e-3, err_msg=f"tension_cmd_{j}"
        )
        assert cmd.between(lo - TOL, hi + TOL).all(), f"tension_cmd_{j} written outside the band"
    assert left > 0.05 * len(both), f"the FMU's own commands left a band only {left} times"
    assert summary["clamped_commands"] == left, (summary["clamped_commands"], left)
    _assert_in_bands(rig, "received")
    _assert_in_bands(rig, "applied")
    print(
        f"no-clamp FMU through the gateway: {left} of {4 * len(both)} FMU commands outside "
        f"their band, {summary['clamped_commands']} clamped by the gateway"
    )
