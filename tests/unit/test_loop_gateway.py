"""The gateway loop (gateway.loop.Gateway) in this process, cycle by cycle, against a real
Modbus TCP server on loopback and the real controller FMU.

The PLC is pymodbus' server serving the paper rig's register map (as `mtaps rig-sim` serves
it) in a thread, with fixed sensor values, a heartbeat that moves on every read, and reads or
writes refused (Modbus exception replies) or the connection dropped when a test says so. The
client, codec, watchdog and FMU are the gateway's own. The loop's clock is a fake one
(`FakeClock`, in place of gateway.loop's `time`): sleeping moves it exactly, and a test makes a
cycle slow, or a wake-up late, by moving it; so deadline misses, skipped slots, overruns and
heartbeat timeouts are exact, whatever the load of the machine. The rate is 128 Hz, so every
time is a binary fraction and sums of periods are exact.
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import threading
from pathlib import Path
from types import SimpleNamespace

import pytest

import gateway.loop as loop
from gateway.codec import Codec
from gateway.loop import (
    FAULT_BITS,
    Controller,
    CycleLog,
    CycleRow,
    Gateway,
    LoopConfig,
    bind_map,
    dynamic_law,
    format_summary,
    percentiles,
)
from gateway.modbus import PlcClient
from gateway.regmap import DEFAULT_MAP, load_map

B = FAULT_BITS
RATE = 128.0
P = 1.0 / RATE
CMDS = [f"tension_cmd_{j}" for j in range(1, 5)]
F_S = [30.0, 25.0, 25.0, 30.0]
DELTA = [15.0, 12.0, 12.0, 15.0]
SENSORS = {  # SI, inside the map's ranges; the tension law acts on theta1 and psi1
    "theta1": 0.002,
    "psi1": -0.001,
    "theta1_dot": 0.004,
    "psi1_dot": 0.002,
    "theta2": 0.0,
    "psi2": 0.0,
    "theta2_dot": 0.0,
    "psi2_dot": 0.0,
    "tension_meas_1": 30.0,
    "tension_meas_2": 25.0,
    "tension_meas_3": 25.0,
    "tension_meas_4": 30.0,
    "hoist_length": 1.2,
    "roll": 0.01,
    "pitch": -0.01,
    "roll_dot": 0.0,
    "pitch_dot": 0.0,
}


class FakeClock:
    """gateway.loop's `time`: monotonic() reads `now`, sleep() moves it (plus a one-off
    `oversleep`, a late wake-up)."""

    def __init__(self) -> None:
        self.now = 1024.0
        self.oversleep = 0.0

    def monotonic(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.now += dt + self.oversleep
        self.oversleep = 0.0


class LoopbackPlc:
    """The PLC: pymodbus' Modbus TCP server on a free loopback port, in a thread, serving the
    map's read block (sensors + heartbeat) and recording every write, decoded."""

    def __init__(self, regmap, sensors: dict[str, float]) -> None:
        from gateway.virtual_rig import register_blocks

        self.map = regmap
        self.codec = Codec(regmap)
        self.sensors = dict(sensors)
        self.beat = 0
        self.reads = 0
        self.frozen: set[int] = set()  # read numbers (1-based) whose heartbeat does not move
        self.refuse_reads: set[int] = set()
        self.refuse_writes: set[int] = set()  # write numbers (1-based)
        self.drop_at_read: set[int] = set()  # close the connection instead of answering
        self.writes: list[dict] = []
        self.on_write = None  # called with the write number, before the reply
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self._blocks = register_blocks(self.codec)
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()
        assert self._ready.wait(10.0), "the Modbus server did not start"

    def _serve(self) -> None:
        import logging

        from pymodbus.server import ModbusTcpServer
        from pymodbus.simulator import SimDevice

        logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
        asyncio.set_event_loop(self._loop)
        device = SimDevice(id=self.map.device_id, simdata=self._blocks, action=self._action)

        async def start() -> None:
            self.server = ModbusTcpServer(device, address=("127.0.0.1", self.port))
            await self.server.serve_forever(background=True)
            self._ready.set()

        self._loop.run_until_complete(start())
        self._loop.run_forever()

    def close(self) -> None:
        async def stop() -> None:
            await self.server.shutdown()

        asyncio.run_coroutine_threadsafe(stop(), self._loop).result(10.0)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10.0)

    async def _action(self, fc, start_address, address, count, registers, values):
        from pymodbus.constants import ExcCodes

        c = self.codec
        if values is None:
            self.reads += 1
            n = self.reads
            if n in self.drop_at_read:  # and restart its heartbeat counter
                for conn in list(self.server.active_connections.values()):
                    conn.close()
                self.beat = 1000
                return None
            if n in self.refuse_reads:
                return ExcCodes.DEVICE_FAILURE
            if n not in self.frozen:
                self.beat = (self.beat + 1) % 65536
            regs = [0] * c.read_count
            for reg in self.map.inputs:
                c.encode_into(regs, reg, c.read_address, self.sensors[reg.name])
            c.encode_into(regs, self.map.plc_heartbeat, c.read_address, float(self.beat))
            off = c.read_address - start_address
            registers[off : off + c.read_count] = regs
            return None
        n = len(self.writes) + 1
        if n in self.refuse_writes:
            self.writes.append(None)
            return ExcCodes.DEVICE_FAILURE
        block = [int(v) for v in values]
        base = c.write_address
        self.writes.append(
            {
                "cmds": [c.decode(block, self.map.output(name), base) for name in CMDS],
                "fault": int(c.decode(block, self.map.fault, base)),
                "beat": int(c.decode(block, self.map.gateway_heartbeat, base)),
            }
        )
        if self.on_write is not None:
            self.on_write(n)
        return None


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeClock:
    fake = FakeClock()
    monkeypatch.setattr(loop, "time", fake)
    return fake


@pytest.fixture
def plc():
    server = LoopbackPlc(load_map(DEFAULT_MAP), SENSORS)
    yield server
    server.close()


def make_gateway(
    fmu: Path, server: LoopbackPlc, regmap=None, tmp: Path | None = None, **cfg
) -> Gateway:
    """The gateway as `mtaps gateway` builds it (bind_map, Controller.start(0), PlcClient)."""
    regmap = regmap or server.map
    ctrl = Controller(fmu)
    specs, problems, _ = bind_map(
        regmap,
        {n: p.unit for n, p in ctrl.fmu.inputs.items()},
        {n: p.unit for n, p in ctrl.fmu.outputs.items()},
        ctrl.fmu.parameters,
    )
    assert not problems
    ctrl.start(0.0)
    client = PlcClient(regmap, "127.0.0.1", server.port, timeout=2.0)
    settings = {"rate": RATE, "spin_s": 0.0, "handback_s": 0.0, "log": None}
    settings.update(cfg)
    if tmp is not None and "log" not in cfg:
        settings["log"] = tmp / "gw.csv"
    return Gateway(ctrl, client, specs, LoopConfig(**settings))


def reference_commands(fmu: Path, n: int) -> list[list[float]]:
    """What the FMU itself commands in its first n steps at the fixed sensors (k * P)."""
    ctrl = Controller(fmu)
    try:
        ctrl.start(0.0)
        fed = {k: v for k, v in SENSORS.items() if k in ctrl.fmu.inputs}
        rows = []
        for k in range(n):
            out = ctrl.step(k * P, P, fed)
            rows.append([out[c] for c in CMDS])
        return rows
    finally:
        ctrl.terminate()


def run(gw: Gateway, slots: int) -> dict:
    gw.cfg.duration = slots / RATE
    return gw.run()


# ---- a healthy run -----------------------------------------------------------------------------


