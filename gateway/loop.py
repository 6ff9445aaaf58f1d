"""The gateway's real-time loop: PLC inputs -> controller FMU -> PLC outputs, with a watchdog.

Timing. Cycle k starts at `start + k * period` on the monotonic clock (never an accumulated
sum of sleeps); the loop sleeps to just before the deadline and spins the last `spin_s`. Each
cycle records its start jitter (actual start - deadline) and latency (start -> outputs
written). A cycle still running at the next deadline is a deadline miss, counted once however
many slots it overran; the slots it overran entirely are skipped (counted apart), never run
back to back. A cycle that starts, or ends, more than one period after its deadline (the PLC
then went more than two periods without a fresh command) raises the warning bit `overrun`
(in its own write, or in the next one), counted once per overrun.

Watchdog (gateway.watchdog.Watchdog, a pure decision). Every cycle the gateway reads all
inputs in one request, checks them and, only when everything is healthy, steps the FMU and
writes its (clamped) commands. Otherwise it writes the safe pretensions and raises fault bits
in the fault register (FAULT_BITS): a fault bit is set exactly when the safe pretensions are
commanded (the warning bit `overrun` commands nothing: see gateway.watchdog). Reasons: the PLC
heartbeat has not changed for its timeout, a read or write failed (any malformed, late,
refused or missing reply: gateway.modbus.ModbusTcp; it keeps reconnecting), a non-finite or
out-of-range input, an FMU error (the FMU is re-instantiated from the same archive every
`fmu_retry_s` until it steps again), a fault flagged by the FMU itself, a non-finite FMU
output. A failed read does not skip the write: the same cycle writes the safe state and the
fault bits (re-opening a connection the read lost, when due), so the PLC sees them on the
first write that can succeed. After a fault it holds the safe state for `recover_cycles`
healthy cycles (bit RECOVERING), then hands back: each command ramps from its safe value to
the FMU's over `handback_s` (fault 0), unless only the FMU's own fault output caused the
episode (the FMU then ramps back itself) or the law has a dynamic state (`dynamic_law`: the
positioner; see LoopConfig.handback_s). A stateful FMU (local variables: MtapsPositioner)
that a fault keeps from stepping for more than `state_reset_s` is re-instantiated once during
the fault (its state x = 0, as its own fault handling does), so it never resumes from a state
far behind the plant. Every commanded tension is clamped to its band on the gateway side too,
whatever the FMU returns; nothing the PLC sends ends the loop.

Lock-step (`LoopConfig.lockstep`, `mtaps gateway --lockstep` against `mtaps rig-sim
--lockstep`; the protocol is gateway.lockstep). Cycle k waits for the rig's `ack` == k instead
of a deadline, then runs the same read, watchdog, FMU step, clamp and write, with the
`cycle` count k + 1 in the write; the watchdog's and the FMU retry's clock is the slot time
k / rate instead of the monotonic clock, so a lock-step run is a function of its case alone
(its log has no clock columns). A failed read or write is retried within the bound (the
link's faults are the real-time run's to show); no ack within `lockstep_timeout` ends the
run with LockstepTimeoutError.
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
import time
from array import array
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from gateway.codec import Codec
from gateway.lockstep import DEFAULT_TIMEOUT_S, LockstepTimeoutError, poll
from gateway.modbus import PlcClient
from gateway.regmap import Register, RegisterMap
from gateway.swing import DEFAULT_WINDOW_S, SwingWindow, format_figures
from gateway.watchdog import FAULT_BITS, WARNINGS, OutputSpec, Watchdog, describe_fault

if TYPE_CHECKING:
    from orchestrator.fmu_archive import FmuArchive

__all__ = [
    "FAULT_BITS",
    "WARNINGS",
    "Controller",
    "CycleLog",
    "CycleRow",
    "Gateway",
    "LockstepTimeoutError",
    "LoopConfig",
    "OutputSpec",
    "Watchdog",
    "bind_map",
    "describe_fault",
    "dynamic_law",
    "format_summary",
    "run_verdict",
    "set_realtime",
]
B = FAULT_BITS


def set_realtime(priority: int) -> None:
    """Run this process under SCHED_FIFO at `priority` (1..99) so ordinary processes cannot
    delay the loop (the kernel's RT throttling still leaves them 5 %). OSError without the
    privilege (root or CAP_SYS_NICE)."""
    import os

    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


# ---- the FMU side ------------------------------------------------------------------------------


def bind_map(
    regmap: RegisterMap,
    fmu_inputs: Mapping[str, str],
    fmu_outputs: Mapping[str, str],
    fmu_params: Mapping[str, float | None],
) -> tuple[list[OutputSpec], list[str], list[str]]:
    """Check the map against an FMU (names and units of its inputs/outputs, its F_s/delta
    parameters) -> (output specs, problems, warnings). `fmu_inputs`/`fmu_outputs` map each
    variable name to its unit.

    Every FMU input needs a register (an FMU input left at its start value would control on a
    fake measurement). A map input the FMU has no input for is still read and watched by the
    watchdog (finite, in range), only not passed on: the rig's map names every sensor the PLC
    has, and each controller FMU reads the ones it uses (a warning says which)."""
    problems: list[str] = []
    warnings: list[str] = []
    _bind_inputs(regmap, fmu_inputs, problems, warnings)
    specs = _bind_outputs(regmap, fmu_outputs, fmu_params, problems)
    return specs, problems, warnings


def _bind_inputs(
    regmap: RegisterMap, fmu_inputs: Mapping[str, str], problems: list[str], warnings: list[str]
) -> None:
    """The input registers against the FMU's inputs: units agree, every FMU input has a
    register (a map input the FMU does not read is a warning)."""
    where = regmap.path
    for reg in regmap.inputs:
        if reg.name not in fmu_inputs:
            warnings.append(
                f"register {reg.name!r} ({where}: inputs.{reg.name}) is watched but not passed: "
                "the FMU has no such input"
            )
        elif fmu_inputs[reg.name] and fmu_inputs[reg.name] != reg.si_unit:
            problems.append(
                f"{where}: inputs.{reg.name}.unit: {reg.unit!r} is {reg.si_unit}, "
                f"the FMU's input is in {fmu_inputs[reg.name]}"
            )
    mapped_in = {r.name for r in regmap.inputs}
    for name in fmu_inputs:
        if name not in mapped_in:
            problems.append(
                f"{where}: inputs: no register for the FMU's input {name!r} (it would run on "
                "its start value, not a measurement)"
            )


def _bind_outputs(
    regmap: RegisterMap,
    fmu_outputs: Mapping[str, str],
    fmu_params: Mapping[str, float | None],
    problems: list[str],
) -> list[OutputSpec]:
    """The output registers against the FMU's outputs: every tension command has a register,
    and each register an FMU output, a band and a safe value in it (its OutputSpec)."""
    where = regmap.path
    specs = []
    mapped_out = {r.name for r in regmap.outputs}
    for name in fmu_outputs:
        if name.startswith("tension_cmd_") and name not in mapped_out:
            problems.append(
                f"{where}: outputs: no register for the FMU's {name} (a winch without command)"
            )
    for reg in regmap.outputs:
        spec = _output_spec(reg, fmu_outputs, fmu_params, where, problems)
        if spec is not None:
            specs.append(spec)
    return specs


def _output_spec(
    reg: Register,
    fmu_outputs: Mapping[str, str],
    fmu_params: Mapping[str, float | None],
    where: Path,
    problems: list[str],
) -> OutputSpec | None:
    """One output register bound to the FMU's output of its name, or None (its problems
    appended) when there is no such output, no usable band or no safe value inside it."""
    if reg.name not in fmu_outputs:
        problems.append(f"{where}: outputs.{reg.name}: the FMU has no output {reg.name!r}")
        return None
    if fmu_outputs[reg.name] and fmu_outputs[reg.name] != reg.si_unit:
        problems.append(
            f"{where}: outputs.{reg.name}.unit: {reg.unit!r} is {reg.si_unit}, "
            f"the FMU's output is in {fmu_outputs[reg.name]}"
        )
    band = _band_and_safe(reg, fmu_params, where, problems)
    if band is None:
        return None
    lo, hi, safe = band
    if not lo <= hi:
        problems.append(
            f"{where}: outputs.{reg.name}: the map's [min, max] and the FMU's band "
            f"[F_s - delta, F_s + delta] do not overlap"
        )
        return None
    if not lo <= safe <= hi:
        problems.append(f"{where}: outputs.{reg.name}: safe value {safe} outside [{lo}, {hi}]")
        return None
    return OutputSpec(reg, lo, hi, safe)


def _band_and_safe(
    reg: Register, fmu_params: Mapping[str, float | None], where: Path, problems: list[str]
) -> tuple[float, float, float] | None:
    """(lo, hi, safe) of an output register: the map's [min, max], for a tension command
    narrowed to the FMU's [F_s - delta, F_s + delta] with the FMU's own safe command; None
    (its problem appended) for a tension command without a band or a safe value."""
    lo = -math.inf if reg.min is None else reg.min
    hi = math.inf if reg.max is None else reg.max
    safe = reg.safe
    if reg.name.startswith("tension_cmd_"):
        j = reg.name.removeprefix("tension_cmd_")
        fs, delta = fmu_params.get(f"F_s_{j}"), fmu_params.get(f"delta_{j}")
        if fs is not None and delta is not None:
            lo, hi = max(lo, fs - delta), min(hi, fs + delta)
            # The FMU's own safe command: F_s, or a positioner's operating point clamp(u0)
            # (its design holds the hook with u0, up to delta away from F_s: stepping to
            # F_s was itself the kick), so a PLC-side fault commands what the FMU would.
            u0 = fmu_params.get(f"u0[{j}]")
            own = fs if u0 is None else min(max(u0, fs - delta), fs + delta)
            safe = own if safe is None else safe
        elif reg.min is None or reg.max is None:
            problems.append(
                f"{where}: outputs.{reg.name}: no band (the FMU has no F_s_{j}/delta_{j}; "
                "give min and max)"
            )
            return None
        if safe is None:
            problems.append(f"{where}: outputs.{reg.name}.safe: no safe value (no F_s_{j})")
            return None
    if safe is None:
        safe = min(max(0.0, lo), hi)
    return lo, hi, safe


class Controller:
    """The controller FMU, re-instantiable after an error.

    `source` is an FmuArchive (the bytes that were vetted and hashed: the caller keeps it and
    closes it) or a path (then the archive is opened here, once, and closed by `terminate`).
    A reset builds a fresh instance from the same archive, never from the path again: what
    runs after a reset is the code that was checked at start."""

    def __init__(self, source: Path | str | FmuArchive) -> None:
        from orchestrator.fmu import FmuComponent

        self._own = None
        if isinstance(source, str | Path):
            try:
                from orchestrator.fmu_archive import FmuArchive
            except ImportError:  # before the one loader exists: the path, as before
                source = Path(source)
            else:
                source = self._own = FmuArchive.open(Path(source), name="controller")
        self.source = source
        self.path = Path(getattr(source, "path", source))
        try:
            self.fmu = FmuComponent(source, "controller")
        except BaseException:
            self._close_own()
            raise
        self.ok = False

    def start(self, t: float) -> None:
        self.fmu.setup(t, {})
        self.ok = True

    def reset(self, t: float) -> bool:
        """Free the instance and instantiate a fresh one from the same archive at time t;
        True if that worked."""
        from orchestrator.fmu import FmuComponent

        with contextlib.suppress(Exception):
            self.fmu.terminate()  # an instance in its error state refuses fmi2Terminate
        try:
            fmu = FmuComponent(self.source, "controller")
            fmu.setup(t, {})
        except Exception:
            self.ok = False
            return False
        self.fmu = fmu
        self.ok = True
        return True

    def step(self, t: float, h: float, inputs: Mapping[str, float]) -> dict[str, float] | None:
        """Outputs after one step, or None if the FMU failed in any way (it then needs a
        reset)."""
        try:
            self.fmu.set_inputs(inputs)
            self.fmu.do_step(t, h)
            return self.fmu.get_outputs()
        except Exception:
            self.ok = False
            return None

    def terminate(self) -> None:
        with contextlib.suppress(Exception):
            self.fmu.terminate()
        self._close_own()

    def _close_own(self) -> None:
        own, self._own = self._own, None
        if own is not None:
            with contextlib.suppress(Exception):
                own.close()


# ---- the loop ------------------------------------------------------------------------------------


@dataclass
class LoopConfig:
    rate: float = 100.0  # Hz
    duration: float | None = None  # s; None: until stopped
    log: Path | None = None
    recover_cycles: int = 3
    fmu_retry_s: float = 0.5
    reconnect_s: float = 0.05
    spin_s: float = 0.0002
    # A stateful FMU not stepped for longer than this (a fault) is re-instantiated: a gap of a
    # few cycles (a single failed write) is one its estimator rides out, a longer one leaves
    # its state behind the plant. 50 ms: the paper rig's heartbeat timeout, 5 cycles at 100 Hz.
    state_reset_s: float = 0.05
    # Hand-back from the safe pretensions to the FMU's commands after a safe-state episode:
    # a linear ramp over this time. 2 s is about one period P of the rig's hook pendulum
    # (2 pi sqrt(1.2 m / g) = 2.2 s): a linear ramp of length T excites that mode
    # |sinc(pi T / P)| as much as a step does (0.64 at T = P/2, about 0.1 at 2 s), and the
    # beam's faster mode less; the same 2 s as the controller FMU's own transfer_s, so the
    # hand-back looks the same whichever side ended the episode. 0: no ramp (a step).
    # Only for a memoryless law (MtapsController): a law with a dynamic state (dynamic_law:
    # MtapsPositioner) updates that state with the command it outputs itself, so blending its
    # output here feeds the plant something else than its state assumes for the whole ramp.
    # Measured in the HIL positioner run (1 s ramp): average swing reduction -27 % with the
    # ramp, +48-50 % without. It is handed back without one.
    handback_s: float = 2.0
    # Lock-step (gateway.lockstep): wait for the rig's ack instead of the clock, at most
    # lockstep_timeout seconds of wall time per wait.
    lockstep: bool = False
    lockstep_timeout: float = DEFAULT_TIMEOUT_S
    # How it went: swing figures from the PLC's readings over the last window_s, printed
    # every status_s (None: only at the end).
    window_s: float = DEFAULT_WINDOW_S
    status_s: float | None = None


def dynamic_law(fmu: object) -> bool:
    """True if the FMU's law has a dynamic state updated from its own commands: a parameter
    nx > 0 or a local state vector x (MtapsPositioner). Bookkeeping locals (ramp timers, last
    fault, as MtapsController has) do not count."""
    nx = getattr(fmu, "parameters", {}).get("nx")
    if nx is not None:
        return nx > 0
    md = getattr(fmu, "md", None)
    names = [v.name for v in md.modelVariables if v.causality == "local"] if md else []
    return any(n == "x" or n.startswith("x[") for n in names)


@dataclass(frozen=True)
class CycleRow:
    """What one cycle logs: a row of the CSV (its time is k x period)."""

    k: int  # the slot
    wall: float  # s, monotonic clock at the cycle's start
    jitter: float  # s, start - deadline
    latency: float  # s, start -> outputs written
    late: int  # 1: the cycle ran past the next deadline
    fault: int  # the fault register written (warnings included)
    beat: int  # the PLC heartbeat read (-1: no read)
    inputs: list[float]  # every map input, in map order (NaN: not read)
    outputs: list[float]  # the commands written
    fmu_fault: float  # the FMU's fault output (NaN: not stepped)
    period: float  # s
    handback: float = 1.0  # weight of the FMU's commands in a hand-back ramp (1: all the FMU's)


class CycleLog:
    """Per-cycle CSV rows (written as the loop runs) and the figures for the summary."""

    #: the columns that depend on the clock, left out of a lock-step log (`clock` False)
    CLOCK_COLUMNS = ("wall", "jitter_s", "latency_s", "late")

    def __init__(
        self, path: Path | None, inputs: list[str], outputs: list[str], clock: bool = True
    ) -> None:
        self.clock = clock
        self.latency = array("d")
        self.jitter = array("d")
        self.late = 0
        self.skipped = 0
        self.overruns = 0
        self.fault_cycles = 0
        self.episodes = 0
        self._f = None
        if path is not None:
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._f = open(path, "w", buffering=1 << 16)
            cols = ["k", "t", "wall", "jitter_s", "latency_s", "late", "fault", "plc_heartbeat"]
            if not clock:
                cols = [c for c in cols if c not in self.CLOCK_COLUMNS]
            cols += inputs + outputs + ["fmu_fault", "handback"]
            self._f.write(",".join(cols) + "\n")

    def row(self, cycle: CycleRow) -> None:
        """Log one cycle."""
        self.latency.append(cycle.latency)
        self.jitter.append(cycle.jitter)
        if self._f is not None:
            c = cycle
            timing = f"{c.wall:.6f},{c.jitter:.6g},{c.latency:.6g},{c.late}," if self.clock else ""
            self._f.write(
                f"{c.k},{c.k * c.period:.6f},{timing}{c.fault},{c.beat},"
                + ",".join(f"{v:.7g}" for v in c.inputs)
                + ","
                + ",".join(f"{v:.7g}" for v in c.outputs)
                + f",{c.fmu_fault:g},{c.handback:.4g}\n"
            )

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


def percentiles(values: array, qs: tuple[float, ...] = (50.0, 99.0)) -> list[float]:
    if not values:
        return [math.nan] * len(qs)
    s = sorted(values)
    return [s[min(len(s) - 1, math.ceil(q / 100.0 * len(s)) - 1)] for q in qs]


class Gateway:
    """Runs `controller` against the PLC behind `plc` until stopped; see the module doc."""

    def __init__(
        self, controller: Controller, plc: PlcClient, specs: list[OutputSpec], cfg: LoopConfig
    ) -> None:
        self.controller = controller
        self.plc = plc
        self.codec: Codec = plc.codec
        self.specs = specs
        self.cfg = cfg
        self.period = 1.0 / cfg.rate
        self._stop = False
        m = self.codec.map
        if cfg.lockstep and m.lockstep is None:
            raise ValueError(f"{m.path}: no [lockstep] registers (cycle, ack) for --lockstep")
        self._cycles_sent = 0  # lock-step: command blocks sent (the `cycle` register)
        self.swing = SwingWindow([r.name for r in m.inputs], cfg.window_s, self.period)
        self.reached = False  # a read succeeded at least once
        self._reached_cycles = 0  # cycles since then ...
        self._reached_safe = 0  # ... of which in the safe state
        self._next_status = cfg.status_s
        self._last_ack: int | None = None  # lock-step: the ack last read
        self._inputs = list(m.inputs)
        self._input_names = [r.name for r in self._inputs]
        # what the FMU reads; every map input is watched (bind_map: the FMU may use a subset)
        self._fed = [n for n in self._input_names if n in controller.fmu.inputs]
        self._output_names = [s.register.name for s in specs]
        # A law with a dynamic state is handed back without the gateway's ramp (LoopConfig).
        self.dynamic_law = dynamic_law(controller.fmu)
        handback = 0.0 if self.dynamic_law else cfg.handback_s
        self.watchdog = Watchdog(
            self._inputs, specs, m.plc_heartbeat.timeout_s, cfg.recover_cycles, handback
        )
        self._write_failed = False
        self._overrun = False  # the previous cycle overran: raise the bit in this one
        self._next_reconnect = 0.0
        self._next_fmu_retry = 0.0
        self._gw_beat = 0
        self._t = 0.0
        self.reconnects = 0
        self.fmu_resets = 0
        # A stateful FMU (one with local variables: MtapsPositioner's estimator and feedforward
        # states) that a fault keeps from stepping for more than cfg.state_reset_s holds a
        # state of the past; it is re-instantiated once (state x = 0, as its own fault
        # handling does) while the safe state holds, so it never resumes from that state.
        self._stateful = any(v.causality == "local" for v in controller.fmu.md.modelVariables)
        self._stepped = False  # stepped since its last (re-)instantiation
        self._last_step = 0  # the cycle it was last stepped in
        self._k = 0
        self.state_resets = 0
        self.first_fault: dict[str, float] = {}
        self._faulted = True  # the loop's fault state as of the last cycle (run resets it)
        self._last_bits = 0

    @property
    def clamped(self) -> int:
        return self.watchdog.clamped

    def stop(self) -> None:
        """Ask the loop to finish after the current cycle (safe from a signal handler)."""
        self._stop = True

    # ---- one cycle -----------------------------------------------------------------------

    def _connect_if_due(self, now: float) -> None:
        """Reconnect if disconnected, at most once per reconnect_s."""
        if self.plc.connected or now < self._next_reconnect:
            return
        self._next_reconnect = now + self.cfg.reconnect_s
        if self.plc.connect():
            self.reconnects += 1
            self.watchdog.new_connection()

    def _read(self) -> tuple[dict[str, float] | None, int]:
        """This cycle's inputs and PLC heartbeat, or (None, -1): any failure is a fault."""
        if not self.plc.connected:
            return None, -1
        try:
            return self.plc.read_inputs()
        except Exception:  # PlcError, or a bug: a fault, never the end of the gateway
            return None, -1

    def _cycle(self, k: int, now: float) -> tuple[int, int, list[float], list[float], float]:
        """Read, check, step, write. Returns (fault bits, heartbeat, inputs, commands, fmu
        fault output)."""
        self._connect_if_due(now)
        values, beat = self._read()
        t_read = time.monotonic()
        bits, commands, out = self._control(k, values, beat, t_read)
        self._write(bits, commands, t_read)
        return self._result(values, beat, bits, commands, out)

    def _control(
        self, k: int, values: dict[str, float] | None, beat: int, t_read: float
    ) -> tuple[int, list[float], dict[str, float] | None]:
        """The watchdog's check, the FMU step if all is healthy, the watchdog's decision:
        (fault bits, commands, the FMU's outputs or None). `t_read` is the watchdog's clock
        (monotonic; in lock-step the slot time)."""
        extra = B["write_failed"] if self._write_failed else 0
        overrun, self._overrun = self._overrun, False
        period = self.period
        self._t = k * period
        pre = self.watchdog.check(
            t_read, values, None if values is None else beat, self.controller.ok, extra
        )
        out = None
        self._k = k
        if pre == 0 and values is not None:
            self._stepped, self._last_step = True, k
            out = self.controller.step(k * period, period, {n: values[n] for n in self._fed})
            if out is None:
                self._next_fmu_retry = t_read + self.cfg.fmu_retry_s
        bits, commands = self.watchdog.decide(k * period, pre, out, overrun)
        return bits, commands, out

    def _result(
        self,
        values: dict[str, float] | None,
        beat: int,
        bits: int,
        commands: list[float],
        out: dict[str, float] | None,
    ) -> tuple[int, int, list[float], list[float], float]:
        """What a cycle returns for its log row: (fault bits, heartbeat, inputs in map order,
        commands, the FMU's fault output)."""
        fmu_fault = out.get("fault", math.nan) if out else math.nan
        inputs = (
            [values.get(n, math.nan) for n in self._input_names]
            if values
            else [math.nan] * len(self._input_names)
        )
        return bits, beat, inputs, commands, fmu_fault

    def _block(self, bits: int, commands: list[float]) -> list[int]:
        """The write block: commands, fault bits, the next gateway heartbeat and the
        lock-step `cycle` count (0 in real time)."""
        self._gw_beat = (self._gw_beat + 1) % 65536
        values = dict(zip(self._output_names, commands, strict=True))
        return self.codec.write_block(values, bits, self._gw_beat, self._cycles_sent)

    def _send(self, block: list[int]) -> bool:
        """One write request; False (and write_failed noted) if it failed in any way."""
        if not self.plc.connected:
            self._write_failed = True
            return False
        try:
            self.plc.write_raw(block)
        except Exception:  # PlcError, or a bug: the next cycle raises write_failed
            self._write_failed = True
            return False
        self._write_failed = False
        return True

    def _write(self, bits: int, commands: list[float], now: float | None = None) -> None:
        """Write the commands, fault bits and gateway heartbeat in one request. A connection
        lost in this cycle's read is re-opened first (when due), so a PLC that garbled or
        dropped the read still gets the safe state and the fault bits in the same cycle."""
        try:
            block = self._block(bits, commands)
        except Exception:  # a bug: the next cycle raises write_failed
            self._write_failed = True
            return
        if now is not None:
            self._connect_if_due(now)
        self._send(block)

    # ---- one lock-step cycle -------------------------------------------------------------

    def _lockstep_cycle(self, k: int) -> tuple[int, int, list[float], list[float], float] | None:
        """Wait for the rig's ack of step k, then check, step and write as `_cycle` does, on
        the slot time k / rate, with `cycle` = k + 1; the write is retried until it is
        through. None if a stop was requested while waiting."""
        got = self._await_ack(k)
        if got is None:
            return None
        values, beat = got
        bits, commands, out = self._control(k, values, beat, k * self.period)
        self._cycles_sent = k + 1
        block = self._block(bits, commands)
        sent = poll(
            lambda: self._retry_send(block),
            self.cfg.lockstep_timeout,
            lambda: f"cannot write cycle {k}'s commands to the PLC at {self._where()}",
            lambda: self._stop,
        )
        if sent is None:
            return None
        return self._result(values, beat, bits, commands, out)

    def _retry_send(self, block: list[int]) -> bool | None:
        """One attempt of a lock-step write (reconnecting when due): True, or None to retry."""
        self._connect_if_due(time.monotonic())
        return True if self._send(block) else None

    def _await_ack(self, k: int) -> tuple[dict[str, float], int] | None:
        """Poll the read block until the rig's ack is k (modulo the counter's range): the
        inputs and heartbeat of plant step k; None if a stop was requested first;
        LockstepTimeoutError after lockstep_timeout."""
        lockstep = self.codec.map.lockstep
        assert lockstep is not None
        want = k % lockstep.ack.modulus

        def attempt() -> tuple[dict[str, float], int] | None:
            self._connect_if_due(time.monotonic())
            if not self.plc.connected:
                return None
            try:
                values, beat, ack = self.plc.read_lockstep()
            except Exception:  # PlcError, or a bug: retried within the bound
                return None
            self._last_ack = ack
            return (values, beat) if ack == want else None

        def what() -> str:
            if self._last_ack is None:
                return f"no reply from a PLC at {self._where()}"
            return (
                f"the PLC at {self._where()} did not acknowledge cycle {k} (its ack register "
                f"reads {self._last_ack}; is it `mtaps rig-sim --lockstep`?)"
            )

        return poll(attempt, self.cfg.lockstep_timeout, what, lambda: self._stop)

    def _where(self) -> str:
        return f"{getattr(self.plc, 'host', '?')}:{getattr(self.plc, 'port', '?')}"

    def _maintain(self, now: float) -> None:
        """Slow work after the outputs are out: re-instantiate a failed FMU, or a stateful one
        a fault has kept from stepping for more than state_reset_s (once per gap)."""
        if not self.controller.ok and now >= self._next_fmu_retry:
            self._next_fmu_retry = now + self.cfg.fmu_retry_s
            if self.controller.reset(self._t):
                self.fmu_resets += 1
                self._stepped = False
        elif (
            self.controller.ok  # a failed FMU waits for its retry above, counted as such
            and self._stateful
            and self._stepped
            and (self._k - self._last_step) * self.period > self.cfg.state_reset_s
        ):
            self._stepped = False
            if self.controller.reset(self._t):
                self.state_resets += 1
            else:
                self._next_fmu_retry = now + self.cfg.fmu_retry_s

    # ---- the loop --------------------------------------------------------------------------

    def run(self) -> dict:
        """Cycle until stopped or `duration`; the summary. Overrun: a cycle that starts, or
        ends, more than one period after its own deadline (the PLC then went more than two
        periods without a fresh command) raises `overrun`: in its own write when it starts
        that late, else in the next cycle's. Each such cycle counts once in `overruns`;
        `deadline_misses` counts each cycle that ran past the next deadline once, whatever
        number of slots it made the loop skip (`skipped_slots`)."""
        cfg, period = self.cfg, self.period
        log = CycleLog(cfg.log, self._input_names, self._output_names, clock=not cfg.lockstep)
        n_slots = None if cfg.duration is None else max(1, round(cfg.duration * cfg.rate))
        self.plc.connect()
        self._next_reconnect = time.monotonic() + cfg.reconnect_s
        gc.collect()
        gc.freeze()
        self._faulted = True
        self._last_bits = 0
        k = 0
        start = time.monotonic() + period
        slot = self._lockstep_slot if cfg.lockstep else self._slot
        failure = None
        try:
            while not self._stop and (n_slots is None or k < n_slots):
                k = slot(k, start, log)
        except LockstepTimeoutError as exc:  # the rig stopped answering: the run ends, it says so
            failure = str(exc)
        finally:
            self._shut_down(log)
        return self._summary(log, k, failure)

    def _slot(self, k: int, start: float, log: CycleLog) -> int:
        """Slot k (deadline start + k x period): wait for it, run the cycle, note its faults,
        do the slow work, count it late, log it. The next slot to run."""
        period = self.period
        deadline = start + k * period
        self._wait_until(deadline)
        t0 = time.monotonic()
        started_late = t0 - deadline > period
        if started_late and not self._overrun:
            self._overrun = True  # woke up that late: this cycle's write says so
            log.overruns += 1
        bits, beat, inputs, commands, fmu_fault = self._cycle(k, t0)
        t1 = time.monotonic()
        self._note_faults(k, bits, log)
        self._maintain(t1)
        late, k_next = self._lateness(k, start, deadline, started_late, log)
        log.row(
            CycleRow(
                k=k,
                wall=t0,
                jitter=t0 - deadline,
                latency=t1 - t0,
                late=late,
                fault=bits,
                beat=beat,
                inputs=inputs,
                outputs=commands,
                fmu_fault=fmu_fault,
                period=period,
                handback=self.watchdog.weight,
            )
        )
        self._observe(k, bits, beat, inputs)
        return k_next

    def _lockstep_slot(self, k: int, start: float, log: CycleLog) -> int:
        """Lock-step cycle k (no deadline: the rig's ack): run it, note its faults, do the
        slow work on the slot time, log it. The next cycle (k itself if stopped meanwhile)."""
        t0 = time.monotonic()
        result = self._lockstep_cycle(k)
        if result is None:
            self._stop = True
            return k
        bits, beat, inputs, commands, fmu_fault = result
        t1 = time.monotonic()
        self._note_faults(k, bits, log)
        self._maintain(k * self.period)
        log.row(
            CycleRow(
                k=k,
                wall=t0,
                jitter=0.0,
                latency=t1 - t0,
                late=0,
                fault=bits,
                beat=beat,
                inputs=inputs,
                outputs=commands,
                fmu_fault=fmu_fault,
                period=self.period,
                handback=self.watchdog.weight,
            )
        )
        self._observe(k, bits, beat, inputs)
        return k + 1

    def _observe(self, k: int, bits: int, beat: int, inputs: list[float]) -> None:
        """How the run goes: the PLC's readings into the swing window (a cycle that read
        them), the share of the cycles since the PLC was first reached that were in the safe
        state, and a status line every status_s of slot time."""
        if beat >= 0:
            self.reached = True
            self.swing.add(dict(zip(self._input_names, inputs, strict=True)), k * self.period)
        if self.reached:
            self._reached_cycles += 1
            self._reached_safe += 1 if bits & ~WARNINGS else 0
        t = (k + 1) * self.period
        if self._next_status is not None and t >= self._next_status - 1e-9:
            self._next_status += self.cfg.status_s
            print(f"gateway: t = {t:.1f} s: {self.status_line()}", flush=True)

    def status_line(self) -> str:
        """The swing figures of the PLC's readings and the safe-state share so far."""
        figures = format_figures(self.swing.figures(), self.swing.covered_s)
        if not self._reached_cycles:
            return f"{figures}; the PLC was never reached"
        share = 100 * self._reached_safe / self._reached_cycles
        return f"{figures}; {share:.1f} % of the cycles since the PLC was reached in safe state"

    def _wait_until(self, deadline: float) -> None:
        """Sleep to spin_s before the deadline, then busy-wait to it."""
        spin = self.cfg.spin_s
        remaining = deadline - time.monotonic()
        if remaining > spin:
            time.sleep(remaining - spin)
        while time.monotonic() < deadline:
            pass

    def _note_faults(self, k: int, bits: int, log: CycleLog) -> None:
        """Count a fault cycle and a new episode, note each bit's first time, and print a
        status line when the faults change or clear (a warning bit is no fault cycle)."""
        period = self.period
        if bits & B["overrun"] and "overrun" not in self.first_fault:
            self.first_fault["overrun"] = k * period
        bits = bits & ~WARNINGS  # a warning is no fault cycle
        if bits:
            log.fault_cycles += 1
            for name, bit in FAULT_BITS.items():
                if bits & bit and name not in self.first_fault:
                    self.first_fault[name] = k * period
            if not self._faulted:
                log.episodes += 1
        if ((bits & ~B["recovering"]) and bits != self._last_bits) or (not bits and self._faulted):
            print(f"gateway: t = {k * period:.2f} s: {describe_fault(bits)}", flush=True)
        self._last_bits = bits
        self._faulted = bits != 0

    def _lateness(
        self, k: int, start: float, deadline: float, started_late: bool, log: CycleLog
    ) -> tuple[int, int]:
        """(late, next slot): a cycle that ended past the next deadline is a deadline miss
        (the slots it overran are skipped), and an overrun if it ended more than a period
        after that (unless its start counted already)."""
        period = self.period
        end = time.monotonic()
        nxt = deadline + period
        if not end > nxt:
            return 0, k + 1
        log.late += 1
        k_next = int((end - start) / period) + 1
        log.skipped += k_next - (k + 1)
        if end - nxt > period and not started_late:  # one stall, one count
            self._overrun = True
            log.overruns += 1
        return 1, k_next

    def _shut_down(self, log: CycleLog) -> None:
        """The last word to the PLC (safe state, stopped), then the log, the FMU and the
        connection closed."""
        gc.unfreeze()
        with contextlib.suppress(Exception):  # last word to the PLC: safe state, stopped
            self._write(B["stopped"], [s.safe for s in self.specs])
        log.close()
        self.controller.terminate()
        with contextlib.suppress(Exception):
            self.plc.close()

    def _summary(self, log: CycleLog, slots: int, failure: str | None = None) -> dict:
        """The run's figures (and `failure`: why a lock-step run ended early, or None),
        written beside the log as .summary.json."""
        cycles = len(log.latency)
        lat = percentiles(log.latency)
        jit = percentiles(log.jitter)
        summary = {
            "rate_hz": self.cfg.rate,
            "cycles": cycles,
            "slots": slots,
            "duration_s": slots * self.period,
            "latency_s": {"p50": lat[0], "p99": lat[1], "max": max(log.latency, default=math.nan)},
            "jitter_s": {"p50": jit[0], "p99": jit[1], "max": max(log.jitter, default=math.nan)},
            "deadline_misses": log.late,
            "skipped_slots": log.skipped,
            "miss_rate": log.late / slots if slots else math.nan,
            "overruns": log.overruns,
            "fault_cycles": log.fault_cycles,
            "fault_episodes": log.episodes,
            "first_fault_s": self.first_fault,
            "reconnects": self.reconnects,
            "late_replies_dropped": getattr(self.plc, "dropped_late", 0),
            "fmu_resets": self.fmu_resets,
            "state_resets": self.state_resets,
            "handback_s": self.watchdog.handback_s,
            "handbacks": self.watchdog.handbacks,
            "clamped_commands": self.clamped,
            "mode": "lockstep" if self.cfg.lockstep else "realtime",
            "failure": failure,
            "reached_plc": self.reached,
            "safe_share": (
                self._reached_safe / self._reached_cycles if self._reached_cycles else None
            ),
            "swing_window_s": self.swing.covered_s,
            "swing": self.swing.figures(),
        }
        if self.cfg.log is not None:
            Path(self.cfg.log).with_suffix(".summary.json").write_text(
                json.dumps(summary, indent=2) + "\n"
            )
        return summary


