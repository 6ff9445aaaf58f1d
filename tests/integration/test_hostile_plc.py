"""The real gateway (gateway.loop.Gateway, the real controller FMU, gateway.modbus.PlcClient)
against a hostile PLC that the test starts on loopback: it answers healthily, then misbehaves
in one way for about a second, then is healthy again.

Two servers:

- a raw Modbus TCP server on a plain socket (threads), which can send what a real PLC, a
  broken one or an attacker could: short replies, long replies, a halved byte count, garbage,
  a wrong transaction id, unit id or function code, exception replies, replies slower than the
  cycle, and a connection closed mid-reply. pymodbus' server builds every reply through its
  own framer from a well-formed response object, so it cannot send malformed frames: those
  need the raw server;
- a real pymodbus server (ModbusTcpServer + SimDevice, as `mtaps rig-sim` serves), whose
  request hook makes replies slower than the cycle or answers with an exception code.

Asserted for every mode, from what the server received: the gateway never raises; every
write received after the first bad reply and before the server was healthy again carries a
fault bit and the safe pretensions (and at least one such write got through); after the
server is healthy again the gateway commands again (a write with fault 0); every write with a
fault bit carries the safe pretensions; no write ever has a command outside its band; the
gateway's summary counts the fault.

And a gateway process stopped (SIGSTOP) for longer than a period, as a preempted VM would be:
the warning bit `overrun` in the first writes after it, that one stall counted once.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import math
import os
import random
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from gateway.codec import Codec
from gateway.gateway_cli import default_timeout
from gateway.loop import FAULT_BITS, WARNINGS, Controller, Gateway, LoopConfig, bind_map
from gateway.modbus import PlcClient
from gateway.regmap import DEFAULT_MAP, RegisterMap, load_map

RATE = 100.0
PERIOD = 1.0 / RATE
TIMEOUT = default_timeout(RATE)  # what `mtaps gateway` uses by default at 100 Hz
SLOW_S = 1.5 * PERIOD  # a reply slower than the cycle (and than the timeout, 0.8 period)
BAD_S = 1.0  # how long a mode misbehaves
WAIT_S = 60.0  # the most any condition is waited for (a loaded machine), never asserted
TOL = 1e-4  # float32 registers

#: sensor values the server serves (SI): in range, with swing rates, so the law commands
#: tensions away from the pretensions (taglines 3 and 4 at the end of their bands)
SENSORS = {
    "theta1": math.radians(2.0),
    "psi1": math.radians(-1.5),
    "theta1_dot": math.radians(5.0),
    "psi1_dot": math.radians(-4.0),
    "theta2": math.radians(1.0),
    "psi2": math.radians(1.0),
    "theta2_dot": math.radians(3.0),
    "psi2_dot": math.radians(-3.0),
    "hoist_length": 1.2,
    "roll": 0.0,
    "pitch": 0.0,
    "roll_dot": 0.0,
    "pitch_dot": 0.0,
    **{f"tension_meas_{j}": 28.0 for j in range(1, 5)},
}


@dataclass(frozen=True)
class Write:
    """One write the server received: when (monotonic), in which mode, what it held."""

    wall: float
    mode: str
    fault: int
    commands: tuple[float, ...]


class PlcState:
    """What both servers share: the register map, the current mode, the PLC heartbeat (moves
    on every read served) and every write received."""

    def __init__(self, regmap: RegisterMap) -> None:
        self.codec = Codec(regmap)
        self.regmap = regmap
        self.mode = "healthy"
        self.lock = threading.Lock()
        self.writes: list[Write] = []
        self.bad = 0  # bad replies sent
        self.first_bad: float | None = None  # when the first request answered badly came in
        self.healthy_again: float | None = None
        self.heartbeat = 0
        self._cmds = list(regmap.outputs)

    def set_mode(self, mode: str) -> None:
        with self.lock:
            self.mode = mode
            if mode == "healthy" and self.first_bad is not None:
                self.healthy_again = time.monotonic()

    def read_block(self) -> list[int]:
        c = self.codec
        regs = [0] * c.read_count
        for reg in self.regmap.inputs:
            c.encode_into(regs, reg, c.read_address, SENSORS[reg.name])
        with self.lock:
            self.heartbeat = (self.heartbeat + 1) % 65536
            beat = self.heartbeat
        c.encode_into(regs, self.regmap.plc_heartbeat, c.read_address, float(beat))
        return regs

    def bad_request(self) -> str:
        """The mode for a read request just received; counts it if it is answered badly."""
        with self.lock:
            mode = self.mode
            if mode != "healthy":
                self.bad += 1
                if self.first_bad is None:
                    self.first_bad = time.monotonic()
            return mode

    def record_write(self, address: int, values: list[int]) -> None:
        c = self.codec
        wall = time.monotonic()
        assert address == c.write_address and len(values) == c.write_count, (address, values)
        fault = int(c.decode(values, self.regmap.fault, address))
        cmds = tuple(c.decode(values, r, address) for r in self._cmds)
        with self.lock:
            self.writes.append(Write(wall, self.mode, fault, cmds))


# ---- the raw server ------------------------------------------------------------------------------


def _recv_exact(conn: socket.socket, n: int) -> bytes | None:
    buf = b""
    while len(buf) < n:
        chunk = conn.recv(n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return buf


class RawHostilePlc:
    """Modbus TCP on a plain socket: function 3/4 reads answered per mode, function 16 writes
    recorded and answered correctly (so the gateway's safe state can get through)."""

    RAW_MODES = (
        "short",
        "long_count",
        "long_frame",
        "halved_byte_count",
        "garbage",
        "wrong_transaction_id",
        "wrong_unit",
        "wrong_function",
        "exception",
        "slow",
        "close_mid_reply",
    )

    def __init__(self, state: PlcState) -> None:
        self.state = state
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self._stop = False
        self._rng = random.Random(11)
        self.slow_once_s = 0.25
        self._threads: list[threading.Thread] = []
        self._conns: list[socket.socket] = []
        self._accept = threading.Thread(target=self._serve, daemon=True)

    def start(self) -> None:
        self._accept.start()

    def stop(self) -> None:
        self._stop = True
        with contextlib.suppress(OSError):
            self.sock.close()
        for conn in self._conns:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)
            with contextlib.suppress(OSError):
                conn.close()
        for t in [self._accept, *self._threads]:
            t.join(10)

    def _serve(self) -> None:
        self.sock.settimeout(0.05)  # a close() does not wake a blocked accept(): poll _stop
        while not self._stop:
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            conn.settimeout(None)
            self._conns.append(conn)
            t = threading.Thread(target=self._handle, args=(conn,), daemon=True)
            self._threads.append(t)
            t.start()

    def _handle(self, conn: socket.socket) -> None:
        with contextlib.suppress(OSError), conn:
            while not self._stop:
                header = _recv_exact(conn, 7)
                if header is None:
                    return
                tid, _pid, length, unit = struct.unpack(">HHHB", header)
                pdu = _recv_exact(conn, length - 1)
                if pdu is None:
                    return
                fc = pdu[0]
                if fc == 16:
                    address, n, _nbytes = struct.unpack(">HHB", pdu[1:6])
                    self.state.record_write(address, list(struct.unpack(f">{n}H", pdu[6:])))
                    conn.sendall(self._frame(tid, unit, struct.pack(">BHH", 16, address, n)))
                elif fc in (3, 4):
                    _address, count = struct.unpack(">HH", pdu[1:5])
                    if not self._reply_read(conn, tid, unit, fc, count):
                        return
                else:
                    conn.sendall(self._frame(tid, unit, bytes([fc | 0x80, 1])))

    @staticmethod
    def _frame(tid: int, unit: int, pdu: bytes, extra_length: int = 0) -> bytes:
        return struct.pack(">HHHB", tid, 0, len(pdu) + 1 + extra_length, unit) + pdu

    def _reply_read(self, conn: socket.socket, tid: int, unit: int, fc: int, count: int) -> bool:
        """Answer a read per mode; False if the connection is to be closed."""
        mode = self.state.bad_request()
        regs = self.state.read_block()
        assert len(regs) == count
        data = struct.pack(f">{count}H", *regs)
        good = self._frame(tid, unit, bytes([fc, 2 * count]) + data)
        if mode == "healthy":
            reply = good
        elif mode == "short":  # the header promises more than is sent
            reply = good[:-5]
        elif mode == "long_count":  # two registers more than asked for, consistently framed
            more = data + b"\x00\x01\x00\x02"
            reply = self._frame(tid, unit, bytes([fc, 2 * count + 4]) + more)
        elif mode == "long_frame":  # the right byte count, four more bytes inside the frame
            reply = self._frame(tid, unit, bytes([fc, 2 * count]) + data + b"\xde\xad\xbe\xef")
        elif mode == "halved_byte_count":  # what raised IndexError in the gateway before
            reply = self._frame(tid, unit, bytes([fc, count]) + data[:count])
        elif mode == "garbage":
            reply = bytes(self._rng.randrange(256) for _ in range(len(good)))
        elif mode == "wrong_transaction_id":
            reply = struct.pack(">H", tid ^ 0x5A5A) + good[2:]
        elif mode == "wrong_unit":
            reply = good[:6] + bytes([(unit + 1) % 256]) + good[7:]
        elif mode == "wrong_function":
            reply = good[:7] + bytes([4 if fc == 3 else 3]) + good[8:]
        elif mode == "exception":
            reply = self._frame(tid, unit, bytes([fc | 0x80, 4]))
        elif mode == "slow":
            time.sleep(SLOW_S)
            reply = good
        elif mode == "slow_once":  # one late reply, then healthy
            time.sleep(self.slow_once_s)
            self.state.set_mode("healthy")
            reply = good
        elif mode == "close_mid_reply":
            conn.sendall(good[: len(good) // 2])
            return False
        else:
            raise AssertionError(mode)
        conn.sendall(reply)
        return True


# ---- the pymodbus server -------------------------------------------------------------------------


class PymodbusHostilePlc:
    """A real pymodbus ModbusTcpServer (SimDevice) in its own event-loop thread; its request
    hook serves the sensors, records writes and, per mode, sleeps before a read reply
    ("slow") or answers it with exception code 4 ("exception")."""

    def __init__(self, state: PlcState) -> None:
        self.state = state
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self._loop = asyncio.new_event_loop()
        self._server = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> None:
        self._thread.start()
        assert self._ready.wait(WAIT_S), "the pymodbus server did not start"

    def stop(self) -> None:
        if self._server is not None:
            fut = asyncio.run_coroutine_threadsafe(self._server.shutdown(), self._loop)
            with contextlib.suppress(Exception):
                fut.result(10)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10)

    def _run(self) -> None:
        import logging

        from pymodbus.constants import ExcCodes
        from pymodbus.server import ModbusTcpServer
        from pymodbus.simulator import SimDevice

        from gateway.virtual_rig import register_blocks

        logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
        state, codec = self.state, self.state.codec

        async def on_request(
            function_code: int,
            start_address: int,
            address: int,
            count: int,
            registers: list[int],
            values: list[int] | list[bool] | None,
        ) -> ExcCodes | None:
            if values is not None:
                state.record_write(address, [int(v) for v in values])
                return None
            mode = state.bad_request()
            block = state.read_block()
            offset = address - start_address
            registers[offset : offset + count] = block[
                address - codec.read_address : address - codec.read_address + count
            ]
            if mode == "slow":
                await asyncio.sleep(SLOW_S)
            elif mode == "exception":
                return ExcCodes.DEVICE_FAILURE
            return None

        device = SimDevice(
            id=state.regmap.device_id, simdata=register_blocks(codec), action=on_request
        )

        async def main() -> None:
            self._server = ModbusTcpServer(device, address=("127.0.0.1", self.port))
            await self._server.serve_forever(background=True)
            self._ready.set()

        asyncio.set_event_loop(self._loop)
        self._loop.run_until_complete(main())
        self._loop.run_forever()


# ---- driving the gateway -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def regmap() -> RegisterMap:
    return load_map(DEFAULT_MAP)


def _wait_for(what: str, cond: object) -> None:
    end = time.monotonic() + WAIT_S
    while not cond():
        if time.monotonic() >= end:  # a guard against hanging, not a speed check
            pytest.fail(f"{what} did not happen within {WAIT_S} s")
        time.sleep(0.01)


def _run_against(server: RawHostilePlc | PymodbusHostilePlc, fmu: Path, mode: str) -> dict:
    """The gateway against `server`: healthy until it commands, `mode` for BAD_S, healthy
    until it commands again (and a little longer). The summary, the writes and the specs."""
    state: PlcState = server.state
    controller = Controller(fmu)
    f = controller.fmu
    specs, problems, _ = bind_map(
        state.regmap,
        {n: p.unit for n, p in f.inputs.items()},
        {n: p.unit for n, p in f.outputs.items()},
        f.parameters,
    )
    assert not problems, problems
    controller.start(0.0)
    plc = PlcClient(state.regmap, "127.0.0.1", server.port, timeout=TIMEOUT)
    gateway = Gateway(controller, plc, specs, LoopConfig(rate=RATE))
    result: dict = {}

    def run() -> None:
        try:
            result["summary"] = gateway.run()
        except BaseException as exc:  # the test fails on it below, with the exception
            result["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    server.start()
    thread.start()
    try:

        def commanding(after: float) -> bool:
            with state.lock:
                return any(w.fault == 0 and w.wall > after for w in state.writes)

        _wait_for("the gateway to command", lambda: commanding(0.0) or not thread.is_alive())
        state.set_mode(mode)
        time.sleep(BAD_S)
        state.set_mode("healthy")
        back = state.healthy_again or time.monotonic()
        _wait_for("commands after the bad mode", lambda: commanding(back) or not thread.is_alive())
        time.sleep(0.2)
    finally:
        gateway.stop()
        thread.join(WAIT_S)
        server.stop()
    assert not thread.is_alive(), "the gateway did not stop"
    assert "error" not in result, f"the gateway raised {result['error']!r}"
    with state.lock:
        writes = list(state.writes)
    return {"summary": result["summary"], "writes": writes, "specs": specs, "state": state}


def _is_safe(w: Write, specs: list) -> bool:
    return all(abs(c - s.safe) < TOL for c, s in zip(w.commands, specs, strict=True))


def _check(run: dict, mode: str, raw: bool) -> None:
    state, writes, specs, summary = run["state"], run["writes"], run["specs"], run["summary"]
    assert state.bad > 0, f"{mode}: no bad reply was sent"
    t_bad, t_back = state.first_bad, state.healthy_again
    assert t_bad is not None and t_back is not None
    # the gateway was commanding before the bad replies, with tensions off the pretensions
    before = [w for w in writes if w.wall < t_bad and w.fault == 0]
    assert before and any(not _is_safe(w, specs) for w in before), f"{mode}: never commanded"
    # every write while the server misbehaved: fault raised, safe pretensions
    during = [w for w in writes if t_bad < w.wall < t_back and w.fault != FAULT_BITS["stopped"]]
    assert during, f"{mode}: no write got through while the PLC misbehaved"
    bad = [w for w in during if w.fault & ~WARNINGS == 0 or not _is_safe(w, specs)]
    assert not bad, f"{mode}: {len(bad)} of {len(during)} writes not in the safe state: {bad[0]}"
    # commanding again once healthy
    assert any(w.wall > t_back and w.fault == 0 for w in writes), f"{mode}: no recovery"
    # invariants over every write: a fault bit => the safe pretensions; bands always
    for w in writes:
        if w.fault & ~WARNINGS:
            assert _is_safe(w, specs), f"{mode}: fault {w.fault} with commands {w.commands}"
        for c, s in zip(w.commands, specs, strict=True):
            assert s.lo - TOL <= c <= s.hi + TOL, f"{mode}: {c} N outside [{s.lo}, {s.hi}]"
    # the summary counts it
    assert summary["fault_cycles"] > 0 and summary["fault_episodes"] >= 1, summary
    assert "read_failed" in summary["first_fault_s"], summary
    assert summary["handbacks"] >= 2, summary  # the start, and after this episode
    if mode == "slow" and raw:  # the raw server answers every request, in order, late
        assert summary["late_replies_dropped"] > 0, summary  # recognised by transaction id


@pytest.mark.parametrize("mode", RawHostilePlc.RAW_MODES)
def test_raw_hostile_plc(mode: str, regmap: RegisterMap, controller_fmu: Path) -> None:
    server = RawHostilePlc(PlcState(regmap))
    run = _run_against(server, controller_fmu, mode)
    _check(run, mode, raw=True)
    s = run["summary"]
    print(
        f"{mode}: {s['fault_cycles']} fault cycles, reconnects {s['reconnects']}, late replies "
        f"dropped {s['late_replies_dropped']}, {len(run['writes'])} writes received"
    )


@pytest.mark.parametrize("mode", ["slow", "exception"])
def test_pymodbus_hostile_plc(mode: str, regmap: RegisterMap, controller_fmu: Path) -> None:
    server = PymodbusHostilePlc(PlcState(regmap))
    run = _run_against(server, controller_fmu, mode)
    _check(run, mode, raw=False)
    s = run["summary"]
    print(
        f"pymodbus {mode}: {s['fault_cycles']} fault cycles, late replies dropped "
        f"{s['late_replies_dropped']}"
    )


# ---- the client on its own ---------------------------------------------------------------------


@pytest.fixture
def raw_plc(regmap: RegisterMap):
    server = RawHostilePlc(PlcState(regmap))
    server.start()
    yield server
    server.stop()


def test_late_reply_is_dropped_by_transaction_id_not_taken_for_the_next(raw_plc):
    """One read answered after the client's timeout: that read fails; the next read gets its
    own reply (heartbeat 2), not the late one (heartbeat 1), which is dropped."""
    from gateway.modbus import PlcError

    plc = PlcClient(raw_plc.state.regmap, "127.0.0.1", raw_plc.port, timeout=0.2)
    assert plc.connect()
    raw_plc.state.set_mode("slow_once")
    with pytest.raises(PlcError, match="no reply within"):
        plc.read_inputs()
    assert plc.connected  # a late reply alone is no reason to drop the connection
    _values, beat = plc.read_inputs()
    assert beat == 2 and plc.dropped_late == 1
    plc.close()


@pytest.mark.parametrize(
    ("mode", "message", "stays_connected"),
    [
        ("exception", r"function 3: code 4 \(server device failure\)", True),
        ("wrong_unit", "reply from unit 2, expected 1", True),
        ("wrong_function", "reply with function code 4, expected 3", True),
        ("halved_byte_count", "byte count 37 and 37 data bytes", True),
        ("long_count", "byte count 78 and 78 data bytes", True),
        ("long_frame", "byte count 74 and 78 data bytes", True),
        ("wrong_transaction_id", "transaction id", False),
        ("garbage", None, False),
        ("close_mid_reply", "connection closed by the PLC mid-reply", False),
        ("short", "reply cut off", False),
    ],
)
def test_client_refuses_each_bad_reply_with_one_plc_error(raw_plc, mode, message, stays_connected):
    """Each malformed reply is one PlcError naming what is wrong; a well-framed one keeps the
    connection, one that loses the framing closes it. Then a healthy read works again."""
    from gateway.modbus import PlcError

    plc = PlcClient(raw_plc.state.regmap, "127.0.0.1", raw_plc.port, timeout=0.2)
    assert plc.connect()
    raw_plc.state.set_mode(mode)
    with pytest.raises(PlcError, match=message) as err:
        plc.read_inputs()
    assert "\n" not in str(err.value)
    assert plc.connected == stays_connected
    raw_plc.state.set_mode("healthy")
    if not plc.connected:
        assert plc.connect()
    values, _beat = plc.read_inputs()
    assert values["hoist_length"] == pytest.approx(1.2)
    plc.close()


# ---- the gateway stalls -----------------------------------------------------------------------


def _cycle_rows(log: Path) -> list[dict]:
    """The gateway log's rows: slot k, wall clock, jitter, late flag and the overrun bit."""
    lines = log.read_text().splitlines()
    col = {name: i for i, name in enumerate(lines[0].split(","))}
    rows = []
    for line in lines[1:]:
        r = line.split(",")
        rows.append(
            {
                "k": int(r[col["k"]]),
                "wall": float(r[col["wall"]]),
                "jitter": float(r[col["jitter_s"]]),
                "late": int(r[col["late"]]),
                "overrun": bool(int(r[col["fault"]]) & FAULT_BITS["overrun"]),
            }
        )
    return rows


def _skipped(rows: list[dict]) -> int:
    return sum(b["k"] - a["k"] - 1 for a, b in itertools.pairwise(rows))


def _overruns_by_rule(rows: list[dict]) -> int:
    """The overruns the loop's rule gives, from the log alone, checking each row's bit: a
    cycle that starts more than a period late counts (its own write carries the bit) unless
    the previous cycle's end counted; one that ends more than a period after the next
    deadline (the next slot it runs is >= k + 3) counts, and the next write carries the bit.
    A jitter within 1 us of a period may be either (the log rounds it): its bit decides."""
    count, prev_end = 0, False
    for i, r in enumerate(rows[:-1]):
        started = r["jitter"] > PERIOD
        if abs(r["jitter"] - PERIOD) < 1e-6:
            started = r["overrun"] and not prev_end
        assert r["overrun"] == (started or prev_end), (i, r, rows[i - 1] if i else None)
        ended = bool(r["late"]) and rows[i + 1]["k"] - r["k"] >= 3
        count += (started and not prev_end) + (ended and not started)
        prev_end = ended and not started  # a late start already said it: one stall, one count
    return count


def test_stalled_gateway_raises_overrun_once(regmap: RegisterMap, controller_fmu: Path, tmp_path):
    """`mtaps gateway` against the raw server, stopped with SIGSTOP for 0.15 s (15 periods):
    one of the first two writes after SIGCONT carries `overrun`, the stall is one cycle that
    skips its slots and counts once, and every overrun bit and count in the log follows the
    rule row by row (so the other late wake-ups a busy machine adds are judged, not
    forbidden)."""
    state = PlcState(regmap)
    server = RawHostilePlc(state)
    server.start()
    log = tmp_path / "gw.csv"
    repo = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, "-c", "import sys; from orchestrator.cli import main; sys.exit(main())"]
    cmd += [
        "gateway",
        "--fmu",
        str(controller_fmu),
        "--map",
        str(DEFAULT_MAP),
        "--plc",
        f"127.0.0.1:{server.port}",
        "--rate",
        str(RATE),
        "--log",
        str(log),
        "--allow-unvalidated",
        "--max-safe-share",
        "1",
    ]  # fmt: skip (the stall is the point)
    out = (tmp_path / "gw.out").open("w")
    proc = subprocess.Popen(
        cmd, cwd=repo, env={**os.environ, "PYTHONPATH": str(repo)}, stdout=out, stderr=out
    )
    try:

        def commanding() -> bool:
            assert proc.poll() is None, (tmp_path / "gw.out").read_text()
            with state.lock:
                return sum(w.fault == 0 for w in state.writes) > 50

        _wait_for("the gateway to command", commanding)
        t_stop = time.monotonic()
        proc.send_signal(signal.SIGSTOP)
        time.sleep(0.15)
        t_cont = time.monotonic()
        proc.send_signal(signal.SIGCONT)
        time.sleep(0.5)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGCONT)
            proc.send_signal(signal.SIGTERM)
        rc = proc.wait(WAIT_S)
        out.close()
        server.stop()
    assert rc == 0, (tmp_path / "gw.out").read_text()
    with state.lock:
        writes = list(state.writes)
    after = [w for w in writes if w.wall > t_cont][:2]
    assert any(w.fault & FAULT_BITS["overrun"] for w in after), after
    rows = _cycle_rows(log)
    stall = [i for i, r in enumerate(rows[:-1]) if rows[i + 1]["k"] - r["k"] >= 10]
    assert len(stall) == 1, [(rows[i], rows[i + 1]) for i in stall]  # one cycle skips them
    i = stall[0]
    assert t_stop - PERIOD < rows[i]["wall"] < t_cont + 0.1, rows[i]  # it woke up late or ran
    assert rows[i]["overrun"] or rows[i + 1]["overrun"], rows[i : i + 2]  # late: it or the next
    expected = _overruns_by_rule(rows)
    summary = json.loads(log.with_suffix(".summary.json").read_text())
    assert expected <= summary["overruns"] <= expected + 1, (expected, summary)  # +1: last row
    assert summary["first_fault_s"].get("overrun") is not None
    assert summary["skipped_slots"] == _skipped(rows) or rows[-1]["late"], summary
    assert summary["skipped_slots"] >= 10, summary  # the 15 periods the stall took
    assert summary["deadline_misses"] == sum(r["late"] for r in rows), summary  # once each
    for w in writes:  # the warning bit commands nothing; fault bits the safe pretensions
        if w.fault & ~WARNINGS:
            assert all(
                abs(c - s) < TOL for c, s in zip(w.commands, (30, 25, 25, 30), strict=True)
            ), w