def test_healthy_run_writes_what_the_fmu_commands(controller_fmu, plc, clock, tmp_path):
    """20 slots: the first read sees the heartbeat for the first time (stale: safe state),
    3 recovering cycles, then the FMU's commands (no hand-back ramp configured); every write
    carries the gateway heartbeat 1, 2, ...; the last write (after the loop) is the safe state
    with `stopped`. Log, summary file and summary agree."""
    gw = make_gateway(controller_fmu, plc, tmp=tmp_path)
    summary = run(gw, 20)
    writes = plc.writes
    assert len(writes) == 21
    assert [w["beat"] for w in writes] == list(range(1, 22))
    assert [w["fault"] for w in writes] == (
        [B["heartbeat_stale"]] + [B["recovering"]] * 3 + [0] * 16 + [B["stopped"]]
    )
    assert all(w["cmds"] == pytest.approx(F_S) for w in writes[:4] + writes[-1:])
    # the FMU steps from the second cycle on (k = 1, 2, ...): the commands of its steps 4..19
    ref = reference_commands(controller_fmu, 20)
    ctrl = Controller(controller_fmu)
    ctrl.start(0.0)
    fed = {k: v for k, v in SENSORS.items() if k in ctrl.fmu.inputs}
    expect = [None] + [[ctrl.step(k * P, P, fed)[c] for c in CMDS] for k in range(1, 20)]
    ctrl.terminate()
    for k in range(4, 20):
        assert writes[k]["cmds"] == pytest.approx(expect[k], abs=1e-4), k
    assert any(abs(a - b) > 1.0 for a, b in zip(expect[19], F_S, strict=True))
    assert ref[4:] == expect[4:]  # memoryless: the same whichever step it starts at
    assert summary["cycles"] == summary["slots"] == 20
    assert summary["duration_s"] == 20 * P
    assert summary["rate_hz"] == RATE
    assert (summary["deadline_misses"], summary["skipped_slots"], summary["overruns"]) == (0, 0, 0)
    assert summary["miss_rate"] == 0.0
    assert summary["fault_cycles"] == 4 and summary["fault_episodes"] == 0
    assert summary["first_fault_s"] == {"heartbeat_stale": 0.0, "recovering": P}
    assert summary["latency_s"] == {"p50": 0.0, "p99": 0.0, "max": 0.0}
    assert summary["jitter_s"] == {"p50": 0.0, "p99": 0.0, "max": 0.0}
    assert (summary["reconnects"], summary["fmu_resets"], summary["state_resets"]) == (0, 0, 0)
    assert summary["late_replies_dropped"] == 0
    assert summary["handback_s"] == 0.0 and summary["handbacks"] == 0
    assert summary["clamped_commands"] == 0
    assert json.loads((tmp_path / "gw.summary.json").read_text()) == summary
    lines = (tmp_path / "gw.csv").read_text().splitlines()
    header = lines[0].split(",")
    inputs = [r.name for r in plc.map.inputs]
    assert header == [
        "k", "t", "wall", "jitter_s", "latency_s", "late", "fault", "plc_heartbeat",
        *inputs, *CMDS, "fmu_fault", "handback",
    ]  # fmt: skip
    assert len(lines) == 21
    rows = [dict(zip(header, line.split(","), strict=True)) for line in lines[1:]]
    assert [int(r["k"]) for r in rows] == list(range(20))
    assert [float(r["t"]) for r in rows] == pytest.approx([k * P for k in range(20)], abs=1e-6)
    assert [int(r["fault"]) for r in rows] == [w["fault"] for w in writes[:20]]
    assert [int(r["plc_heartbeat"]) for r in rows] == list(range(1, 21))
    assert float(rows[10]["theta1"]) == pytest.approx(SENSORS["theta1"], rel=1e-6)
    assert float(rows[10]["tension_cmd_1"]) == pytest.approx(expect[10][0], rel=1e-6)
    assert rows[0]["fmu_fault"] == "nan" and float(rows[10]["fmu_fault"]) == 0.0
    assert float(rows[1]["handback"]) == 0.0 and float(rows[10]["handback"]) == 1.0
    assert float(rows[3]["wall"]) == pytest.approx(1024.0 + 4 * P)


