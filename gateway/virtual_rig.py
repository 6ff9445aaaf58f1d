"""The virtual rig: the Exudyn rig model served as a Modbus TCP PLC (`mtaps rig-sim`).

Two processes, as notes.md advises: this one advances the plant (ShipMotion FMU for the rig
condition's motion + ExudynCrane in the rig configuration) in real time on absolute deadlines,
and a child process serves the register map over Modbus TCP. They share the registers through
one `multiprocessing.Array` under its lock; the server's request hook copies sensor registers
out of it on a read and command registers into it on a write.

Per plant step the rig reads the command registers, applies them to the winches, steps the
plant, writes the sensor registers (encoders, tilt sensor, load cells, hoist length, and the
crane-base IMU: the ShipMotion FMU's roll, pitch and their rates) and increments the PLC
heartbeat; every step is logged (time, the commands received and applied,
the gateway's fault register, angles, tensions).

No command: while no gateway has written the command block within `command_timeout` seconds
(none yet, or it stopped), the winches hold their pretensions F_s, as a rig's winch drives do
without a controller. A run with no gateway is therefore the "taglines at pretension,
controller off" baseline (`--no-taglines` detaches them instead, the paper's "without").

Fault injection (`Injection`) replaces a sensor register's value for a time window or
freezes the heartbeat, to exercise the gateway's watchdog.

Lock-step (`RigConfig.lockstep`, `mtaps rig-sim --lockstep`; the protocol is gateway.lockstep):
instead of its clock, plant step k waits for the gateway's `cycle` register to reach k + 1,
applies the command block that came with `cycle` == k (the pretensions before the first:
the Jacobi order of `mtaps run`), steps and serves the sensors with `ack` = k + 1. The log
then has no wall-clock column, so two lock-step runs of a case write the same bytes. The
rig ends when the gateway's `stopped` fault bit arrives instead of a new cycle, or with
LockstepTimeoutError when nothing arrives within `lockstep_timeout`.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import multiprocessing as mp
import os
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from gateway.codec import Codec
from gateway.lockstep import DEFAULT_TIMEOUT_S, poll
from gateway.regmap import UNITS, RegisterMap
from gateway.swing import DEFAULT_WINDOW_S, SwingWindow, format_figures
from gateway.watchdog import FAULT_BITS
from orchestrator.signals import ANGLES, HOIST_LENGTH, IMU, TAGLINES, TENSION_CMDS, TENSIONS

CONDITIONS = {1: "rig_condition_1", 2: "rig_condition_2"}
PAYLOADS = {"sbp": ("aspd", "sbp"), "regular": ("hook", "regular")}  # payload -> (suspension, kind)
LOG_SENSORS = (*ANGLES, HOIST_LENGTH)
MEAS = TENSIONS
#: the crane-base IMU (signals.IMU): ShipMotion outputs served as sensor registers
CMDS = TENSION_CMDS


@dataclass(frozen=True)
class Injection:
    """Replace `signal`'s register value (in the map's unit) during [start, start + duration)
    of plant time, or with signal 'heartbeat' and value 'freeze', stop the heartbeat."""

    signal: str
    value: float | None  # None: freeze (heartbeat)
    start: float
    duration: float

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


def parse_injection(text: str) -> Injection:
    """'SIGNAL=VALUE@START+DURATION', e.g. 'theta1=nan@5+1' or 'heartbeat=freeze@3+0.5'."""
    try:
        target, rest = text.split("=", 1)
        value_text, when = rest.split("@", 1)
        start_text, duration_text = when.split("+", 1)
        start, duration = float(start_text), float(duration_text)
    except ValueError:
        raise ValueError(f"--inject {text!r}: expected SIGNAL=VALUE@START+DURATION") from None
    if not (start >= 0 and duration > 0 and math.isfinite(start + duration)):
        raise ValueError(f"--inject {text!r}: START must be >= 0 and DURATION > 0")
    target = target.strip()
    if target == "heartbeat":
        if value_text.strip() != "freeze":
            raise ValueError(f"--inject {text!r}: the heartbeat can only be 'freeze'")
        return Injection("heartbeat", None, start, duration)
    try:
        value = float(value_text)
    except ValueError:
        raise ValueError(f"--inject {text!r}: VALUE {value_text!r} is not a number") from None
    return Injection(target, value, start, duration)


# ---- the plant -------------------------------------------------------------------------------


class RigPlant:
    """ShipMotion FMU + ExudynCrane (rig configuration), stepped by the master as in `mtaps
    run` (Jacobi: the crane sees the ship's motion at the step's start), with the winch
    commands set into the crane's inputs before each step by the rig loop."""

    def __init__(
        self,
        ship_fmu: Path,
        condition: int,
        payload: str,
        taglines: bool = True,
        step: float = 0.01,
    ) -> None:
        from exudyn_model.component import ExudynCrane
        from exudyn_model.configs import CONFIGS
        from orchestrator.fmu import FmuComponent
        from orchestrator.master import Connection, Master
        from orchestrator.system import SHIP_PRESETS, SHIP_TO_CRANE, default_controller_params

        suspension, kind = PAYLOADS[payload]
        self.params = CONFIGS["rig"](suspension, kind)
        bands = default_controller_params(self.params)
        self.pretension = [bands[f"F_s_{j}"] for j in TAGLINES]
        self.bands = [
            (bands[f"F_s_{j}"] - bands[f"delta_{j}"], bands[f"F_s_{j}"] + bands[f"delta_{j}"])
            for j in TAGLINES
        ]
        self.ship = FmuComponent(ship_fmu, "ship")
        self.crane = ExudynCrane(self.params, "crane")
        self.master = Master(
            [self.ship, self.crane], [Connection(s, t) for s, t in SHIP_TO_CRANE], step
        )
        setup = {"taglines": 1 if taglines else 0}
        setup.update({f"tension_0_{j}": self.pretension[j - 1] for j in TAGLINES})
        self.master.initialize({"ship": SHIP_PRESETS[CONDITIONS[condition]], "crane": setup})
        self._ship_out = self.ship.get_outputs()
        self.outputs = self._sensors()

    @property
    def t(self) -> float:
        return self.master.time

    def _sensors(self) -> dict[str, float]:
        """Everything the rig measures: the crane's sensors and the crane-base IMU."""
        return {**self.crane.get_outputs(), **{k: self._ship_out[k] for k in IMU}}

    @property
    def sensor_names(self) -> list[str]:
        return sorted(self.outputs)

    def step(self, commands: Sequence[float]) -> dict[str, float]:
        """One master step, t to t + h, with the winches following `commands` (N); the
        sensors at t + h (the IMU reads the ship's state at the same instant as the crane's
        sensors)."""
        for cmd, value in zip(CMDS, commands, strict=True):
            self.master.set_input(f"crane.{cmd}", value)
        self.master.step()
        self._ship_out = self.ship.get_outputs()
        self.outputs = self._sensors()
        return self.outputs

    @property
    def ship_motion(self) -> tuple[float, float]:
        return self._ship_out["roll"], self._ship_out["pitch"]

    def terminate(self) -> None:
        with contextlib.suppress(Exception):
            self.crane.terminate()
        with contextlib.suppress(Exception):
            self.ship.terminate()


