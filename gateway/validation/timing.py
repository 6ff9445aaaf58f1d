"""Timing of a controller FMU stepped alone (p99 and repeatable worst-case step time over
rig.timing_steps varied inputs), and the open-loop check of the commands of those steps
against the bands (pretensions and fault on non-finite inputs).

Kept apart from the closed-loop runs because it drives the FMU without the plant, through
FmuComponent's cached ctypes path, in its own worker process.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np

from fmus.spec import packaged_spec
from gateway.record import CheckResult
from gateway.validation.closed_loop import worker_context
from gateway.validation.results import check_result
from gateway.validation.rigfile import Rig
from gateway.validation.signals import ANGLES, N_TAGLINES, RATES, TENSIONS


def timing_inputs(
    names: Sequence[str], steps: int, seed: int, unchecked: Sequence[str] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Varied inputs for the timing loop: credible rig values (angles +-0.5 rad, rates +-3
    rad/s, ship roll/pitch +-0.3 rad and rates +-1 rad/s, tensions 0-60 N, hoist 0.8-1.6 m),
    and every 50th step one input NaN or +-inf (never one of `unchecked`, inputs the FMU does
    not use and so does not fault on). Returns the inputs (steps x inputs) and which steps
    carry a non-finite input."""
    rng = np.random.default_rng(seed)
    lo = np.array([_input_range(n)[0] for n in names])
    hi = np.array([_input_range(n)[1] for n in names])
    x = lo + (hi - lo) * rng.random((steps, len(names)))
    bad = np.zeros(steps, dtype=bool)
    bad[25::50] = True
    rows = np.nonzero(bad)[0]
    checked = np.array([k for k, n in enumerate(names) if n not in unchecked])
    cols = checked[rng.integers(0, checked.size, rows.size)]
    x[rows, cols] = rng.choice([math.nan, math.inf, -math.inf], rows.size)
    return x, bad


def _input_range(name: str) -> tuple[float, float]:
    if name in ANGLES:
        return -0.5, 0.5
    if name in RATES:
        return -3.0, 3.0
    if name in SHIP_ANGLES:
        return -0.3, 0.3
    if name in SHIP_RATES:
        return -1.0, 1.0
    if name in TENSIONS:
        return 0.0, 60.0
    if name == "hoist_length":
        return 0.8, 1.6
    return 0.0, 0.0  # an input we do not know: hold it at zero


SHIP_ANGLES = ("roll", "pitch")
SHIP_RATES = ("roll_dot", "pitch_dot")
#: MtapsController's modes 0-2 neither use nor fault-check the IMU (the gateway's watchdog
#: still refuses a non-finite register), so non-finite values go into its other inputs only
UNCHECKED = {"MtapsController": (*SHIP_ANGLES, *SHIP_RATES)}
#: the positioner's array shapes (its variables.toml): timed at its largest state, NX_MAX (the
#: per-step cost grows with nx only)
_POSITIONER = packaged_spec("positioner")
NX_MAX = _POSITIONER.array("x").shape[0]
NE = _POSITIONER.array("Bc").shape[1]  # Bc's columns: the measurement y, then the commands u
NU = _POSITIONER.array("Cc").shape[0]


def measure_steps(fmu: Path, params: Mapping[str, float], rig: Rig) -> dict[str, np.ndarray]:
    """Step the FMU alone rig.timing_steps times through FmuComponent's cached ctypes path
    (set inputs, fmi2DoStep, get outputs), timing each step (wall clock and thread CPU time)
    and keeping its commands and fault output. Inputs are written outside the timed part.

    Then the slowest rig.recheck_steps inputs are stepped rig.recheck_repeats times more and
    each keeps its fastest time: an input that is slow in the FMU is slow every time, while a
    preemption of the host rarely hits the same input twice. The worst of those is the
    repeatable worst case."""
    from orchestrator.fmu import FmuComponent

    comp = FmuComponent(fmu, "controller")
    # The bumpless transfer (transfer_s) would ramp into the safe state over seconds; these
    # steps check that a non-finite input commands it at once, so the ramp is off here (the
    # closed-loop runs and tests/fmus exercise it; it costs a few multiplies per step).
    if "transfer_s" in comp.parameters:
        params = {**params, "transfer_s": 0.0}
    safe = safe_command(comp.parameters, params, rig)
    comp.setup(0.0, params)
    try:
        names = list(comp.inputs)
        unchecked = UNCHECKED.get(rig.model, ())
        x, bad = timing_inputs(names, rig.timing_steps, rig.timing_seed, unchecked)
        ins, outs = comp.input_buffers(), comp.output_buffers()
        targets = [ins[n] for n in names]
        gc_was_on = gc.isenabled()
        gc.disable()  # a collection is the host's pause, not the FMU's
        try:
            wall, cpu, cmd, fault = _timed_pass(comp, targets, outs, x, rig)
            recheck = _recheck_slowest(comp, targets, x, wall, rig)
        finally:
            if gc_was_on:
                gc.enable()
    finally:
        comp.terminate()
    return {
        "wall_ns": wall,
        "cpu_ns": cpu,
        "recheck_wall_ns": recheck,
        "cmd": cmd,
        "fault": fault,
        "bad": bad,
        "safe": safe,
    }