def test_no_log_no_files(controller_fmu, plc, clock, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    gw = make_gateway(controller_fmu, plc)
    summary = run(gw, 3)
    assert summary["cycles"] == 3 and list(tmp_path.iterdir()) == []


# ---- timing ---------------------------------------------------------------------------------


def test_a_slow_cycle_is_a_deadline_miss_its_overrun_raised_in_the_next_write(
    controller_fmu, plc, clock
):
    """Cycle 5 takes 2.5 periods: it misses its deadline, slots 6 and 7 are skipped (never
    run back to back), and as it ended more than a period after the next deadline the next
    cycle (slot 8) writes the warning bit `overrun` with healthy commands. Cycle 10 takes 1.5
    periods: a miss, one slot skipped, no overrun."""
    slow = {6: 2.5 * P, 11: 1.5 * P}  # write number -> time the cycle took

    def on_write(n: int) -> None:
        clock.now += slow.get(n, 0.0)

    plc.on_write = on_write
    gw = make_gateway(controller_fmu, plc)
    summary = run(gw, 20)
    faults = [w["fault"] for w in plc.writes]
    assert faults[6] == B["overrun"]  # slot 8: commands as healthy, the bit beside them
    assert faults[:6] == [B["heartbeat_stale"]] + [B["recovering"]] * 3 + [0, 0]
    assert faults[7:-1] == [0] * (len(faults) - 8)
    assert summary["deadline_misses"] == 2
    assert summary["skipped_slots"] == 3
    assert summary["overruns"] == 1
    assert summary["slots"] == 20 and summary["cycles"] == 17
    assert summary["miss_rate"] == 2 / 20
    assert summary["first_fault_s"]["overrun"] == 8 * P
    assert summary["fault_cycles"] == 4  # a warning is no fault cycle
    assert summary["latency_s"]["max"] == 2.5 * P
    assert summary["latency_s"]["p50"] == 0.0


def test_a_late_wake_up_raises_overrun_in_its_own_write(controller_fmu, plc, clock):
    """The loop wakes up 1.5 periods after cycle 9's deadline: that cycle writes `overrun`
    itself (counted once), and it is a deadline miss (the start already passed the next
    deadline), its start jitter 1.5 periods."""
    gw = make_gateway(controller_fmu, plc)

    def on_write(n: int) -> None:
        if n == 9:
            clock.oversleep = 1.5 * P

    plc.on_write = on_write
    summary = run(gw, 16)
    faults = [w["fault"] for w in plc.writes]
    assert faults[9] == B["overrun"] and faults[8] == 0 and faults[10] == 0
    assert summary["overruns"] == 1
    assert summary["deadline_misses"] == 1 and summary["skipped_slots"] == 1
    assert summary["jitter_s"]["max"] == 1.5 * P
    assert summary["first_fault_s"] == {"heartbeat_stale": 0.0, "recovering": P, "overrun": 9 * P}


# ---- faults ------------------------------------------------------------------------------------


def test_a_refused_read_writes_the_safe_state_in_the_same_cycle(controller_fmu, plc, clock):
    """Reads 8 and 9 refused: those cycles write the safe pretensions with read_failed (the
    write goes out although the read failed), then 3 recovering cycles, then the law again."""
    plc.refuse_reads = {8, 9}
    gw = make_gateway(controller_fmu, plc)
    summary = run(gw, 16)
    faults = [w["fault"] for w in plc.writes]
    assert faults[7:13] == [B["read_failed"]] * 2 + [B["recovering"]] * 3 + [0]
    assert all(w["cmds"] == pytest.approx(F_S) for w in plc.writes[7:12])
    assert summary["fault_episodes"] == 1
    assert summary["fault_cycles"] == 4 + 5
    assert summary["first_fault_s"]["read_failed"] == 7 * P
    assert summary["reconnects"] == 0


def test_a_refused_write_is_raised_in_the_next_one(controller_fmu, plc, clock):
    plc.refuse_writes = {7}
    gw = make_gateway(controller_fmu, plc)
    run(gw, 14)
    faults = [w and w["fault"] for w in plc.writes]
    assert faults[6] is None
    assert faults[7] == B["write_failed"] and plc.writes[7]["cmds"] == pytest.approx(F_S)
    assert faults[8:11] == [B["recovering"]] * 3 and faults[11] == 0


def test_a_frozen_heartbeat_is_stale_after_its_timeout(controller_fmu, plc, clock):
    """The map's timeout is 50 ms = 6.4 periods: reads 8.. freeze the heartbeat (its last
    move at read 7, cycle 6); cycle 12 is 6 periods (46.9 ms) later, still fresh, cycle 13
    is 7 periods (54.7 ms) later: stale, and the safe state."""
    plc.frozen = set(range(8, 30))
    gw = make_gateway(controller_fmu, plc)
    summary = run(gw, 18)
    faults = [w["fault"] for w in plc.writes]
    assert faults[6:13] == [0] * 7
    assert faults[13:18] == [B["heartbeat_stale"]] * 5
    assert summary["first_fault_s"]["heartbeat_stale"] == 0.0  # the start's
    assert summary["fault_episodes"] == 1


def test_a_dropped_connection_is_reopened_and_the_heartbeat_must_move_again(
    controller_fmu, plc, clock
):
    """The PLC closes the connection at read 8 (cycle 7) and comes back with its heartbeat
    counter restarted at 1000, frozen from then on: cycle 7 has read_failed, its write goes out
    on the connection re-opened in the same cycle (a reconnect is due), and the new
    connection's first value is no move: stale 7 periods (> 50 ms) after the last move on the
    old one (cycle 6), at cycle 13."""
    plc.drop_at_read = {8}
    plc.frozen = set(range(9, 40))
    gw = make_gateway(controller_fmu, plc)
    summary = run(gw, 16)
    assert summary["reconnects"] == 1
    faults = [w["fault"] for w in plc.writes]
    assert faults[7] == B["read_failed"] and plc.writes[7]["cmds"] == pytest.approx(F_S)
    assert faults[8:13] == [B["recovering"]] * 3 + [0, 0]
    assert faults[13:16] == [B["heartbeat_stale"]] * 3
    assert summary["fault_episodes"] == 2


def test_an_fmu_that_fails_is_re_instantiated_after_fmu_retry_s(controller_fmu, plc, clock):
    """The FMU instance is terminated under the gateway at write 8: its next step fails
    (fmu_error, safe state), it is re-instantiated from the same archive fmu_retry_s later
    (8 periods), recovers and commands again."""
    gw = make_gateway(controller_fmu, plc, fmu_retry_s=8 * P)

    def on_write(n: int) -> None:
        if n == 8:
            gw.controller.fmu.terminate()

    plc.on_write = on_write
    summary = run(gw, 30)
    faults = [w["fault"] for w in plc.writes]
    first = faults.index(B["fmu_error"])
    assert first == 8
    n_err = faults.count(B["fmu_error"])
    assert 8 <= n_err <= 9
    assert faults[first + n_err : first + n_err + 4] == [B["recovering"]] * 3 + [0]
    assert summary["fmu_resets"] == 1 and summary["state_resets"] == 0
    assert summary["first_fault_s"]["fmu_error"] == 8 * P
    assert gw.controller.ok


def test_a_stateful_fmu_kept_from_stepping_is_reset_once(controller_fmu, plc, clock):
    """MtapsController has local variables (its transfer ramp): a fault that keeps it from
    stepping for more than state_reset_s (4 periods here) re-instantiates it once, while a
    fault of 2 cycles does not."""
    plc.refuse_reads = {8, 9} | set(range(14, 24))
    gw = make_gateway(controller_fmu, plc, state_reset_s=4 * P)
    assert gw._stateful
    summary = run(gw, 30)
    assert summary["state_resets"] == 1 and summary["fmu_resets"] == 0
    assert summary["fault_episodes"] == 2


def test_the_gateway_clamps_to_the_maps_band_when_narrower(controller_fmu, plc, clock, tmp_path):
    """A map whose command limits are narrower than the FMU's band (tagline 4: [29.99,
    30.01] N in the map, [15, 45] N in the FMU): the FMU's commands are written clamped to the
    map's [min, max], each clamped command counted; the other taglines pass as commanded."""
    text = DEFAULT_MAP.read_text()
    head, sep, tail = text.partition("[outputs.tension_cmd_4]")
    tail = tail.replace("min = 0.0", "min = 29.99", 1).replace("max = 60.0", "max = 30.01", 1)
    narrow = tmp_path / "narrow.toml"
    narrow.write_text(head + sep + tail)
    regmap = load_map(narrow)
    assert regmap.output("tension_cmd_4").max == pytest.approx(30.01)
    gw = make_gateway(controller_fmu, plc, regmap=regmap)
    summary = run(gw, 20)
    ctrl = Controller(controller_fmu)
    ctrl.start(0.0)
    fed = {k: v for k, v in SENSORS.items() if k in ctrl.fmu.inputs}
    own = [ctrl.step(k * P, P, fed) for k in range(20)]
    ctrl.terminate()
    for k in range(4, 20):
        assert plc.writes[k]["cmds"][:3] == pytest.approx([own[k][c] for c in CMDS[:3]], abs=1e-4)
    own = [o["tension_cmd_4"] for o in own]
    written = [w["cmds"][3] for w in plc.writes]
    outside = [k for k in range(4, 20) if not 29.99 <= own[k] <= 30.01]
    assert outside, own
    for k in range(4, 20):
        assert written[k] == pytest.approx(min(30.01, max(29.99, own[k])), abs=1e-5), k
    assert summary["clamped_commands"] == len(outside)


# ---- the map against the FMU -----------------------------------------------------------------


def _map(tmp: Path, edit) -> object:
    path = tmp / "map.toml"
    path.write_text(edit(DEFAULT_MAP.read_text()))
    return load_map(path)


def _fmu_io(fmu: Path):
    ctrl = Controller(fmu)
    try:
        return (
            {n: p.unit for n, p in ctrl.fmu.inputs.items()},
            {n: p.unit for n, p in ctrl.fmu.outputs.items()},
            dict(ctrl.fmu.parameters),
        )
    finally:
        ctrl.terminate()


def test_bind_map_bands_and_safe_values(controller_fmu):
    regmap = load_map(DEFAULT_MAP)
    ins, outs, params = _fmu_io(controller_fmu)
    specs, problems, warnings = bind_map(regmap, ins, outs, params)
    assert problems == [] and warnings == []
    assert [s.register.name for s in specs] == CMDS
    assert [(s.lo, s.hi, s.safe) for s in specs] == [
        (f - d, f + d, f) for f, d in zip(F_S, DELTA, strict=True)
    ]
    # a positioner's operating point u0, clamped into the band, is its safe command
    params = {**params, "u0[1]": 50.0, "u0[2]": 20.0}
    specs, problems, _ = bind_map(regmap, ins, outs, params)
    assert [s.safe for s in specs] == [45.0, 20.0, 25.0, 30.0] and problems == []


def test_bind_map_lists_every_problem_by_file_and_key(controller_fmu, tmp_path):
    ins, outs, params = _fmu_io(controller_fmu)
    where = str(tmp_path / "map.toml")

    def edit(text: str) -> str:
        text = text.replace(
            '[inputs.theta1]\nregister = 2\ntype = "float32"\nscale = 1.0\nunit = "deg"',
            '[inputs.theta1]\nregister = 2\ntype = "float32"\nscale = 1.0\nunit = "m"',
        )
        return text + '\n[inputs.wind]\nregister = 40\ntype = "float32"\nunit = "m"\n'

    regmap = _map(tmp_path, edit)
    ins2 = {**ins, "extra_in": "1"}
    outs2 = {**outs, "tension_cmd_5": "N"}
    outs2["tension_cmd_2"] = "kN"
    del outs2["tension_cmd_3"]
    specs, problems, warnings = bind_map(regmap, ins2, outs2, params)
    assert warnings == [
        f"register 'wind' ({where}: inputs.wind) is watched but not passed: the FMU has no such "
        "input"
    ]
    assert problems == [
        f"{where}: inputs.theta1.unit: 'm' is m, the FMU's input is in rad",
        f"{where}: inputs: no register for the FMU's input 'extra_in' (it would run on its "
        "start value, not a measurement)",
        f"{where}: outputs: no register for the FMU's tension_cmd_5 (a winch without command)",
        f"{where}: outputs.tension_cmd_2.unit: 'N' is N, the FMU's output is in kN",
        f"{where}: outputs.tension_cmd_3: the FMU has no output 'tension_cmd_3'",
    ]
    assert [s.register.name for s in specs] == ["tension_cmd_1", "tension_cmd_2", "tension_cmd_4"]


def test_bind_map_band_problems(controller_fmu):
    regmap = load_map(DEFAULT_MAP)
    where = str(DEFAULT_MAP)
    ins, outs, params = _fmu_io(controller_fmu)
    no_band = {k: v for k, v in params.items() if k not in ("F_s_2", "delta_3")}
    no_band["F_s_1"] = 100.0  # band [85, 115] against the map's [15, 45]: no overlap
    _, problems, _ = bind_map(regmap, ins, outs, no_band)
    assert problems == [
        f"{where}: outputs.tension_cmd_1: the map's [min, max] and the FMU's band "
        "[F_s - delta, F_s + delta] do not overlap",
        f"{where}: outputs.tension_cmd_2.safe: no safe value (no F_s_2)",
        f"{where}: outputs.tension_cmd_3.safe: no safe value (no F_s_3)",
    ]
    # an output with neither the FMU's band nor the map's min/max has no band
    import dataclasses

    free = dataclasses.replace(regmap.output("tension_cmd_4"), min=None, max=None)
    bare = dataclasses.replace(regmap, outputs=(*regmap.outputs[:3], free))
    no4 = {k: v for k, v in params.items() if k not in ("F_s_4", "delta_4")}
    _, problems, _ = bind_map(bare, ins, outs, no4)
    assert problems == [
        f"{where}: outputs.tension_cmd_4: no band (the FMU has no F_s_4/delta_4; give min and max)"
    ]
    # the map's safe value outside the band; an output that is no tension gets 0 clamped in
    odd = dataclasses.replace(regmap.output("tension_cmd_4"), safe=70.0)
    bad = dataclasses.replace(regmap, outputs=(*regmap.outputs[:3], odd))
    no4 = {k: v for k, v in params.items() if k not in ("F_s_4", "delta_4")}
    _, problems, _ = bind_map(bad, ins, outs, no4)
    assert problems == [f"{where}: outputs.tension_cmd_4: safe value 70.0 outside [0.0, 60.0]"]
    fx = dataclasses.replace(regmap.output("tension_cmd_4"), name="fx", min=2.0, max=9.0)
    other = dataclasses.replace(regmap, outputs=(*regmap.outputs[:3], fx))
    specs, problems, _ = bind_map(other, ins, {**outs, "tension_cmd_4": "N"}, params)
    assert problems == [f"{where}: outputs: no register for the FMU's tension_cmd_4 (a winch "
                        "without command)"]  # fmt: skip
    assert (specs[-1].register.name, specs[-1].lo, specs[-1].hi, specs[-1].safe) == (
        "fx",
        2.0,
        9.0,
        2.0,
    )
    nolimit = dataclasses.replace(fx, min=-5.0, max=None)
    other = dataclasses.replace(regmap, outputs=(*regmap.outputs[:3], nolimit))
    specs, _, _ = bind_map(other, ins, outs, params)
    assert (specs[-1].lo, specs[-1].hi, specs[-1].safe) == (-5.0, math.inf, 0.0)
    nolimit = dataclasses.replace(fx, min=None, max=-1.0)
    other = dataclasses.replace(regmap, outputs=(*regmap.outputs[:3], nolimit))
    specs, _, _ = bind_map(other, ins, outs, params)
    assert (specs[-1].lo, specs[-1].hi, specs[-1].safe) == (-math.inf, -1.0, -1.0)


# ---- small parts -------------------------------------------------------------------------------


def test_dynamic_law():
    def md(*names: str) -> SimpleNamespace:
        return SimpleNamespace(
            modelVariables=[SimpleNamespace(name=n, causality="local") for n in names]
            + [SimpleNamespace(name="x_in", causality="input")]
        )

    assert dynamic_law(SimpleNamespace(parameters={"nx": 3}, md=md())) is True
    assert dynamic_law(SimpleNamespace(parameters={"nx": 0}, md=md("x[1]"))) is False
    assert dynamic_law(SimpleNamespace(parameters={"nx": 1}, md=md())) is True
    assert dynamic_law(SimpleNamespace(parameters={}, md=md("x[1]", "t_left"))) is True
    assert dynamic_law(SimpleNamespace(parameters={}, md=md("x"))) is True
    assert dynamic_law(SimpleNamespace(parameters={}, md=md("xi", "transfer_left"))) is False
    assert dynamic_law(SimpleNamespace(md=md("x[2]"))) is True
    assert dynamic_law(SimpleNamespace(parameters={})) is False


def test_real_fmus_dynamic_law(controller_fmu):
    ctrl = Controller(controller_fmu)
    try:
        assert dynamic_law(ctrl.fmu) is False
    finally:
        ctrl.terminate()


def test_percentiles_nearest_rank():
    from array import array

    values = array("d", [5.0, 1.0, 4.0, 2.0, 3.0])
    assert percentiles(values) == [3.0, 5.0]
    assert percentiles(values, (20.0, 21.0, 100.0)) == [1.0, 2.0, 5.0]
    assert percentiles(array("d", [7.0])) == [7.0, 7.0]
    # nearest rank of 200 values: the 100th and the 198th smallest
    assert percentiles(array("d", range(200))) == [99.0, 197.0]
    assert all(math.isnan(v) for v in percentiles(array("d"), (50.0, 90.0, 99.0)))
    assert len(percentiles(array("d"), (50.0, 90.0, 99.0))) == 3


def test_format_summary_line():
    s = {
        "cycles": 1200, "rate_hz": 100.0, "duration_s": 12.0,
        "latency_s": {"p50": 250e-6, "p99": 1.5e-3, "max": 4.0e-3},
        "jitter_s": {"p50": 10e-6, "p99": 80e-6, "max": 1.5},
        "deadline_misses": 3, "miss_rate": 0.0025, "skipped_slots": 4, "overruns": 1,
        "fault_cycles": 9, "fault_episodes": 2, "reconnects": 1, "late_replies_dropped": 5,
        "fmu_resets": 1, "state_resets": 2, "handbacks": 3, "clamped_commands": 17,
    }  # fmt: skip
    assert format_summary(s) == (
        "1200 cycles at 100 Hz over 12.0 s; latency p50/p99/max 250/1500/4000 us; start "
        "jitter p50/p99/max 10/80/1500000 us; deadline misses 3 (0.250 %, 4 slots skipped); "
        "overruns > 1 period 1; fault cycles 9 in 2 episode(s); reconnects 1; late replies "
        "dropped 5; FMU resets 1; state resets 2; hand-backs 3; clamped commands 17"
    )
    for key in ("overruns", "late_replies_dropped", "state_resets", "handbacks"):
        del s[key]
    line = format_summary(s)
    assert "overruns > 1 period 0;" in line and "late replies dropped 0;" in line
    assert "state resets 0;" in line and "hand-backs 0;" in line


def test_controller_from_a_path_owns_its_archive(controller_fmu):
    ctrl = Controller(controller_fmu)
    assert ctrl.path == controller_fmu and ctrl.ok is False
    assert ctrl.source is not controller_fmu  # the archive opened once, not the path
    ctrl.start(0.0)
    assert ctrl.ok
    assert ctrl.reset(0.5) and ctrl.ok
    out = ctrl.step(0.5, P, {"theta1": 0.0})
    assert out is not None and out["tension_cmd_1"] == pytest.approx(30.0)
    ctrl.terminate()
    assert ctrl._own is None


def test_stop_ends_the_loop_after_the_current_cycle(controller_fmu, plc, clock):
    gw = make_gateway(controller_fmu, plc)
    plc.on_write = lambda n: gw.stop() if n == 5 else None
    gw.cfg.duration = None
    summary = gw.run()
    assert summary["cycles"] == 5 and len(plc.writes) == 6
    assert plc.writes[-1]["fault"] == B["stopped"]


# ---- the hand-back through the loop, by the law's kind -----------------------------------------


def _clamped(values: list[float], specs) -> list[float]:
    return [min(s.hi, max(s.lo, v)) for v, s in zip(values, specs, strict=True)]


def test_a_memoryless_law_is_handed_back_over_the_configured_ramp(controller_fmu, plc, clock):
    """MtapsController (no dynamic state) with an 8-period hand-back: after the start's stale
    cycle and 3 recovering cycles (the last safe one at slot 3), slot k commands F_s + w (law
    - F_s) with w = (k - 3) / 8, the law itself from slot 11 on; one hand-back, and the
    summary says 8 periods."""
    gw = make_gateway(controller_fmu, plc, handback_s=8 * P)
    assert gw.dynamic_law is False
    summary = run(gw, 16)
    ctrl = Controller(controller_fmu)
    ctrl.start(0.0)
    fed = {k: v for k, v in SENSORS.items() if k in ctrl.fmu.inputs}
    law = [None] + [[ctrl.step(k * P, P, fed)[c] for c in CMDS] for k in range(1, 16)]
    ctrl.terminate()
    writes = plc.writes
    assert [w["fault"] for w in writes[:16]] == [B["heartbeat_stale"]] + [B["recovering"]] * 3 + [
        0
    ] * 12
    for k in range(4, 16):
        w = min(1.0, (k - 3) / 8)
        want = [f + w * (c - f) for f, c in zip(F_S, law[k], strict=True)]
        assert writes[k]["cmds"] == pytest.approx(want, abs=1e-4), k
    assert abs(writes[4]["cmds"][3] - law[4][3]) > 5.0  # the ramp is visible (tagline 4)
    assert summary["handback_s"] == 8 * P and summary["handbacks"] == 1


# ---- the loop around a stand-in controller -------------------------------------------------------


class StandIn:
    """A controller without an FMU (Controller's interface): commands `cmds`, counts its
    steps and resets; `local` names the FMU's local variables (none: a stateless law);
    `started` False: its first instantiation failed, it needs a reset before it steps;
    `parameters` the FMU's (nx > 0: a dynamic law); its steps at the times `fail_at` fail
    (as Controller.step does: None, and not ok until a reset); `fault_output` False: an
    FMU without a fault output."""

    def __init__(
        self,
        cmds: list[float],
        local: tuple[str, ...] = (),
        started: bool = True,
        parameters: dict[str, float] | None = None,
        fail_at: tuple[float, ...] = (),
        fault_output: bool = True,
        reset_fails: int = 0,
    ) -> None:
        names = [(n, "input") for n in SENSORS] + [(c, "output") for c in CMDS]
        names += [("fault", "output")] * fault_output + [(n, "local") for n in local]
        self.fmu = SimpleNamespace(
            inputs=dict.fromkeys(SENSORS),
            parameters=parameters or {},
            md=SimpleNamespace(
                modelVariables=[SimpleNamespace(name=n, causality=c) for n, c in names]
            ),
        )
        self.cmds = cmds
        self.fail_at = fail_at
        self.fault_output = fault_output
        self.reset_fails = reset_fails
        self.ok = started
        self.steps: list[float] = []
        self.resets: list[float] = []
        self.terminated = False

    def step(self, t: float, h: float, inputs) -> dict[str, float]:
        assert set(inputs) == set(SENSORS) and h == P
        self.steps.append(t)
        if t in self.fail_at:
            self.ok = False
            return None
        out = dict(zip(CMDS, self.cmds, strict=True))
        return {**out, "fault": 0.0} if self.fault_output else out

    def reset(self, t: float) -> bool:
        self.resets.append(t)
        self.ok = self.reset_fails <= 0
        self.reset_fails -= 1
        return self.ok

    def terminate(self) -> None:
        self.terminated = True


def stand_in_gateway(
    controller_fmu, server: LoopbackPlc, ctrl: StandIn, timeout: float = 2.0, **cfg
) -> Gateway:
    ins, outs, params = _fmu_io(controller_fmu)
    specs, problems, _ = bind_map(server.map, ins, outs, params)
    assert not problems
    client = PlcClient(server.map, "127.0.0.1", server.port, timeout=timeout)
    settings = {"rate": RATE, "spin_s": 0.0, "handback_s": 0.0, "log": None, **cfg}
    return Gateway(ctrl, client, specs, LoopConfig(**settings))


def test_a_stateless_fmu_kept_from_stepping_is_never_reset(controller_fmu, plc, clock):
    """No local variables, no state to fall behind the plant: 10 refused reads (more than
    state_reset_s = 4 periods) leave the instance as it is; the same gaps re-instantiate an
    FMU with a local state once per gap, in the cycle the gap grows past 4 periods."""
    plc.refuse_reads = set(range(8, 18)) | set(range(24, 34))
    law = StandIn([31.0, 26.0, 24.0, 29.0])
    summary = run(stand_in_gateway(controller_fmu, plc, law, state_reset_s=4 * P), 40)
    assert summary["state_resets"] == 0 and law.resets == [] and law.terminated
    assert plc.writes[39]["cmds"] == pytest.approx(law.cmds) and plc.writes[39]["fault"] == 0
    plc.reads, plc.writes = 0, []
    stateful = StandIn([31.0, 26.0, 24.0, 29.0], local=("x[1]",))
    summary = run(stand_in_gateway(controller_fmu, plc, stateful, state_reset_s=4 * P), 40)
    # last steps at slots 6 and 22 (reads 7, 23): 5 periods later, at slots 11 and 27
    assert stateful.resets == [11 * P, 27 * P]
    assert summary["state_resets"] == 2 and summary["fmu_resets"] == 0


def test_a_failed_state_reset_is_retried_as_an_fmu_failure(controller_fmu, plc, clock):
    """The state reset at slot 11 fails (the instance is then not ok: fmu_error): it is
    retried fmu_retry_s = 4 periods later, at slot 15, and counted as an FMU reset."""
    plc.refuse_reads = set(range(8, 18))
    law = StandIn([31.0, 26.0, 24.0, 29.0], local=("x[1]",), reset_fails=1)
    gw = stand_in_gateway(controller_fmu, plc, law, state_reset_s=4 * P, fmu_retry_s=4 * P)
    summary = run(gw, 24)
    assert law.resets == [11 * P, 15 * P]
    assert (summary["state_resets"], summary["fmu_resets"]) == (0, 1)
    faults = [w["fault"] for w in plc.writes]
    assert faults[12:16] == [B["read_failed"] | B["fmu_error"]] * 4


def test_fmu_resets_retry_every_fmu_retry_s_until_one_works(controller_fmu, plc, clock):
    """Steps at slots 8 and 30 fail (fmu_retry_s = 4 periods): the first reset, at slot 12,
    fails too, the next at 16 works; reads refused at slots 17-19 then keep the fresh
    instance from stepping for 3 periods (> state_reset_s = 2): no state reset, it has no
    state yet. The second failure is reset at slot 34: 2 FMU resets."""
    plc.refuse_reads = {18, 19, 20}
    law = StandIn([31.0, 26.0, 24.0, 29.0], local=("x[1]",), fail_at=(8 * P, 30 * P), reset_fails=1)
    gw = stand_in_gateway(controller_fmu, plc, law, state_reset_s=2 * P, fmu_retry_s=4 * P)
    summary = run(gw, 40)
    assert law.resets == [12 * P, 16 * P, 34 * P]
    assert (summary["fmu_resets"], summary["state_resets"]) == (2, 0)
    assert 20 * P in law.steps and 17 * P not in law.steps


def test_a_controller_that_never_started_is_instantiated_at_once(controller_fmu, plc, clock):
    """A controller whose instance is not up (ok False) at the first cycle: fmu_error with the
    safe state there, re-instantiated after that first cycle without waiting (on a monotonic
    clock that starts at 0), then 3 recovering cycles and its commands."""
    clock.now = 0.0
    law = StandIn([31.0, 26.0, 24.0, 29.0], started=False)
    summary = run(stand_in_gateway(controller_fmu, plc, law, fmu_retry_s=8 * P), 8)
    faults = [w["fault"] for w in plc.writes]
    assert faults == [B["heartbeat_stale"] | B["fmu_error"]] + [B["recovering"]] * 3 + [0] * 4 + [
        B["stopped"]
    ]
    assert summary["fmu_resets"] == 1 and law.resets == [0.0]
    assert law.steps == [k * P for k in range(1, 8)]
    assert plc.writes[4]["cmds"] == pytest.approx(law.cmds)


# ---- small parts, continued --------------------------------------------------------------------


def test_set_realtime_asks_fifo_for_this_process(monkeypatch):
    import os

    calls = []
    monkeypatch.setattr(os, "sched_setscheduler", lambda *args: calls.append(args))
    loop.set_realtime(42)
    ((pid, policy, param),) = calls
    assert (pid, policy, param.sched_priority) == (0, os.SCHED_FIFO, 42)


def test_controller_reset_survives_a_refused_terminate_and_reports_a_failed_one(
    controller_fmu, monkeypatch
):
    """An instance in its error state may refuse fmi2Terminate: the reset still builds the new
    instance (named as the first); an instantiation that fails is False and leaves it not ok."""
    import orchestrator.fmu

    ctrl = Controller(controller_fmu)
    ctrl.start(0.0)
    first = ctrl.fmu
    real_terminate = first.terminate

    def refuse() -> None:
        raise RuntimeError("fmi2Terminate refused")

    monkeypatch.setattr(first, "terminate", refuse)
    try:
        assert ctrl.reset(0.5) is True and ctrl.ok is True
        assert ctrl.fmu is not first and ctrl.fmu.name == first.name == "controller"
        assert ctrl.step(0.5, P, {"theta1": 0.0})["tension_cmd_1"] == pytest.approx(30.0)

        def broken(*args, **kwargs):
            raise OSError("no memory")

        monkeypatch.setattr(orchestrator.fmu, "FmuComponent", broken)
        assert ctrl.reset(1.0) is False and ctrl.ok is False
    finally:
        real_terminate()
        ctrl.terminate()


def test_cycle_log_rows_written_in_full(tmp_path):
    """The CSV in a folder that does not exist yet, one row by hand (a row without a handback
    weight is all the FMU's: 1); closing twice is harmless; latency and jitter kept."""
    path = tmp_path / "runs" / "today" / "gw.csv"
    log = CycleLog(path, ["theta1"], ["tension_cmd_1"])
    log.row(CycleRow(3, 1024.5, 1.0e-5, 2.5e-4, 1, 256, 7, [0.12345678], [30.0], math.nan, 0.01))
    log.row(CycleRow(4, 1024.51, -2.0e-6, 3.0e-4, 0, 0, 8, [math.nan], [41.25], 0.0, 0.01, 0.375))
    log.close()
    log.close()
    assert path.read_text() == (
        "k,t,wall,jitter_s,latency_s,late,fault,plc_heartbeat,theta1,tension_cmd_1,fmu_fault,"
        "handback\n"
        "3,0.030000,1024.500000,1e-05,0.00025,1,256,7,0.1234568,30,nan,1\n"
        "4,0.040000,1024.510000,-2e-06,0.0003,0,0,8,nan,41.25,0,0.375\n"
    )
    assert list(log.latency) == [2.5e-4, 3.0e-4] and list(log.jitter) == [1.0e-5, -2.0e-6]


def test_a_dynamic_law_is_handed_back_without_the_gateways_ramp(controller_fmu, plc, clock):
    """A law with a dynamic state (nx > 0, as MtapsPositioner) with the same 8-period
    hand-back configured: the gateway hands back at once (its commands, from the first
    commanding cycle), no ramp counted, and the summary says 0 s."""
    law = StandIn([40.0, 20.0, 30.0, 21.0], local=("x[1]", "x[2]"), parameters={"nx": 2.0})
    gw = stand_in_gateway(controller_fmu, plc, law, handback_s=8 * P)
    assert gw.dynamic_law is True
    summary = run(gw, 8)
    writes = plc.writes
    assert [w["fault"] for w in writes] == [B["heartbeat_stale"]] + [B["recovering"]] * 3 + [
        0
    ] * 4 + [B["stopped"]]
    assert all(w["cmds"] == pytest.approx(law.cmds) for w in writes[4:8])
    assert summary["handback_s"] == 0.0 and summary["handbacks"] == 0


def test_a_failed_step_is_retried_fmu_retry_s_after_the_failure(controller_fmu, plc, clock):
    """The step of slot 8 fails (read at 9 periods after the loop's first read time - P):
    fmu_error from slot 8, the retry due fmu_retry_s = 8 periods after that read, so the
    instance is re-instantiated after slot 16 (at t = 16 P) and steps again from slot 17:
    3 recovering cycles, then its commands."""
    law = StandIn([31.0, 26.0, 24.0, 29.0], fail_at=(8 * P,))
    summary = run(stand_in_gateway(controller_fmu, plc, law, fmu_retry_s=8 * P), 22)
    faults = [w["fault"] for w in plc.writes]
    assert faults[8:22] == [B["fmu_error"]] * 9 + [B["recovering"]] * 3 + [0, 0]
    assert law.resets == [16 * P] and summary["fmu_resets"] == 1
    assert law.steps == [k * P for k in range(1, 9)] + [k * P for k in range(17, 22)]
    assert summary["first_fault_s"]["fmu_error"] == 8 * P


def test_a_fault_from_the_start_resets_no_state_that_never_stepped(controller_fmu, plc, clock):
    """Reads refused from the first one for 10 cycles (more than state_reset_s = 4 periods):
    the stateful FMU has not stepped yet, so there is no state to reset."""
    plc.refuse_reads = set(range(1, 11))
    law = StandIn([31.0, 26.0, 24.0, 29.0], local=("x[1]",))
    summary = run(stand_in_gateway(controller_fmu, plc, law, state_reset_s=4 * P), 16)
    assert summary["state_resets"] == 0 and law.resets == []
    assert law.steps[0] == 11 * P  # read 11 answered, first sight of the heartbeat; 12 steps


def test_reconnects_are_spaced_by_reconnect_s(controller_fmu, plc, clock, tmp_path):
    """The PLC drops the connection at reads 8 and 9 (cycles 7 and 8; reconnect_s = 4
    periods). Cycle 7's write re-opens it at once (the last attempt was at the start), cycle 8
    loses it again: no attempt before 4 periods after cycle 7's, so cycles 8-10 write nothing
    (the heartbeat column of their failed reads -1); cycle 11, exactly 4 periods later,
    reconnects, reads and writes write_failed, then 3 recovering cycles."""
    plc.drop_at_read = {8, 9}
    gw = stand_in_gateway(
        controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]), reconnect_s=4 * P,
        log=tmp_path / "gw.csv",
    )  # fmt: skip
    summary = run(gw, 16)
    assert summary["reconnects"] == 2
    faults = [w["fault"] for w in plc.writes]
    assert faults[7] == B["read_failed"] and len(faults) == 8 + 5 + 1
    assert faults[8:] == [B["write_failed"]] + [B["recovering"]] * 3 + [0, B["stopped"]]
    rows = (tmp_path / "gw.csv").read_text().splitlines()[1:]
    beats = [int(r.split(",")[7]) for r in rows]
    assert beats[7:12] == [-1, -1, -1, -1, 1001]
    lines = [int(r.split(",")[6]) for r in rows]
    assert lines[8:11] == [B["read_failed"]] + [B["read_failed"] | B["write_failed"]] * 2