# ---- the Modbus server process ---------------------------------------------------------------


def register_blocks(codec: Codec) -> list:
    """The pymodbus simulator blocks that serve a register map: its read block (read-only to
    clients) and its write block, zero at start, in address order (pymodbus wants them so)."""
    from pymodbus.simulator import DataType, SimData

    blocks = [
        SimData(
            address=codec.read_address,
            count=codec.read_count,
            values=0,
            datatype=DataType.REGISTERS,
            readonly=True,
        ),
        SimData(
            address=codec.write_address,
            count=codec.write_count,
            values=0,
            datatype=DataType.REGISTERS,
        ),
    ]
    return sorted(blocks, key=lambda b: b.address)


def serve_registers(
    regmap: RegisterMap,
    shared: object,
    writes: object,
    host: str,
    port: int,
    ready: object,
    failed: object,
    parent: int,
) -> None:
    """Child process: serve `shared` (a multiprocessing Array 'H') as the map's registers.

    Sensor registers (the read block) are read-only to clients; the write block is writable.
    `writes` (a shared counter) is incremented on every accepted write. The process exits when
    its parent disappears (so a killed rig-sim never leaves the port bound)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    codec = Codec(regmap)

    async def on_request(
        function_code: int,
        start_address: int,
        address: int,
        count: int,
        registers: list[int],
        values: list[int] | list[bool] | None,
    ) -> None:
        offset = address - start_address
        with shared.get_lock():
            if values is None:
                registers[offset : offset + count] = shared[address : address + count]
            else:
                shared[address : address + len(values)] = [int(v) for v in values]
                writes.value += 1

    async def main() -> None:
        from pymodbus.server import ModbusTcpServer
        from pymodbus.simulator import SimDevice

        device = SimDevice(id=regmap.device_id, simdata=register_blocks(codec), action=on_request)
        server = ModbusTcpServer(device, address=(host, port))
        try:
            await server.serve_forever(background=True)
        except OSError as exc:
            failed.value = exc.errno or 1
            ready.set()
            return
        ready.set()
        while os.getppid() == parent:
            await asyncio.sleep(0.2)
        await server.shutdown()

    import logging

    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
    asyncio.run(main())


# ---- the rig loop ------------------------------------------------------------------------------


@dataclass
class RigConfig:
    regmap: RegisterMap
    ship_fmu: Path
    host: str = "127.0.0.1"
    port: int = 5020
    condition: int = 1
    payload: str = "sbp"
    taglines: bool = True
    step: float = 0.01
    duration: float | None = None
    command_timeout: float = 0.1
    log: Path | None = None
    injections: tuple[Injection, ...] = ()
    lockstep: bool = False
    lockstep_timeout: float = DEFAULT_TIMEOUT_S
    window_s: float = DEFAULT_WINDOW_S  # swing figures over the last window_s ...
    status_s: float | None = None  # ... printed every status_s of plant time (None: at the end)


class VirtualRig:
    """The plant in real time behind a Modbus TCP server. `run()` blocks until `stop()`, a
    signal or `duration`; it returns a summary dict."""

    def __init__(self, cfg: RigConfig) -> None:
        self.cfg = cfg
        self.codec = Codec(cfg.regmap)
        self._stop = False
        m = cfg.regmap
        known = {r.name for r in m.inputs}
        for inj in cfg.injections:
            if inj.signal != "heartbeat" and inj.signal not in known:
                raise ValueError(
                    f"--inject {inj.signal}: not an input register of {m.path} "
                    f"({', '.join(sorted(known))}, or heartbeat)"
                )
        if cfg.lockstep and m.lockstep is None:
            raise ValueError(f"{m.path}: no [lockstep] registers (cycle, ack) for --lockstep")
        missing = [c for c in CMDS if c not in {r.name for r in m.outputs}]
        if missing:
            raise ValueError(f"{m.path}: no command register for {', '.join(missing)}")
        self.plant = RigPlant(cfg.ship_fmu, cfg.condition, cfg.payload, cfg.taglines, cfg.step)
        self.swing = SwingWindow(list(self.plant.outputs), cfg.window_s, cfg.step)
        self._next_status = cfg.status_s
        unknown = sorted(known - set(self.plant.outputs))
        if unknown:
            self.plant.terminate()
            raise ValueError(
                f"{m.path}: the rig has no sensor for input(s) {', '.join(unknown)} "
                f"(it measures {', '.join(self.plant.sensor_names)})"
            )

    def stop(self) -> None:
        self._stop = True

    def status_line(self) -> str:
        """The plant's swing figures over the last window."""
        return format_figures(self.swing.figures(), self.swing.covered_s)

    def _observe(self, t: float, out: dict[str, float]) -> None:
        """The plant's outputs at plant time t into the swing window; a status line every
        status_s."""
        self.swing.add(out, t)
        if self._next_status is not None and t >= self._next_status - 1e-9:
            self._next_status += self.cfg.status_s
            print(f"rig-sim: t = {t:.1f} s: {self.status_line()}", flush=True)

    def run(self, on_ready: Callable[[], None] | None = None) -> dict[str, object]:
        cfg, plant = self.cfg, self.plant
        size = max(
            self.codec.read_address + self.codec.read_count,
            self.codec.write_address + self.codec.write_count,
        )
        ctx = mp.get_context("spawn")
        shared = ctx.Array("H", size)
        writes = ctx.Value("Q", 0, lock=False)
        ready, failed = ctx.Event(), ctx.Value("i", 0, lock=False)
        self._write_sensors(shared, plant.outputs, 0, 0.0, 0)
        server = ctx.Process(
            target=serve_registers,
            args=(cfg.regmap, shared, writes, cfg.host, cfg.port, ready, failed, os.getpid()),
            daemon=True,
            name="rig-sim-modbus",
        )
        server.start()
        if not ready.wait(30.0) or failed.value:
            server.terminate()
            plant.terminate()
            raise OSError(
                f"cannot serve Modbus TCP on {cfg.host}:{cfg.port} (errno {failed.value})"
            )
        if on_ready is not None:
            on_ready()
        log = _RigLog(cfg.log, cfg.regmap, clock=not cfg.lockstep) if cfg.log else None
        loop = self._lockstep_loop if cfg.lockstep else self._loop
        try:
            return loop(plant, shared, writes, server, log)
        finally:
            server.terminate()
            server.join(5.0)
            plant.terminate()
            if log:
                log.close()

    def _loop(
        self, plant: RigPlant, shared: object, writes: object, server: object, log: _RigLog | None
    ) -> dict[str, object]:
        cfg, codec = self.cfg, self.codec
        h = cfg.step
        n_stop = None if cfg.duration is None else round(cfg.duration / h)
        heartbeat = 0
        last_writes, last_write_time = writes.value, -math.inf
        overruns = 0
        gateway_steps = 0
        k = 0
        start = time.monotonic()
        while not self._stop and (n_stop is None or k < n_stop) and server.is_alive():
            deadline = start + k * h
            now = time.monotonic()
            if deadline > now:
                time.sleep(deadline - now)
            elif now - deadline > h:
                overruns += 1
            t = k * h
            wall = time.monotonic()
            with shared.get_lock():
                block = shared[codec.write_address : codec.write_address + codec.write_count]
                n_writes = writes.value
            if n_writes != last_writes:
                last_writes, last_write_time = n_writes, wall
            received = [codec.decode(block, codec.map.output(c), codec.write_address) for c in CMDS]
            fault = int(codec.decode(block, codec.map.fault, codec.write_address))
            live = wall - last_write_time <= cfg.command_timeout
            if live and all(map(math.isfinite, received)):
                applied, source = received, 1
                gateway_steps += 1
            else:
                applied, source = list(plant.pretension), 0
            out = plant.step(applied)
            heartbeat = self._next_heartbeat(heartbeat, t + h)
            self._write_sensors(shared, out, heartbeat, t + h, 0)
            if log:
                log.row(t, wall, source, received, applied, fault, out, plant.ship_motion)
            self._observe(t + h, out)
            k += 1
        return {
            "steps": k,
            "plant_time_s": k * h,
            "overruns": overruns,
            "gateway_steps": gateway_steps,
            "swing": self.swing.figures(),
        }

    def _lockstep_loop(
        self, plant: RigPlant, shared: object, writes: object, server: object, log: _RigLog | None
    ) -> dict[str, object]:
        """Plant step k when the gateway's cycle k + 1 has come, with the command of its
        cycle k (see the module doc); sensors and `ack` = k + 1 served together."""
        cfg = self.cfg
        h = cfg.step
        n_stop = None if cfg.duration is None else round(cfg.duration / h)
        heartbeat, gateway_steps, k = 0, 0, 0
        held: list[int] | None = None  # the command block the next step applies
        ended = "duration"
        while n_stop is None or k < n_stop:
            block = self._await_cycle(shared, server, k)
            if block is None:
                ended = self._why_ended(server)
                break
            t = k * h
            received, fault, applied, source = self._command(held, plant)
            gateway_steps += source
            out = plant.step(applied)
            heartbeat = self._next_heartbeat(heartbeat, t + h)
            self._write_sensors(shared, out, heartbeat, t + h, k + 1)
            if log:
                log.row(t, 0.0, source, received, applied, fault, out, plant.ship_motion)
            self._observe(t + h, out)
            held = block
            k += 1
        return {
            "steps": k,
            "plant_time_s": k * h,
            "overruns": 0,
            "gateway_steps": gateway_steps,
            "ended": ended,
            "swing": self.swing.figures(),
        }

    def _why_ended(self, server: object) -> str:
        """Why a lock-step wait was left without a command block."""
        if self._stop:
            return "stopped"
        if not server.is_alive():
            return "the Modbus server process ended"
        return "the gateway stopped"

    def _await_cycle(self, shared: object, server: object, k: int) -> list[int] | None:
        """The write block once the gateway's `cycle` register reads k + 1 (modulo its
        range); None if the gateway stopped (its `stopped` bit with no new cycle) or a stop
        was requested; LockstepTimeoutError after lockstep_timeout."""
        codec = self.codec
        lockstep = codec.map.lockstep
        assert lockstep is not None
        base, n = codec.write_address, codec.write_count
        want = (k + 1) % lockstep.cycle.modulus
        stopped = False

        def attempt() -> list[int] | None:
            nonlocal stopped
            with shared.get_lock():
                block = list(shared[base : base + n])
            if int(codec.decode(block, lockstep.cycle, base)) == want:
                return block
            stopped = bool(int(codec.decode(block, codec.map.fault, base)) & FAULT_BITS["stopped"])
            return None

        def what() -> str:
            return f"no command block with cycle {k + 1} from the gateway for plant step {k}"

        def give_up() -> bool:
            return self._stop or stopped or not server.is_alive()

        return poll(attempt, self.cfg.lockstep_timeout, what, give_up)

    def _command(
        self, block: list[int] | None, plant: RigPlant
    ) -> tuple[list[float], int, list[float], int]:
        """(received, fault register, applied, source) of a lock-step plant step from the
        command block it applies (None before the first: the pretensions, source 0); a
        non-finite command also gives the pretensions."""
        codec = self.codec
        if block is None:
            return list(plant.pretension), 0, list(plant.pretension), 0
        base = codec.write_address
        received = [codec.decode(block, codec.map.output(c), base) for c in CMDS]
        fault = int(codec.decode(block, codec.map.fault, base))
        if all(map(math.isfinite, received)):
            return received, fault, received, 1
        return received, fault, list(plant.pretension), 0

    def _next_heartbeat(self, heartbeat: int, t: float) -> int:
        """The PLC heartbeat after the step ending at plant time t (held while frozen)."""
        if any(i.signal == "heartbeat" and i.active(t) for i in self.cfg.injections):
            return heartbeat
        return (heartbeat + 1) % 65536

    def _write_sensors(
        self, shared: object, out: dict[str, float], heartbeat: int, t: float, ack: int
    ) -> None:
        """The read block (sensors at plant time t, injections applied, the heartbeat and the
        lock-step `ack`) into the shared registers in one go."""
        codec = self.codec
        base, n = codec.read_address, codec.read_count
        regs = [0] * n
        for reg in codec.map.inputs:
            value = out[reg.name]
            for inj in self.cfg.injections:
                if inj.signal == reg.name and inj.active(t):
                    value = inj.value * UNITS[reg.unit][1]  # register unit -> SI (no scale)
            codec.encode_into(regs, reg, base, value)
        codec.encode_into(regs, codec.map.plc_heartbeat, base, float(heartbeat))
        if codec.map.lockstep is not None:
            codec.encode_into(regs, codec.map.lockstep.ack, base, float(ack))
        with shared.get_lock():
            shared[base : base + n] = regs


