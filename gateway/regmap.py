"""The register map: a TOML file naming every PLC register the gateway uses, and its loader.

- ``[inputs.<signal>]``: sensor registers the gateway reads (FMU input names),
- ``[outputs.<signal>]``: command registers it writes (FMU output names),
- ``[heartbeats.plc]``: a counter the PLC changes every PLC cycle (read with the inputs),
- ``[heartbeats.gateway]``: a counter the gateway changes every cycle (written with the outputs),
- ``[fault]``: the register the gateway writes its fault bits into (0 = healthy),
- ``[lockstep]`` (optional): ``cycle``, a counter the gateway writes with its commands (the
  number of commands sent), and ``ack``, a counter the PLC serves with its sensors (the plant
  steps done); `mtaps rig-sim --lockstep` and `mtaps gateway --lockstep` advance the virtual
  rig one step per gateway cycle through them (gateway.lockstep),
- ``[plc]``: device id, read function ("holding" or "input" registers), word order.

Each entry has ``register`` (0-based address), ``type`` (uint16, int16, uint32, int32,
float32; 32-bit types take two registers), ``scale`` (engineering value = raw * scale) and
``unit`` (the engineering unit: SI, or deg, deg/s, kN, mm at this edge, converted to SI
here), and optionally ``min``/``max`` (in ``unit``; outside them an input is a fault and an
output is clamped) and, for outputs, ``safe`` (the value commanded in the safe state).

The inputs and the PLC heartbeat are read in one request spanning them; the outputs, the fault
register and the gateway heartbeat must be contiguous and are written in one request.
Loading collects every problem at once (orchestrator.problems), each naming the file and the
key. The encoding is gateway.codec, the Modbus client gateway.modbus.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.files import FileRefusedError, NotTomlError, read_toml_file
from orchestrator.problems import REGISTER_MAP, Fields, listing, no_hint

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
MAX_READ = 125  # Modbus limit for one read-registers request
MAX_WRITE = 123  # and for one write-multiple-registers request
_ENTRY_KEYS = {"register", "type", "scale", "unit", "min", "max", "safe", "description"}
_TOP_KEYS = {"plc", "inputs", "outputs", "heartbeats", "fault", "lockstep", "description"}
_PLC_KEYS = {"device_id", "read", "word_order"}
_HEARTBEAT_KEYS = {"register", "type", "timeout_s", "description"}
_COUNTER_KEYS = {"register", "type", "description"}

DEFAULT_MAP = Path(__file__).with_name("data") / "paper_rig_map.toml"


class MapError(ValueError):
    """A register map with problems; the message lists every one, one per line."""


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
class Counter:
    """A lock-step counter register (uint16 or uint32, counting modulo its range)."""

    address: int
    type: str = "uint16"

    @property
    def size(self) -> int:
        return TYPES[self.type][1]

    @property
    def modulus(self) -> int:
        return int(TYPES[self.type][3]) + 1


@dataclass(frozen=True)
class Lockstep:
    """The lock-step pair: `cycle` (written by the gateway with its commands: how many it has
    sent) and `ack` (served by the PLC with its sensors: how many plant steps it has done)."""

    cycle: Counter
    ack: Counter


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
    lockstep: Lockstep | None = None

    @property
    def read_span(self) -> tuple[int, int]:
        """(first address, count) of the one read request."""
        spans = [(r.address, r.size) for r in self.inputs]
        spans.append((self.plc_heartbeat.address, self.plc_heartbeat.size))
        if self.lockstep is not None:
            spans.append((self.lockstep.ack.address, self.lockstep.ack.size))
        lo = min(a for a, _ in spans)
        return lo, max(a + n for a, n in spans) - lo

    @property
    def write_span(self) -> tuple[int, int]:
        """(first address, count) of the one write request."""
        spans = [(r.address, r.size) for r in self.outputs] + [(self.fault.address, 1)]
        if self.gateway_heartbeat is not None:
            spans.append((self.gateway_heartbeat.address, self.gateway_heartbeat.size))
        if self.lockstep is not None:
            spans.append((self.lockstep.cycle.address, self.lockstep.cycle.size))
        lo = min(a for a, _ in spans)
        return lo, max(a + n for a, n in spans) - lo

    def input(self, name: str) -> Register:
        return next(r for r in self.inputs if r.name == name)

    def output(self, name: str) -> Register:
        return next(r for r in self.outputs if r.name == name)


# ---- loading and validation --------------------------------------------------------------


#: a register map's size: the paper rig's (gateway/data/paper_rig_map.toml) is 5.9 KB
MAX_MAP_BYTES = 2**20


def load_map(path: Path | str) -> RegisterMap:
    """Load and validate a register map; MapError lists every problem (file + key)."""
    path = Path(path)
    try:
        raw = read_toml_file(path, MAX_MAP_BYTES)
    except FileRefusedError as exc:
        if exc.missing:
            raise MapError(f"{path}: no such register map") from None
        raise MapError(f"{path}: unreadable register map: {exc}") from None
    except NotTomlError as exc:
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
    top = Fields(raw, problems, style=REGISTER_MAP)
    top.keys(_TOP_KEYS, listing("expected one of"))
    plc = top.table("plc")
    plc.keys(_PLC_KEYS, no_hint)
    device_id = plc.integer("device_id", 1, 0, 255)
    read = plc.get("read", "holding")
    if read not in ("holding", "input"):
        plc.add("read", f"must be 'holding' or 'input', got {read!r}")
    order = plc.get("word_order", "big")
    if order not in ("big", "little"):
        plc.add("word_order", f"must be 'big' or 'little', got {order!r}")

    inputs = _entries(top, "inputs", output=False)
    outputs = _entries(top, "outputs", output=True)
    beats = top.table("heartbeats", required=True)
    beats.keys({"plc", "gateway"}, lambda key, allowed: " (expected plc, gateway)")
    plc_beat = _heartbeat(beats, "plc", required=True)
    gw_beat = _heartbeat(beats, "gateway", required=False)
    fault_table = top.table("fault", required=True)
    fault = _entry("fault", fault_table, output=True) if fault_table.data else None
    if fault is not None and fault.type not in ("uint16", "int16"):
        fault_table.add("type", f"must be uint16 or int16, got {fault.type!r}")
    lockstep = _lockstep(top) if "lockstep" in raw else None
    if not inputs and "inputs" in raw:
        top.add("inputs", "no input registers")
    if not outputs and "outputs" in raw:
        top.add("outputs", "no output registers")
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
        lockstep=lockstep,
    )


def _entries(top: Fields, section: str, output: bool) -> list[Register]:
    table = top.table(section, required=True)
    out = []
    for name, spec in table.data.items():
        entry = table.table(name)  # "<section>.<name>: must be a table" if it is not one
        if not isinstance(spec, dict):
            continue
        reg = _entry(name, entry, output)
        if reg is not None:
            out.append(reg)
    return out


def _optional_number(f: Fields, key: str) -> float | None:
    """A finite number if the key is there, else None."""
    return f.number(key) if key in f else None


def _entry(name: str, f: Fields, output: bool) -> Register | None:
    n0 = len(f.problems)
    f.keys(_ENTRY_KEYS)
    if not output and "safe" in f:
        f.add("safe", "only outputs have a safe value")
    address = f.integer("register", None, 0, 0xFFFF)
    typ = f.get("type")
    if typ is None:
        f.add("type", f"missing (one of {', '.join(TYPES)})")
    elif typ not in TYPES:
        f.add("type", f"unknown type {typ!r} (one of {', '.join(TYPES)})")
    scale = _optional_number(f, "scale")
    if scale is not None and scale == 0.0:
        f.add("scale", "must not be 0")
    unit = f.get("unit", "1")
    if unit not in UNITS:
        f.add("unit", f"unknown unit {unit!r} (one of {', '.join(UNITS)})")
        unit = "1"
    factor = UNITS[unit][1]
    lo, hi = _optional_number(f, "min"), _optional_number(f, "max")
    if lo is not None and hi is not None and not lo < hi:
        f.add(None, f"min {lo} must be below max {hi}")
    safe = _optional_number(f, "safe")
    if safe is not None and ((lo is not None and safe < lo) or (hi is not None and safe > hi)):
        f.add("safe", f"{safe} is outside [min, max]")
    if len(f.problems) > n0 or address is None or typ not in TYPES:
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


def _heartbeat(beats: Fields, key: str, required: bool) -> Heartbeat | None:
    spec = beats.get(key)
    if spec is None:
        if required:
            beats.add(key, f"missing table [{beats.at(key)}]")
        return None
    if not isinstance(spec, dict):
        beats.add(key, "must be a table")
        return None
    f = beats.table(key)
    n0 = len(f.problems)
    f.keys(_HEARTBEAT_KEYS)
    address = f.integer("register", None, 0, 0xFFFF)
    typ = f.get("type", "uint16")
    if typ not in ("uint16", "uint32"):
        f.add("type", f"a heartbeat counter is uint16 or uint32, got {typ!r}")
    timeout = f.number("timeout_s", positive=True) if "timeout_s" in f else None
    if key == "gateway" and "timeout_s" in f:
        f.add("timeout_s", "only the PLC's heartbeat is watched by the gateway")
    if len(f.problems) > n0 or address is None:
        return None
    return Heartbeat(address=address, type=typ, timeout_s=0.05 if timeout is None else timeout)


def _lockstep(top: Fields) -> Lockstep | None:
    """[lockstep]: its `cycle` and `ack` counters, both required."""
    table = top.table("lockstep")
    table.keys({"cycle", "ack", "description"}, lambda key, allowed: " (expected cycle, ack)")
    cycle, ack = _counter(table, "cycle"), _counter(table, "ack")
    return None if cycle is None or ack is None else Lockstep(cycle=cycle, ack=ack)


def _counter(table: Fields, key: str) -> Counter | None:
    spec = table.get(key)
    if not isinstance(spec, dict):
        table.add(key, f"missing table [{table.at(key)}]" if spec is None else "must be a table")
        return None
    f = table.table(key)
    n0 = len(f.problems)
    f.keys(_COUNTER_KEYS)
    address = f.integer("register", None, 0, 0xFFFF)
    typ = f.get("type", "uint16")
    if typ not in ("uint16", "uint32"):
        f.add("type", f"a lock-step counter is uint16 or uint32, got {typ!r}")
    if len(f.problems) > n0 or address is None:
        return None
    return Counter(address=address, type=typ)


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
    if m.lockstep is not None:
        named.append(("lockstep.ack", m.lockstep.ack.address, m.lockstep.ack.size))
        named.append(("lockstep.cycle", m.lockstep.cycle.address, m.lockstep.cycle.size))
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
    if m.lockstep is not None:
        written.append((m.lockstep.cycle.address, m.lockstep.cycle.size))
    covered = {a for address, size in written for a in range(address, address + size)}
    gaps = [a for a in range(lo, lo + count) if a not in covered]
    if gaps:
        problems.append(
            f"outputs: the outputs, fault and heartbeats.gateway must be contiguous for one "
            f"write; nothing is mapped at register(s) {', '.join(map(str, gaps[:8]))}"
        )
    read_lo, read_n = m.read_span
    for where, address, _ in named:
        if where.startswith(("outputs.", "fault", "heartbeats.gateway", "lockstep.cycle")) and (
            read_lo <= address < read_lo + read_n
        ):
            problems.append(
                f"{where}.register: {address} lies inside the read block "
                f"{read_lo}..{read_lo + read_n - 1} (keep commands and sensors apart)"
            )