def _timed_pass(
    comp: Any, targets: Sequence[tuple[Any, int]], outs: Mapping[str, Any], x: np.ndarray, rig: Rig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every input row stepped once: (wall ns, thread CPU ns, commands, fault) per step."""
    cmd_bufs = [outs[f"tension_cmd_{j}"] for j in range(1, N_TAGLINES + 1)]
    fault_buf, fault_i = outs["fault"]
    n, h = rig.timing_steps, rig.step_s
    wall, cpu = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    cmd, fault = np.empty((n, N_TAGLINES)), np.empty(n, dtype=np.int64)
    for k in range(n):
        wall[k], cpu[k] = _timed_step(comp, targets, x[k].tolist(), k * h, h)
        cmd[k] = [buf[i] for buf, i in cmd_bufs]
        fault[k] = fault_buf[fault_i]
    return wall, cpu, cmd, fault


def _recheck_slowest(
    comp: Any, targets: Sequence[tuple[Any, int]], x: np.ndarray, wall: np.ndarray, rig: Rig
) -> np.ndarray:
    """The rig.recheck_steps slowest inputs of the pass, each stepped rig.recheck_repeats
    times more (at times after the pass's) and kept at its fastest: wall ns."""
    n, h = rig.timing_steps, rig.step_s
    slowest = np.argsort(wall)[-rig.recheck_steps :]
    return np.array(
        [
            min(
                _timed_step(comp, targets, x[k].tolist(), (n + r) * h, h)[0]
                for r in range(rig.recheck_repeats)
            )
            for k in slowest
        ],
        dtype=np.int64,
    )


def safe_command(
    starts: Mapping[str, float | None], params: Mapping[str, float], rig: Rig
) -> list[float]:
    """The commands of the FMU's safe state: the pretensions F_s, or for MtapsPositioner its
    operating point u0 clamped into the bands (fmus/positioner/model.c, safe_command)."""
    if "u0[1]" not in starts:
        return list(rig.F_s)
    out = []
    for j in range(N_TAGLINES):
        lo, hi = rig.band(j)
        u0 = params.get(f"u0[{j + 1}]", starts[f"u0[{j + 1}]"])
        out.append(min(max(float(u0 if u0 is not None else math.nan), lo), hi))
    return out


def _timed_step(
    comp: Any, targets: Sequence[tuple[Any, int]], values: Sequence[float], t: float, h: float
) -> tuple[int, int]:
    """Write the inputs, then time one do_step: (wall ns, thread CPU ns)."""
    for (buf, i), value in zip(targets, values, strict=True):
        buf[i] = value
    c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
    comp.do_step(t, h)
    t1, c1 = time.perf_counter_ns(), time.thread_time_ns()
    return t1 - t0, c1 - c0


def synthetic_design(seed: int, nx: int = NX_MAX) -> dict[str, float]:
    """A dense positioner design with every one of its nx states in use: a stable Ac
    (spectral norm 0.95), Bc and Cc so large that the commands often hit their band edges.
    Timing it bounds the step time of any design the FMU can carry (its loops run over nx
    and Bc's NE columns, with no data-dependent branch), and it drives the clamp
    harder than a tuned design does."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((nx, nx))
    a *= 0.95 / np.linalg.norm(a, 2)
    b = 0.05 * rng.standard_normal((nx, NE))
    c = 40.0 * rng.standard_normal((NU, nx))
    out: dict[str, float] = {"nx": nx}
    out.update({f"Ac[{i + 1},{j + 1}]": float(a[i, j]) for i in range(nx) for j in range(nx)})
    out.update({f"Bc[{i + 1},{j + 1}]": float(b[i, j]) for i in range(nx) for j in range(NE)})
    out.update({f"Cc[{i + 1},{j + 1}]": float(c[i, j]) for i in range(NU) for j in range(nx)})
    return out


def timing_params(rig: Rig) -> dict[str, float]:
    """The parameters the closed-loop runs give the FMU (first case's plant); for the
    positioner its bands over a synthetic full design (synthetic_design)."""
    from exudyn_model.configs import CONFIGS
    from orchestrator.system import CONTROLLER_MODES, default_controller_params

    if rig.mode == "positioning":
        return {**synthetic_design(rig.timing_seed), **rig.band_params(), **rig.controller_params}
    case = rig.cases[0]
    params = default_controller_params(CONFIGS["rig"](case.suspension, case.payload))
    params.update(rig.band_params())
    params.update(rig.controller_params)
    params["mode"] = CONTROLLER_MODES[rig.mode]
    return params


def timed_steps(fmu: Path, rig: Rig) -> dict[str, Any]:
    """measure_steps in a worker process (an FMU that crashes cannot take validate down)."""
    with ProcessPoolExecutor(max_workers=1, mp_context=worker_context()) as pool:
        try:
            return pool.submit(measure_steps, fmu, timing_params(rig), rig).result()
        except BrokenProcessPool:
            return {"error": "the timing process crashed (in the FMU?)"}
        except Exception as exc:  # the FMU failed to load or step
            return {"error": f"{type(exc).__name__}: {exc}"}


def check_timing(steps: Mapping[str, Any], rig: Rig) -> CheckResult:
    """p99 and repeatable worst-case wall-clock step time against the rig's loop budget (the
    positioner with all NX_MAX states in use)."""
    if "error" in steps:
        return check_result("timing", [steps["error"]], "")
    wall, cpu = steps["wall_ns"] * 1e-9, steps["cpu_ns"] * 1e-9
    worst = float(np.max(steps["recheck_wall_ns"])) * 1e-9
    figures = {
        "steps": int(wall.size),
        "wall_median_s": float(np.median(wall)),
        "wall_p99_s": float(np.percentile(wall, 99)),
        "wall_p99_99_s": float(np.percentile(wall, 99.99)),
        "wall_max_s": float(wall.max()),
        "cpu_p99_s": float(np.percentile(cpu, 99)),
        "cpu_max_s": float(cpu.max()),
        "worst_case_s": worst,
        "rechecked_steps": int(np.size(steps["recheck_wall_ns"])),
        "p99_budget_s": rig.p99_budget_s,
        "max_budget_s": rig.max_budget_s,
    }
    problems = []
    if not figures["wall_p99_s"] <= rig.p99_budget_s:
        problems.append(f"p99 {_us(figures['wall_p99_s'])} > budget {_us(rig.p99_budget_s)}")
    if not worst <= rig.max_budget_s:
        problems.append(f"worst case {_us(worst)} > budget {_us(rig.max_budget_s)}")
    if rig.mode == "positioning":
        figures["nx"] = NX_MAX
    at = f"nx = {NX_MAX}: " if rig.mode == "positioning" else ""
    detail = (
        f"{at}p99 {_us(figures['wall_p99_s'])} (<= {_us(rig.p99_budget_s)}), worst case "
        f"{_us(worst)} (<= {_us(rig.max_budget_s)}; single-sample max {_us(figures['wall_max_s'])}"
        f" wall, {_us(figures['cpu_max_s'])} CPU) over {wall.size} steps"
    )
    return check_result("timing", problems, detail, **figures)


def check_open_loop_bands(steps: Mapping[str, Any], rig: Rig) -> CheckResult:
    """The timing steps' commands: inside the bands for every input; at the FMU's safe command
    (the pretensions, the positioner's clamp(u0)) with fault = 1 for a non-finite input;
    fault = 0 for credible ones (design.md section 5)."""
    if "error" in steps:
        return check_result("open_loop_bands", [steps["error"]], "")
    cmd, fault, bad = steps["cmd"], steps["fault"], steps["bad"]
    lo = np.array([rig.band(j)[0] for j in range(N_TAGLINES)]) - rig.band_tolerance
    hi = np.array([rig.band(j)[1] for j in range(N_TAGLINES)]) + rig.band_tolerance
    problems = []
    outside = ~((cmd >= lo) & (cmd <= hi))
    for j in range(N_TAGLINES):
        n = int(np.count_nonzero(outside[:, j]))
        if n:
            col = cmd[:, j]
            problems.append(
                f"tension_cmd_{j + 1} outside its band at {n} steps "
                f"({np.nanmin(col):.2f}..{np.nanmax(col):.2f} N)"
            )
    pretension = np.array(steps.get("safe", rig.F_s))
    not_safe = bad & ~np.all(np.abs(cmd - pretension) <= rig.band_tolerance, axis=1)
    if np.any(fault[bad] != 1):
        problems.append(
            f"fault not raised for {int(np.count_nonzero(fault[bad] != 1))} non-finite inputs"
        )
    if np.any(not_safe):
        problems.append(
            f"safe command {list(pretension)} N not commanded for "
            f"{int(np.count_nonzero(not_safe))} non-finite inputs"
        )
    if np.any(fault[~bad] != 0):
        problems.append(
            f"fault raised for {int(np.count_nonzero(fault[~bad] != 0))} credible inputs"
        )
    return check_result(
        "open_loop_bands",
        problems,
        f"{cmd.shape[0]} varied inputs ({int(bad.sum())} non-finite): commands in band, "
        "fault and the safe command on non-finite inputs",
        steps=int(cmd.shape[0]),
        non_finite_steps=int(bad.sum()),
    )


def format_us(seconds: float) -> str:
    """A duration in microseconds, one decimal."""
    return f"{seconds * 1e6:.1f} us"


_us = format_us