class _RigLog:
    """Every plant step: time, commands received and applied, fault register, sensors."""

    def __init__(self, path: Path, regmap: RegisterMap, clock: bool = True) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(path, "w", buffering=1 << 16)
        self.clock = clock  # False (lock-step): no wall column, the log is the case's alone
        cols = ["t", "wall", "source"] if clock else ["t", "source"]
        cols += [f"received_{j}" for j in TAGLINES] + [f"applied_{j}" for j in TAGLINES]
        cols += ["fault_register", *LOG_SENSORS, *MEAS, "roll", "pitch"]
        self._f.write(",".join(cols) + "\n")

    def row(
        self,
        t: float,
        wall: float,
        source: int,
        received: Sequence[float],
        applied: Sequence[float],
        fault: int,
        out: dict[str, float],
        ship: tuple[float, float],
    ) -> None:
        values = [*received, *applied]
        sensors = [out[s] for s in LOG_SENSORS] + [out[m] for m in MEAS]
        wall_col = f"{wall:.6f}," if self.clock else ""
        self._f.write(
            f"{t:.3f},{wall_col}{source},"
            + ",".join(f"{v:.6g}" for v in values)
            + f",{fault},"
            + ",".join(f"{v:.8g}" for v in sensors)
            + f",{ship[0]:.8g},{ship[1]:.8g}\n"
        )

    def close(self) -> None:
        self._f.close()