def run_verdict(summary: Mapping, where: str, max_safe_share: float) -> str | None:
    """None if the run went as a run should; else the one line saying why not: the PLC was
    never reached, or more than `max_safe_share` of the cycles since it was first reached
    were in the safe state (start-up before the PLC answers is not counted)."""
    if not summary.get("reached_plc"):
        return (
            f"never reached the PLC at {where}: {summary['fault_cycles']} cycles over "
            f"{summary['duration_s']:.1f} s all in the safe state"
        )
    share = summary.get("safe_share")
    if share is not None and share > max_safe_share:
        return (
            f"{100 * share:.1f} % of the cycles since the PLC was reached were in the safe "
            f"state (limit {100 * max_safe_share:g} %, --max-safe-share): "
            f"{summary['fault_episodes']} fault episode(s), {summary['deadline_misses']} "
            "deadline misses"
        )
    return None


def format_summary(s: dict) -> str:
    us = 1e6
    mode = " in lock-step" if s.get("mode") == "lockstep" else ""
    return (
        f"{s['cycles']} cycles at {s['rate_hz']:g} Hz{mode} over {s['duration_s']:.1f} s; "
        f"latency p50/p99/max {s['latency_s']['p50'] * us:.0f}/{s['latency_s']['p99'] * us:.0f}/"
        f"{s['latency_s']['max'] * us:.0f} us; start jitter p50/p99/max "
        f"{s['jitter_s']['p50'] * us:.0f}/{s['jitter_s']['p99'] * us:.0f}/"
        f"{s['jitter_s']['max'] * us:.0f} us; deadline misses {s['deadline_misses']} "
        f"({100 * s['miss_rate']:.3f} %, {s['skipped_slots']} slots skipped); "
        f"overruns > 1 period {s.get('overruns', 0)}; "
        f"fault cycles {s['fault_cycles']} in {s['fault_episodes']} episode(s); "
        f"reconnects {s['reconnects']}; late replies dropped {s.get('late_replies_dropped', 0)}; "
        f"FMU resets {s['fmu_resets']}; state resets {s.get('state_resets', 0)}; "
        f"hand-backs {s.get('handbacks', 0)}; clamped commands {s['clamped_commands']}"
    )