def test_an_fmu_without_a_fault_output_is_logged_nan(controller_fmu, plc, clock, tmp_path):
    """The fault output is optional (a law without one is healthy): its log column is nan on
    every row, whether the FMU stepped or not."""
    law = StandIn([31.0, 26.0, 24.0, 29.0], fault_output=False)
    run(stand_in_gateway(controller_fmu, plc, law, log=tmp_path / "gw.csv"), 6)
    rows = [r.split(",") for r in (tmp_path / "gw.csv").read_text().splitlines()]
    assert rows[0][-2] == "fmu_fault" and [r[-2] for r in rows[1:]] == ["nan"] * 6
    assert [int(r[6]) for r in rows[1:]] == [B["heartbeat_stale"]] + [B["recovering"]] * 3 + [
        0,
        0,
    ]
    assert plc.writes[5]["cmds"] == pytest.approx(law.cmds)


def test_the_gateway_heartbeat_wraps_after_65535_and_never_repeats(controller_fmu, plc, clock):
    """The PLC watches the gateway heartbeat change every write: at the end of its 16-bit
    range it goes 65534, 65535, 0, 1, never the same value twice in a row."""
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]))
    gw._gw_beat = 65532  # as after 65532 writes
    run(gw, 4)
    assert [w["beat"] for w in plc.writes] == [65533, 65534, 65535, 0, 1]


