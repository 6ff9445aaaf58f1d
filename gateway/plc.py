"""The PLC side of the gateway: a register map file and a Modbus TCP client driven by it.

A register map (TOML) names every PLC register the gateway uses:

- ``[inputs.<signal>]``: sensor registers the gateway reads (FMU input names),
- ``[outputs.<signal>]``: command registers it writes (FMU output names),
- ``[heartbeats.plc]``: a counter the PLC changes every PLC cycle (read with the inputs),
- ``[heartbeats.gateway]``: a counter the gateway changes every cycle (written with the outputs),
- ``[fault]``: the register the gateway writes its fault bits into (0 = healthy),
- ``[plc]``: device id, read function ("holding" or "input" registers), word order.

Each entry has ``register`` (0-based address), ``type`` (uint16, int16, uint32, int32,
float32; 32-bit types take two registers), ``scale`` (engineering value = raw * scale) and
``unit`` (the engineering unit: SI, or deg, deg/s, kN, mm at this edge, converted to SI
here), and optionally ``min``/``max`` (in ``unit``; outside them an input is a fault and an
output is clamped) and, for outputs, ``safe`` (the value commanded in the safe state).

The inputs and the PLC heartbeat are read in one request spanning them; the outputs, the fault
register and the gateway heartbeat must be contiguous and are written in one request.
Loading collects every problem at once, each naming the file and the key.

The client (`ModbusTcp`, used by `PlcClient`) is a small strict Modbus TCP client on a plain
socket rather than pymodbus' client: every byte of a reply is checked against the request
(transaction id, protocol id, length, unit id, function code, byte count, echo), late replies
are told apart by transaction id, each request has its own timeout, and every failure is one
PlcError, with no retries, threads or framer recovery of its own. Wrapping pymodbus' client
would mean guessing what its framer does with a malformed or late frame; this is about 200
lines whose every path the hostile-PLC test drives.
"""

from __future__ import annotations

import contextlib
import math
import socket
import struct
import time
import tomllib
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: unit -> (SI unit, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "rad": ("rad", 1.0),
    "deg": ("rad", math.pi / 180.0),
    "rad/s": ("rad/s", 1.0),
    "deg/s": ("rad/s", math.pi / 180.0),
    "N": ("N", 1.0),
    "kN": ("N", 1.0e3),
    "m": ("m", 1.0),
    "mm": ("m", 1.0e-3),
    "1": ("1", 1.0),
}
#: type -> (struct code, registers, raw min, raw max)
TYPES: dict[str, tuple[str, int, float, float]] = {
    "uint16": ("H", 1, 0, 0xFFFF),
    "int16": ("h", 1, -0x8000, 0x7FFF),
    "uint32": ("I", 2, 0, 0xFFFFFFFF),
    "int32": ("i", 2, -0x80000000, 0x7FFFFFFF),
    "float32": ("f", 2, -math.inf, math.inf),
}
_FLOAT32_MAX = 3.4028234663852886e38
MAX_READ = 125  # Modbus limit for one read-registers request
MAX_WRITE = 123  # and for one write-multiple-registers request
_ENTRY_KEYS = {"register", "type", "scale", "unit", "min", "max", "safe", "description"}
_TOP_KEYS = {"plc", "inputs", "outputs", "heartbeats", "fault", "description"}
_PLC_KEYS = {"device_id", "read", "word_order"}
_HEARTBEAT_KEYS = {"register", "type", "timeout_s", "description"}

DEFAULT_MAP = Path(__file__).with_name("data") / "paper_rig_map.toml"


class MapError(ValueError):
    """A register map with problems; the message lists every one, one per line."""


class PlcError(RuntimeError):
    """A failed, refused or malformed Modbus exchange (no connection, timeout, exception
    response, a reply that is not the exact answer to the request); one line."""


@dataclass(frozen=True)
class Register:
    """One value in the PLC: where it is, how it is encoded, its SI range."""

    name: str
    address: int
    type: str = "float32"
    scale: float = 1.0
    unit: str = "1"
    min: float | None = None  # SI
    max: float | None = None  # SI
    safe: float | None = None  # SI, outputs only

    @property
    def size(self) -> int:
        return TYPES[self.type][1]

    @property
    def si_unit(self) -> str:
        return UNITS[self.unit][0]

    @property
    def factor(self) -> float:
        """SI value per raw count."""
        return self.scale * UNITS[self.unit][1]


