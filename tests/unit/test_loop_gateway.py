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
    assert all(math.isnan(v) for v in percentiles(array("d"), (50.0, 90.0, 99.0)))
    assert len(percentiles(array("d"), (50.0, 90.0, 99.0))) == 3


def test_format_summary_line():
    s = {
        "cycles": 1200, "rate_hz": 100.0, "duration_s": 12.0,
        "latency_s": {"p50": 250e-6, "p99": 1.5e-3, "max": 4.0e-3},
        "jitter_s": {"p50": 10e-6, "p99": 80e-6, "max": 2.0e-3},
        "deadline_misses": 3, "miss_rate": 0.0025, "skipped_slots": 4, "overruns": 1,
        "fault_cycles": 9, "fault_episodes": 2, "reconnects": 1, "late_replies_dropped": 5,
        "fmu_resets": 1, "state_resets": 2, "handbacks": 3, "clamped_commands": 17,
    }  # fmt: skip
    assert format_summary(s) == (
        "1200 cycles at 100 Hz over 12.0 s; latency p50/p99/max 250/1500/4000 us; start "
        "jitter p50/p99/max 10/80/2000 us; deadline misses 3 (0.250 %, 4 slots skipped); "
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