def test_the_loop_prints_each_change_of_fault_once(controller_fmu, plc, clock, capsys):
    """One line per new fault and per return to health (the recovering cycles and a fault
    repeated unchanged print nothing): the start's stale heartbeat, healthy after the 3
    recovering cycles, reads 8-9 refused (slots 7-8), healthy again at slot 12."""
    plc.refuse_reads = {8, 9}
    run(stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0])), 16)
    assert capsys.readouterr().out.splitlines() == [
        f"gateway: t = {0.0:.2f} s: heartbeat_stale",
        f"gateway: t = {4 * P:.2f} s: healthy",
        f"gateway: t = {7 * P:.2f} s: read_failed",
        f"gateway: t = {12 * P:.2f} s: healthy",
    ]


def test_a_duration_shorter_than_a_period_still_runs_one_cycle(controller_fmu, plc, clock):
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]))
    gw.cfg.duration = 0.25 * P
    summary = gw.run()
    assert (summary["slots"], summary["cycles"], len(plc.writes)) == (1, 1, 2)
    assert summary["duration_s"] == P


def test_a_connection_lost_at_the_first_read_waits_reconnect_s_from_the_start(
    controller_fmu, plc, clock
):
    """The loop connects just before its first slot; the PLC drops that connection at the
    first read (slot 0): the next attempt is due reconnect_s = 4 periods after that connect,
    at slot 3, whose write is the first (write_failed, the heartbeat not yet seen moving)."""
    plc.drop_at_read = {1}
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]), reconnect_s=4 * P)
    summary = run(gw, 6)
    assert summary["reconnects"] == 1
    assert [w["fault"] for w in plc.writes] == [
        B["write_failed"] | B["heartbeat_stale"],
        B["recovering"],
        B["recovering"],
        B["stopped"],
    ]