@dataclass(frozen=True)
class Heartbeat:
    address: int
    type: str = "uint16"
    timeout_s: float = 0.05

    @property
    def size(self) -> int:
        return TYPES[self.type][1]


@dataclass(frozen=True)
class RegisterMap:
    path: Path
    device_id: int
    read_function: str  # "holding" or "input"
    word_order: str  # "big" (high word first, the Modbus convention) or "little"
    inputs: tuple[Register, ...]
    outputs: tuple[Register, ...]
    plc_heartbeat: Heartbeat
    gateway_heartbeat: Heartbeat | None
    fault: Register

    @property
    def read_span(self) -> tuple[int, int]:
        """(first address, count) of the one read request."""
        spans = [(r.address, r.size) for r in self.inputs]
        spans.append((self.plc_heartbeat.address, self.plc_heartbeat.size))
        lo = min(a for a, _ in spans)
        return lo, max(a + n for a, n in spans) - lo

    @property
    def write_span(self) -> tuple[int, int]:
        """(first address, count) of the one write request."""
        spans = [(r.address, r.size) for r in self.outputs] + [(self.fault.address, 1)]
        if self.gateway_heartbeat is not None:
            spans.append((self.gateway_heartbeat.address, self.gateway_heartbeat.size))
        lo = min(a for a, _ in spans)
        return lo, max(a + n for a, n in spans) - lo

    def input(self, name: str) -> Register:
        return next(r for r in self.inputs if r.name == name)

    def output(self, name: str) -> Register:
        return next(r for r in self.outputs if r.name == name)


# ---- loading and validation --------------------------------------------------------------