# ---- the controller resets from the bytes it loaded -------------------------------------------


def test_controller_reset_reinstantiates_from_the_archive_not_the_path(controller_fmu, tmp_path):
    """Controller(path) reads the FMU once: replacing the file afterwards (an attacker with
    write access to the folder, right after start) changes nothing, a reset builds the new
    instance from the same bytes. Given an FmuArchive, it leaves that archive open for its
    owner; given a path, it closes the archive it opened."""
    from orchestrator.fmu_archive import FmuArchive

    fmu = tmp_path / "MtapsController.fmu"
    fmu.write_bytes(controller_fmu.read_bytes())
    controller = Controller(fmu)
    controller.start(0.0)
    inputs = {n: SENSORS[n] for n in controller.fmu.inputs}
    first = controller.step(0.0, PERIOD, inputs)
    fmu.write_bytes(b"not an FMU any more")
    assert controller.reset(0.0), "the reset read the swapped file"
    assert controller.step(0.0, PERIOD, inputs) == first
    arc = controller.source
    controller.terminate()
    assert arc.closed

    with FmuArchive.open(controller_fmu, name="controller") as arc:
        controller = Controller(arc)
        controller.start(0.0)
        assert controller.reset(0.0) and controller.step(0.0, PERIOD, inputs) == first
        controller.terminate()
        assert not arc.closed