def test_a_wake_up_exactly_one_period_late_is_no_overrun(controller_fmu, plc, clock):
    """Woken exactly one period after cycle 9's deadline: not more than a period, so no
    overrun bit, and (the cycle taking no time) it ends on the next deadline, not past it."""
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]))

    def on_write(n: int) -> None:
        if n == 9:
            clock.oversleep = P

    plc.on_write = on_write
    summary = run(gw, 14)
    assert [w["fault"] for w in plc.writes[4:14]] == [0] * 10
    assert (summary["overruns"], summary["deadline_misses"], summary["skipped_slots"]) == (0, 0, 0)
    assert summary["jitter_s"]["max"] == P and summary["cycles"] == 14


def test_two_late_wake_ups_are_two_overruns_the_first_one_kept(controller_fmu, plc, clock):
    """Wake-ups 1.5 periods late before slots 9 and 14 (slot 10 skipped after the first):
    each cycle writes `overrun` itself, 2 overruns, 2 misses, 2 skipped slots, and the summary's
    first overrun is the first one's slot."""
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]))

    def on_write(n: int) -> None:
        if n in (9, 13):
            clock.oversleep = 1.5 * P

    plc.on_write = on_write
    summary = run(gw, 20)
    faults = [w["fault"] for w in plc.writes]
    assert [i for i, f in enumerate(faults[:-1]) if f] == [0, 1, 2, 3, 9, 13]
    assert faults[9] == faults[13] == B["overrun"]
    assert (summary["overruns"], summary["deadline_misses"], summary["skipped_slots"]) == (2, 2, 2)
    assert summary["first_fault_s"]["overrun"] == 9 * P
    # 18 cycles, 2 of them 1.5 periods late: the median on time, the 99th percentile late
    assert summary["jitter_s"] == {"p50": 0.0, "p99": 1.5 * P, "max": 1.5 * P}