def load_map(path: Path | str) -> RegisterMap:
    """Load and validate a register map; MapError lists every problem (file + key)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise MapError(f"{path}: no such register map") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{path}: unreadable register map: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise MapError(f"{path}: invalid TOML: {exc}") from None
    problems: list[str] = []
    regmap = _parse(path, raw, problems)
    if regmap is not None:
        _check_layout(regmap, problems)
    if problems:
        raise MapError("\n".join(f"{path}: {p}" for p in problems))
    assert regmap is not None
    return regmap


def _parse(path: Path, raw: dict[str, Any], problems: list[str]) -> RegisterMap | None:
    for key in sorted(set(raw) - _TOP_KEYS):
        problems.append(f"{key}: unknown key (expected one of {', '.join(sorted(_TOP_KEYS))})")
    plc = _table(raw, "plc", problems, required=False)
    for key in sorted(set(plc) - _PLC_KEYS):
        problems.append(f"plc.{key}: unknown key")
    device_id = plc.get("device_id", 1)
    if not (isinstance(device_id, int) and not isinstance(device_id, bool)) or not (
        0 <= device_id <= 255
    ):
        problems.append(f"plc.device_id: must be an integer 0..255, got {device_id!r}")
        device_id = 1
    read = plc.get("read", "holding")
    if read not in ("holding", "input"):
        problems.append(f"plc.read: must be 'holding' or 'input', got {read!r}")
    order = plc.get("word_order", "big")
    if order not in ("big", "little"):
        problems.append(f"plc.word_order: must be 'big' or 'little', got {order!r}")

    inputs = _entries(raw, "inputs", problems, output=False)
    outputs = _entries(raw, "outputs", problems, output=True)
    beats = _table(raw, "heartbeats", problems, required=True)
    for key in sorted(set(beats) - {"plc", "gateway"}):
        problems.append(f"heartbeats.{key}: unknown key (expected plc, gateway)")
    plc_beat = _heartbeat(beats, "plc", problems, required=True)
    gw_beat = _heartbeat(beats, "gateway", problems, required=False)
    fault_raw = _table(raw, "fault", problems, required=True)
    fault = _entry("fault", fault_raw, "fault", problems, output=True) if fault_raw else None
    if fault is not None and fault.type not in ("uint16", "int16"):
        problems.append(f"fault.type: must be uint16 or int16, got {fault.type!r}")
    if not inputs and "inputs" in raw:
        problems.append("inputs: no input registers")
    if not outputs and "outputs" in raw:
        problems.append("outputs: no output registers")
    if not inputs or not outputs or plc_beat is None or fault is None:
        return None
    return RegisterMap(
        path=path,
        device_id=device_id,
        read_function=read,
        word_order=order,
        inputs=tuple(inputs),
        outputs=tuple(outputs),
        plc_heartbeat=plc_beat,
        gateway_heartbeat=gw_beat,
        fault=fault,
    )


def _table(raw: dict, key: str, problems: list[str], required: bool) -> dict:
    value = raw.get(key)
    if value is None:
        if required:
            problems.append(f"{key}: missing table [{key}]")
        return {}
    if not isinstance(value, dict):
        problems.append(f"{key}: must be a table, got {type(value).__name__}")
        return {}
    return value


def _entries(raw: dict, section: str, problems: list[str], output: bool) -> list[Register]:
    table = _table(raw, section, problems, required=True)
    out = []
    for name, spec in table.items():
        where = f"{section}.{name}"
        if not isinstance(spec, dict):
            problems.append(f"{where}: must be a table, got {type(spec).__name__}")
            continue
        reg = _entry(name, spec, where, problems, output)
        if reg is not None:
            out.append(reg)
    return out


def _number(spec: dict, key: str, where: str, problems: list[str]) -> float | None:
    value = spec.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        problems.append(f"{where}.{key}: must be a finite number, got {value!r}")
        return None
    return float(value)


def _address(spec: dict, where: str, problems: list[str]) -> int | None:
    if "register" not in spec:
        problems.append(f"{where}.register: missing")
        return None
    reg = spec["register"]
    if isinstance(reg, bool) or not isinstance(reg, int) or not 0 <= reg <= 0xFFFF:
        problems.append(f"{where}.register: must be an integer 0..65535, got {reg!r}")
        return None
    return reg


def _entry(name: str, spec: dict, where: str, problems: list[str], output: bool) -> Register | None:
    n0 = len(problems)
    for key in sorted(set(spec) - _ENTRY_KEYS):
        problems.append(f"{where}.{key}: unknown key (expected {', '.join(sorted(_ENTRY_KEYS))})")
    if not output and "safe" in spec:
        problems.append(f"{where}.safe: only outputs have a safe value")
    address = _address(spec, where, problems)
    typ = spec.get("type")
    if typ is None:
        problems.append(f"{where}.type: missing (one of {', '.join(TYPES)})")
    elif typ not in TYPES:
        problems.append(f"{where}.type: unknown type {typ!r} (one of {', '.join(TYPES)})")
    scale = _number(spec, "scale", where, problems)
    if scale is not None and scale == 0.0:
        problems.append(f"{where}.scale: must not be 0")
    unit = spec.get("unit", "1")
    if unit not in UNITS:
        problems.append(f"{where}.unit: unknown unit {unit!r} (one of {', '.join(UNITS)})")
        unit = "1"
    factor = UNITS[unit][1]
    lo, hi = _number(spec, "min", where, problems), _number(spec, "max", where, problems)
    if lo is not None and hi is not None and not lo < hi:
        problems.append(f"{where}: min {lo} must be below max {hi}")
    safe = _number(spec, "safe", where, problems)
    if safe is not None and ((lo is not None and safe < lo) or (hi is not None and safe > hi)):
        problems.append(f"{where}.safe: {safe} is outside [min, max]")
    if len(problems) > n0 or address is None or typ not in TYPES:
        return None
    return Register(
        name=name,
        address=address,
        type=typ,
        scale=1.0 if scale is None else scale,
        unit=unit,
        min=None if lo is None else lo * factor,
        max=None if hi is None else hi * factor,
        safe=None if safe is None else safe * factor,
    )


def _heartbeat(beats: dict, key: str, problems: list[str], required: bool) -> Heartbeat | None:
    where = f"heartbeats.{key}"
    spec = beats.get(key)
    if spec is None:
        if required:
            problems.append(f"{where}: missing table [{where}]")
        return None
    if not isinstance(spec, dict):
        problems.append(f"{where}: must be a table")
        return None
    n0 = len(problems)
    for k in sorted(set(spec) - _HEARTBEAT_KEYS):
        problems.append(f"{where}.{k}: unknown key (expected {', '.join(sorted(_HEARTBEAT_KEYS))})")
    address = _address(spec, where, problems)
    typ = spec.get("type", "uint16")
    if typ not in ("uint16", "uint32"):
        problems.append(f"{where}.type: a heartbeat counter is uint16 or uint32, got {typ!r}")
    timeout = _number(spec, "timeout_s", where, problems)
    if timeout is not None and not timeout > 0:
        problems.append(f"{where}.timeout_s: must be > 0, got {timeout}")
    if key == "gateway" and "timeout_s" in spec:
        problems.append(f"{where}.timeout_s: only the PLC's heartbeat is watched by the gateway")
    if len(problems) > n0 or address is None:
        return None
    return Heartbeat(address=address, type=typ, timeout_s=0.05 if timeout is None else timeout)


def _check_layout(m: RegisterMap, problems: list[str]) -> None:
    """No two values share a register; each request fits one Modbus frame; the write block
    has no gaps (one write of a span with a gap would overwrite registers nobody named)."""
    used: dict[int, str] = {}
    named = [(f"inputs.{r.name}", r.address, r.size) for r in m.inputs]
    named += [(f"outputs.{r.name}", r.address, r.size) for r in m.outputs]
    named.append(("heartbeats.plc", m.plc_heartbeat.address, m.plc_heartbeat.size))
    if m.gateway_heartbeat is not None:
        named.append(("heartbeats.gateway", m.gateway_heartbeat.address, m.gateway_heartbeat.size))
    named.append(("fault", m.fault.address, 1))
    for where, address, size in named:
        for a in range(address, address + size):
            if a > 0xFFFF:
                problems.append(f"{where}.register: {address} + {size} runs past register 65535")
                break
            if a in used:
                problems.append(f"{where}.register: register {a} is already used by {used[a]}")
                break
            used[a] = where
    lo, count = m.read_span
    if count > MAX_READ:
        problems.append(
            f"inputs: the inputs and heartbeats.plc span registers {lo}..{lo + count - 1} "
            f"({count}); one Modbus read takes at most {MAX_READ}"
        )
    lo, count = m.write_span
    if count > MAX_WRITE:
        problems.append(
            f"outputs: the outputs, fault and heartbeats.gateway span {count} registers; "
            f"one Modbus write takes at most {MAX_WRITE}"
        )
    written = [(r.address, r.size) for r in m.outputs] + [(m.fault.address, 1)]
    if m.gateway_heartbeat is not None:
        written.append((m.gateway_heartbeat.address, m.gateway_heartbeat.size))
    covered = {a for address, size in written for a in range(address, address + size)}
    gaps = [a for a in range(lo, lo + count) if a not in covered]
    if gaps:
        problems.append(
            f"outputs: the outputs, fault and heartbeats.gateway must be contiguous for one "
            f"write; nothing is mapped at register(s) {', '.join(map(str, gaps[:8]))}"
        )
    read_lo, read_n = m.read_span
    for where, address, _ in named:
        if where.startswith(("outputs.", "fault", "heartbeats.gateway")) and (
            read_lo <= address < read_lo + read_n
        ):
            problems.append(
                f"{where}.register: {address} lies inside the read block "
                f"{read_lo}..{read_lo + read_n - 1} (keep commands and sensors apart)"
            )


# ---- encoding ------------------------------------------------------------------------------


class Codec:
    """Precompiled conversion between register lists and SI values for one map."""

    def __init__(self, regmap: RegisterMap) -> None:
        self.map = regmap
        self.read_address, self.read_count = regmap.read_span
        self.write_address, self.write_count = regmap.write_span
        self._little = regmap.word_order == "little"

    def decode(self, regs: list[int], reg: Register | Heartbeat, base: int) -> float:
        """The value of `reg` (SI; a heartbeat's raw count) from a block read at `base`."""
        i = reg.address - base
        code, size = TYPES[reg.type][0], TYPES[reg.type][1]
        if size == 1:
            raw = struct.unpack(">" + code, struct.pack(">H", regs[i]))[0]
        else:
            hi, lo = (regs[i + 1], regs[i]) if self._little else (regs[i], regs[i + 1])
            raw = struct.unpack(">" + code, struct.pack(">HH", hi, lo))[0]
        if isinstance(reg, Heartbeat):
            return float(raw)
        return raw * reg.factor

    def encode_into(
        self, regs: list[int], reg: Register | Heartbeat, base: int, value: float
    ) -> None:
        """Write `value` (SI; a heartbeat's raw count) into a block starting at `base`.
        Integers saturate at their type's range (never wrap); a heartbeat counts modulo its
        range; NaN encodes as float32 NaN (0 in an integer register)."""
        code, size, lo, hi = TYPES[reg.type]
        raw: float | int
        if isinstance(reg, Heartbeat):
            raw = int(value) % (int(hi) + 1)
        elif code == "f":
            raw = value / reg.factor
            if abs(raw) > _FLOAT32_MAX:  # beyond float32: its infinity, not an OverflowError
                raw = math.copysign(math.inf, raw)
        else:
            scaled = value / reg.factor
            raw = round(min(hi, max(lo, scaled))) if math.isfinite(scaled) else 0
        words = struct.unpack(">HH" if size == 2 else ">H", struct.pack(">" + code, raw))
        i = reg.address - base
        if size == 1:
            regs[i] = words[0]
        elif self._little:
            regs[i], regs[i + 1] = words[1], words[0]
        else:
            regs[i], regs[i + 1] = words[0], words[1]

    def read_inputs(self, regs: Sequence[int]) -> tuple[dict[str, float], int]:
        """SI input values and the PLC heartbeat count from one read block. PlcError if the
        block is not exactly `read_count` registers of 0..65535 (never an IndexError)."""
        if len(regs) != self.read_count:
            raise PlcError(f"read block of {len(regs)} registers, expected {self.read_count}")
        if not all(isinstance(r, int) and 0 <= r <= 0xFFFF for r in regs):
            raise PlcError("read block holds a value that is not a 16-bit register")
        base = self.read_address
        values = {r.name: self.decode(regs, r, base) for r in self.map.inputs}
        return values, int(self.decode(regs, self.map.plc_heartbeat, base))

    def write_block(self, values: dict[str, float], fault: int, heartbeat: int) -> list[int]:
        """One write block: every output (SI), the fault bits and the gateway heartbeat."""
        base = self.write_address
        regs = [0] * self.write_count
        for r in self.map.outputs:
            self.encode_into(regs, r, base, values[r.name])
        self.encode_into(regs, self.map.fault, base, float(fault))
        if self.map.gateway_heartbeat is not None:
            self.encode_into(regs, self.map.gateway_heartbeat, base, float(heartbeat))
        return regs


# ---- the client ------------------------------------------------------------------------------


def parse_address(text: str, default_port: int = 502) -> tuple[str, int]:
    """'HOST:PORT' (or 'HOST', or ':PORT') -> (host, port); loopback if no host. ValueError."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = text, ""
    host = host.strip("[]") or "127.0.0.1"
    try:
        port = int(port_text) if port_text else default_port
    except ValueError:
        raise ValueError(f"bad port in {text!r}") from None
    if not 0 < port < 65536:
        raise ValueError(f"port {port} out of range in {text!r}")
    return host, port


#: Modbus exception codes -> names (for the one-line PlcError message)
EXCEPTIONS = {
    1: "illegal function",
    2: "illegal data address",
    3: "illegal data value",
    4: "server device failure",
    5: "acknowledge",
    6: "server device busy",
    8: "memory parity error",
    10: "gateway path unavailable",
    11: "gateway target device failed to respond",
}
READ_FUNCTIONS = {"holding": 3, "input": 4}
WRITE_MULTIPLE = 16
_MAX_ADU_LENGTH = 254  # MBAP length field: unit id + PDU (at most 253 bytes)
_STALE_TIDS = 16  # unanswered requests whose late replies are still recognised and dropped
# A PLC this many requests behind (more than one cycle's read and write) is not catching up:
# each new request queues behind the old ones, so the connection is closed and re-opened. So
# is one that answers an old request and then not the current one in time: it stays one
# behind (measured: a server without TCP_NODELAY, once two replies are outstanding, holds
# each reply back until the next request acknowledges the one before, for good).
_MAX_BEHIND = 3


class ModbusTcp:
    """A strict Modbus TCP client on a plain blocking socket: read holding/input registers
    (function 3/4) and write multiple registers (16), one request at a time.

    A reply is taken only if it is the exact answer to the request just sent: its MBAP header
    has that request's transaction id, protocol id 0, a length within the frame limit and the
    map's unit id; its function code is the request's (or the request's + 0x80, an exception
    reply: PlcError naming the code); a read's byte count is 2 x count and the frame holds
    exactly that many bytes; a write's echo names the same address and count. Each request has
    its own deadline (`timeout` from the moment it is sent).

    A reply that arrives after its request timed out is recognised by its transaction id when
    it turns up later and dropped (never taken as the answer to a newer request); the
    connection stays up, so the next request can go out at once. A PLC that stays behind (a
    request timing out after a late reply to an older one came in, or _MAX_BEHIND requests
    unanswered) gets a fresh connection. A reply that cannot be framed (protocol id not 0,
    impossible length, an unknown transaction id, the peer closing or going silent mid-frame)
    leaves the byte stream at an unknown place: the socket is closed and `connect` must be
    called again. Every failure is a PlcError; nothing else escapes."""

    def __init__(self, host: str, port: int, unit: int, timeout: float) -> None:
        self.host, self.port, self.unit, self.timeout = host, port, unit, timeout
        self._sock: socket.socket | None = None
        self._address: tuple | None = None  # (family, type, proto, sockaddr) once resolved
        self._tid = 0
        self._stale: deque[int] = deque(maxlen=_STALE_TIDS)
        self.dropped_late = 0  # late replies recognised and dropped
        self._dropped_now = 0  # ... while waiting for the current request's reply

    @property
    def connected(self) -> bool:
        return self._sock is not None

    def connect(self) -> bool:
        """(Re)connect; True if connected. Any earlier socket is closed first. The address
        is resolved once (the first time it resolves): a name lookup can block for seconds,
        a reconnect in the loop must not."""
        self.close()
        sock = None
        try:
            if self._address is None:
                family, kind, proto, _, address = socket.getaddrinfo(
                    self.host, self.port, type=socket.SOCK_STREAM
                )[0]
                self._address = (family, kind, proto, address)
            family, kind, proto, address = self._address
            sock = socket.socket(family, kind, proto)
            sock.settimeout(self.timeout)
            sock.connect(address)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except (OSError, ValueError, OverflowError, IndexError):
            if sock is not None:
                sock.close()
            return False
        self._sock = sock
        self._stale.clear()
        return True

    def close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()

    def read_registers(self, function: int, address: int, count: int) -> list[int]:
        """`count` registers from `address` with function 3 or 4."""
        body = self._transact(function, struct.pack(">HH", address, count))
        if len(body) < 1 or body[0] != 2 * count or len(body) != 1 + 2 * count:
            got = body[0] if body else "no"
            raise PlcError(
                f"read reply with byte count {got} and {max(0, len(body) - 1)} data bytes, "
                f"expected {2 * count} for {count} registers"
            )
        return list(struct.unpack(f">{count}H", body[1:]))

    def write_registers(self, address: int, values: Sequence[int]) -> None:
        """Write `values` (each 0..65535) from `address` with function 16."""
        n = len(values)
        try:
            data = struct.pack(f">HHB{n}H", address, n, 2 * n, *values)
        except struct.error as exc:
            raise PlcError(f"write block not encodable: {exc}") from None
        body = self._transact(WRITE_MULTIPLE, data)
        if body != struct.pack(">HH", address, n):
            raise PlcError(f"write reply {body.hex()} does not echo address {address} count {n}")

    # ---- one exchange ----------------------------------------------------------------------

    def _transact(self, function: int, data: bytes) -> bytes:
        """Send one request; the reply's data after its function code. PlcError otherwise."""
        sock = self._sock
        if sock is None:
            raise PlcError("not connected")
        self._tid = tid = self._tid % 0xFFFF + 1
        frame = struct.pack(">HHHBB", tid, 0, len(data) + 2, self.unit, function) + data
        deadline = time.monotonic() + self.timeout
        try:
            sock.settimeout(self.timeout)
            sock.sendall(frame)
        except OSError as exc:
            self.close()
            raise PlcError(f"send failed: {exc or type(exc).__name__}") from None
        self._dropped_now = 0
        while True:
            header = self._recv(7, deadline, tid, first=True)
            r_tid, r_pid, length, unit = struct.unpack(">HHHB", header)
            if r_pid != 0 or not 2 <= length <= _MAX_ADU_LENGTH:
                self.close()
                raise PlcError(
                    f"malformed reply header {header.hex()} (protocol id {r_pid}, length "
                    f"{length}): not a Modbus TCP frame"
                )
            pdu = self._recv(length - 1, deadline, tid, first=False)
            if r_tid == tid:
                break
            if r_tid in self._stale:  # the late answer to a request that timed out
                self._stale.remove(r_tid)
                self.dropped_late += 1
                self._dropped_now += 1
                continue
            self.close()
            raise PlcError(f"reply with transaction id {r_tid}, expected {tid}")
        if unit != self.unit:
            raise PlcError(f"reply from unit {unit}, expected {self.unit}")
        fc = pdu[0]
        if fc == function | 0x80:
            code = pdu[1] if len(pdu) == 2 else None
            name = EXCEPTIONS.get(code, "unknown code") if code is not None else "malformed"
            raise PlcError(f"exception reply to function {function}: code {code} ({name})")
        if fc != function:
            raise PlcError(f"reply with function code {fc}, expected {function}")
        return pdu[1:]

    def _recv(self, n: int, deadline: float, tid: int, first: bool) -> bytes:
        """Exactly n bytes by the deadline. A timeout before the first byte of a reply keeps
        the connection (the request's id is remembered as stale: its reply may come later);
        a timeout or EOF inside a frame closes it."""
        sock = self._sock
        assert sock is not None
        buf = bytearray()
        while len(buf) < n:
            left = deadline - time.monotonic()
            try:
                if left <= 0:
                    raise TimeoutError
                sock.settimeout(left)
                chunk = sock.recv(n - len(buf))
            except TimeoutError:
                if first and not buf:
                    self._stale.append(tid)
                    if self._dropped_now or len(self._stale) >= _MAX_BEHIND:
                        self.close()  # the PLC is behind and stays behind: start afresh
                        raise PlcError(
                            f"no reply within {self.timeout * 1e3:.1f} ms, "
                            f"{len(self._stale)} requests unanswered: connection reset"
                        ) from None
                    raise PlcError(f"no reply within {self.timeout * 1e3:.1f} ms") from None
                self.close()
                raise PlcError(f"reply cut off after {len(buf)} of {n} bytes (timeout)") from None
            except OSError as exc:
                self.close()
                raise PlcError(f"receive failed: {exc or type(exc).__name__}") from None
            if not chunk:
                self.close()
                raise PlcError(
                    "connection closed by the PLC"
                    + (f" mid-reply ({len(buf)} of {n} bytes)" if buf or not first else "")
                )
            buf += chunk
        return bytes(buf)


class PlcClient:
    """Modbus TCP client for one register map: one read of every input, one write of every
    output. Every failure (no connection, timeout, a malformed or refused reply, a block that
    does not fit the map) raises PlcError; `connect` may be called again at any time."""

    def __init__(self, regmap: RegisterMap, host: str, port: int, timeout: float = 0.02) -> None:
        self.codec = Codec(regmap)
        self.device_id = regmap.device_id
        self.host, self.port = host, port
        self.timeout = timeout
        self._function = READ_FUNCTIONS[regmap.read_function]
        self._modbus = ModbusTcp(host, port, regmap.device_id, timeout)

    @property
    def connected(self) -> bool:
        return self._modbus.connected

    @property
    def dropped_late(self) -> int:
        """Late replies recognised by transaction id and dropped."""
        return self._modbus.dropped_late

    def connect(self) -> bool:
        try:
            return self._modbus.connect()
        except Exception:  # never let a connection attempt end the gateway
            self._modbus.close()
            return False

    def read_raw(self) -> list[int]:
        """The read block: exactly `codec.read_count` registers."""
        c = self.codec
        try:
            regs = self._modbus.read_registers(self._function, c.read_address, c.read_count)
        except PlcError as exc:
            raise PlcError(f"read failed: {exc}") from None
        except Exception as exc:  # a bug must still end as a fault, never a crash
            self._modbus.close()
            raise PlcError(f"read failed: {type(exc).__name__}: {exc}") from None
        if len(regs) != c.read_count:
            raise PlcError(f"read {len(regs)} registers, expected {c.read_count}")
        return regs

    def read_inputs(self) -> tuple[dict[str, float], int]:
        """One read, decoded: SI inputs and the PLC heartbeat. PlcError on any failure."""
        regs = self.read_raw()
        try:
            return self.codec.read_inputs(regs)
        except PlcError:
            raise
        except Exception as exc:
            raise PlcError(f"read block not decodable: {type(exc).__name__}: {exc}") from None

    def write_raw(self, regs: Sequence[int]) -> None:
        """Write the write block (exactly `codec.write_count` registers)."""
        c = self.codec
        if len(regs) != c.write_count:
            raise PlcError(f"write block of {len(regs)} registers, expected {c.write_count}")
        try:
            self._modbus.write_registers(c.write_address, regs)
        except PlcError as exc:
            raise PlcError(f"write failed: {exc}") from None
        except Exception as exc:
            self._modbus.close()
            raise PlcError(f"write failed: {type(exc).__name__}: {exc}") from None

    def close(self) -> None:
        self._modbus.close()