def test_a_wake_up_over_two_periods_late_is_one_overrun_not_two(controller_fmu, plc, clock):
    """Woken 2.5 periods after cycle 9's deadline, the cycle also ends more than a period past
    the next deadline: one stall, one overrun (counted at the start, not again at the end),
    one deadline miss, the two overrun slots skipped."""
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]))

    def on_write(n: int) -> None:
        if n == 9:
            clock.oversleep = 2.5 * P

    plc.on_write = on_write
    summary = run(gw, 16)
    assert plc.writes[9]["fault"] == B["overrun"]
    assert (summary["overruns"], summary["deadline_misses"], summary["skipped_slots"]) == (1, 1, 2)
    assert summary["jitter_s"]["max"] == 2.5 * P


class SpinClock(FakeClock):
    """A clock that also moves by `tick` on every reading (a busy wait ends)."""

    tick = 2.0**-16

    def monotonic(self) -> float:
        self.now += self.tick
        return self.now


def test_the_loop_sleeps_to_spin_s_before_the_deadline_then_spins(controller_fmu, plc, monkeypatch):
    """spin_s = P/4: the loop sleeps until P/4 before each deadline and busy-waits the rest, so
    each cycle starts within a clock tick after its deadline, never later (sleeping past the
    deadline would start it P/4 late)."""
    spin = SpinClock()
    monkeypatch.setattr(loop, "time", spin)
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]), spin_s=P / 4)
    summary = run(gw, 8)
    assert summary["cycles"] == 8 and summary["deadline_misses"] == 0
    assert 0.0 <= summary["jitter_s"]["max"] <= 2 * SpinClock.tick


def test_a_cycle_taking_exactly_one_period_is_on_time(controller_fmu, plc, clock, tmp_path):
    """The log's late column: slot 5 takes exactly one period (it ends on the next deadline:
    on time, 0), slot 8 takes 1.5 periods (late, 1; slot 9 skipped); every other row 0."""
    slow = {6: P, 9: 1.5 * P}  # write number -> time the cycle took

    def on_write(n: int) -> None:
        clock.now += slow.get(n, 0.0)

    plc.on_write = on_write
    gw = stand_in_gateway(
        controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]), log=tmp_path / "gw.csv"
    )
    summary = run(gw, 14)
    rows = [r.split(",") for r in (tmp_path / "gw.csv").read_text().splitlines()[1:]]
    assert [int(r[0]) for r in rows] == [*range(9), *range(10, 14)]
    assert {int(r[0]): r[5] for r in rows if r[5] != "0"} == {8: "1"}
    assert (summary["deadline_misses"], summary["skipped_slots"]) == (1, 1)


class FlushLog:
    """sys.stdout that records what was written and when it was flushed."""

    def __init__(self) -> None:
        self.events: list[str] = []

    def write(self, text: str) -> int:
        self.events.append(text)
        return len(text)

    def flush(self) -> None:
        self.events.append("<flush>")


def test_each_status_line_is_flushed_at_once(controller_fmu, plc, clock, monkeypatch):
    """A status line must reach a piped log while the loop runs, not when a buffer fills."""
    import sys

    out = FlushLog()
    monkeypatch.setattr(sys, "stdout", out)
    plc.refuse_reads = {8}
    run(stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0])), 14)
    monkeypatch.undo()
    text = "".join(e for e in out.events if e != "<flush>")
    assert text.count("\n") == 4 and text.startswith("gateway: t = 0.00 s: heartbeat_stale\n")
    newlines = [i for i, e in enumerate(out.events) if e.endswith("\n")]
    assert all(out.events[i + 1] == "<flush>" for i in newlines)


def test_overruns_at_the_end_of_a_cycle_by_its_exact_length(controller_fmu, plc, clock):
    """Slot 4 takes exactly 2 periods: it ends one period after the next deadline, not more:
    a miss, no overrun (slots 5 and 6 skipped: it ends on slot 6's deadline). Slots 9 and 14
    take 2.5 periods each: overruns, raised in the writes of slots 12 and 17 (each skipping
    2 slots): 2 overruns, 3 misses, 6 skipped slots."""
    slow = {5: 2.0 * P, 8: 2.5 * P, 11: 2.5 * P}  # write number -> time the cycle took

    def on_write(n: int) -> None:
        clock.now += slow.get(n, 0.0)

    plc.on_write = on_write
    summary = run(stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0])), 20)
    faults = [w["fault"] for w in plc.writes]
    assert [i for i, f in enumerate(faults[:-1]) if f] == [0, 1, 2, 3, 8, 11]
    assert faults[8] == faults[11] == B["overrun"]
    assert (summary["overruns"], summary["deadline_misses"], summary["skipped_slots"]) == (2, 3, 6)
    assert summary["cycles"] == 14 and summary["first_fault_s"]["overrun"] == 12 * P


def test_a_gateway_stopped_before_its_first_cycle(controller_fmu, plc, clock):
    """No cycle ran: the safe state with `stopped` is still written, and the summary has no
    figures to give (nan), not an error."""
    law = StandIn([31.0, 26.0, 24.0, 29.0])
    gw = stand_in_gateway(controller_fmu, plc, law)
    gw.stop()
    summary = run(gw, 0)
    assert [w["fault"] for w in plc.writes] == [B["stopped"]]
    assert plc.writes[0]["cmds"] == pytest.approx(F_S) and law.steps == [] and law.terminated
    assert (summary["cycles"], summary["deadline_misses"]) == (0, 0)
    assert summary["slots"] == 0 and math.isnan(summary["miss_rate"])
    for key in ("latency_s", "jitter_s"):
        assert all(math.isnan(summary[key][q]) for q in ("p50", "p99", "max")), key


def test_a_plc_connection_that_fails_to_close_loses_no_summary(controller_fmu, plc, clock):
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]))

    def close() -> None:
        raise OSError("close failed")

    gw.plc.close = close
    summary = run(gw, 3)
    assert summary["cycles"] == 3 and plc.writes[-1]["fault"] == B["stopped"]


def test_the_summary_counts_the_clients_dropped_late_replies(controller_fmu, plc, clock):
    """The client drops a late reply by its transaction id (tests/integration/
    test_hostile_plc.py); the summary reports the client's count, here 2 from before the run."""
    gw = stand_in_gateway(controller_fmu, plc, StandIn([31.0, 26.0, 24.0, 29.0]))
    gw.plc._modbus.dropped_late = 2
    assert run(gw, 2)["late_replies_dropped"] == 2


def test_the_summary_file_is_indented_json(controller_fmu, plc, clock, tmp_path):
    """Beside the log, the summary for people and tools: JSON, two-space indent, one key a
    line, a final newline."""
    law = StandIn([31.0, 26.0, 24.0, 29.0])
    summary = run(stand_in_gateway(controller_fmu, plc, law, log=tmp_path / "gw.csv"), 2)
    text = (tmp_path / "gw.summary.json").read_text()
    assert text.startswith('{\n  "rate_hz": 128.0,\n  "cycles": 2,\n  "slots": 2,\n')
    assert '\n  "latency_s": {\n    "p50": 0.0,\n' in text and text.endswith("\n}\n")
    assert json.loads(text) == summary


def test_bind_map_keeps_the_maps_safe_value_and_needs_both_limits(controller_fmu):
    """A safe value in the map wins over the FMU's own (F_s) when it is in the band; an
    output without the FMU's band needs both min and max (one is no band), and a problem with
    one output does not hide the others."""
    import dataclasses

    regmap = load_map(DEFAULT_MAP)
    where = str(DEFAULT_MAP)
    ins, outs, params = _fmu_io(controller_fmu)
    mine = dataclasses.replace(regmap.output("tension_cmd_2"), safe=33.0)
    edited = dataclasses.replace(regmap, outputs=(regmap.outputs[0], mine, *regmap.outputs[2:]))
    specs, problems, _ = bind_map(edited, ins, outs, params)
    assert problems == [] and [s.safe for s in specs] == [30.0, 33.0, 25.0, 30.0]
    half = dataclasses.replace(regmap.output("tension_cmd_1"), min=None)
    edited = dataclasses.replace(regmap, outputs=(half, *regmap.outputs[1:]))
    no1 = {k: v for k, v in params.items() if k not in ("F_s_1", "delta_1")}
    specs, problems, _ = bind_map(edited, ins, outs, no1)
    assert problems == [
        f"{where}: outputs.tension_cmd_1: no band (the FMU has no F_s_1/delta_1; give min and max)"
    ]
    assert [s.register.name for s in specs] == CMDS[1:]


def test_bind_map_takes_a_one_value_band_and_goes_on_past_a_bad_safe_value(controller_fmu):
    """min = max is a band (one value, commanded whatever the FMU says); a safe value outside
    its band is a problem for that output only, the outputs after it are still bound."""
    import dataclasses

    regmap = load_map(DEFAULT_MAP)
    where = str(DEFAULT_MAP)
    ins, outs, params = _fmu_io(controller_fmu)
    fixed = dataclasses.replace(regmap.output("tension_cmd_4"), min=30.0, max=30.0)
    edited = dataclasses.replace(regmap, outputs=(*regmap.outputs[:3], fixed))
    specs, problems, _ = bind_map(edited, ins, outs, params)
    assert problems == [] and (specs[3].lo, specs[3].hi, specs[3].safe) == (30.0, 30.0, 30.0)
    odd = dataclasses.replace(regmap.output("tension_cmd_1"), safe=70.0)
    edited = dataclasses.replace(regmap, outputs=(odd, *regmap.outputs[1:]))
    no1 = {k: v for k, v in params.items() if k not in ("F_s_1", "delta_1")}
    specs, problems, _ = bind_map(edited, ins, outs, no1)
    assert problems == [f"{where}: outputs.tension_cmd_1: safe value 70.0 outside [0.0, 60.0]"]
    assert [s.register.name for s in specs] == CMDS[1:]


def test_a_controller_that_is_no_fmu_is_refused_naming_it(tmp_path):
    from orchestrator.fmu import FmuError

    path = tmp_path / "MtapsController.fmu"
    path.write_bytes(b"not a zip")
    with pytest.raises(FmuError) as err:
        Controller(path)
    assert str(err.value) == (
        f"controller: FMU {path} refused: not a valid FMU (not a zip archive: File is not a "
        "zip file)"
    )


def test_controller_terminate_closes_its_archive_whatever_the_instance_says(
    controller_fmu, monkeypatch
):
    """terminate() frees the instance and closes the archive it opened from the path, even
    when the instance refuses fmi2Terminate or the archive's close fails; an archive the
    caller passed in is the caller's to close."""
    from orchestrator.fmu_archive import FmuArchive

    ctrl = Controller(controller_fmu)
    ctrl.start(0.0)
    archive, instance = ctrl.source, ctrl.fmu
    real_terminate = instance.terminate

    def refuse() -> None:
        raise RuntimeError("fmi2Terminate refused")

    monkeypatch.setattr(instance, "terminate", refuse)
    ctrl.terminate()
    assert archive.closed and ctrl._own is None
    real_terminate()
    ctrl = Controller(controller_fmu)
    own = ctrl.source

    def close_fails() -> None:
        raise OSError("busy")

    monkeypatch.setattr(own, "close", close_fails)
    ctrl.terminate()  # no exception
    assert ctrl._own is None
    with FmuArchive.open(controller_fmu, name="controller") as theirs:
        ctrl = Controller(theirs)
        ctrl.terminate()
        assert not theirs.closed and ctrl.path == controller_fmu


def test_swing_window_figures_are_hand_computed():
    """Amplitude (half peak-to-peak), offset (mean) and peak of a sampled sine plus an offset
    over the last window only; non-finite samples left out; slack counted below 5 N."""
    from gateway.swing import SwingWindow, format_figures

    w = SwingWindow(["theta1", "tension_meas_1", "hoist_length"], window_s=1.0, period=0.01)
    for k in range(300):  # the window keeps the last 100 samples: k = 200..299
        t = k * 0.01
        w.add(
            {
                "theta1": 0.1 + 0.2 * math.sin(2 * math.pi * t) if k != 250 else math.nan,
                "tension_meas_1": 3.0 if k in (10, 260) else 20.0 + k / 100,
            }
        )
    f = w.figures()
    theta1 = f["angles"]["theta1"]
    assert theta1["amplitude"] == pytest.approx(0.2, abs=1e-3)
    assert theta1["offset"] == pytest.approx(0.1, abs=1e-3)
    assert theta1["peak"] == pytest.approx(0.3, abs=1e-3)
    assert f["tensions"]["tension_meas_1"] == {"min": 3.0, "max": 20.0 + 299 / 100, "slack": 1}
    assert w.covered_s == pytest.approx(1.0)
    line = format_figures(f, w.covered_s)
    assert "theta1 11.46/+5.73/17.19 deg" in line and "1 3.0..23.0 N" in line, line


def test_run_verdict_names_what_went_wrong():
    from gateway.loop import run_verdict

    base = {"fault_cycles": 50, "duration_s": 0.5, "fault_episodes": 3, "deadline_misses": 7}
    never = run_verdict({**base, "reached_plc": False}, "h:1", 0.5)
    assert never.startswith("never reached the PLC at h:1: 50 cycles over 0.5 s"), never
    busy = run_verdict({**base, "reached_plc": True, "safe_share": 0.6}, "h:1", 0.5)
    assert busy.startswith("60.0 % of the cycles") and "limit 50 %" in busy, busy
    assert run_verdict({**base, "reached_plc": True, "safe_share": 0.5}, "h:1", 0.5) is None
