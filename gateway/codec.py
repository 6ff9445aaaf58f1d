"""Conversion between the PLC's register blocks and SI values, for one register map
(gateway.regmap): the one read block (inputs and the PLC heartbeat) and the one write block
(outputs, fault bits, gateway heartbeat), with the lock-step counters when the map has them
(the PLC's `ack` in the read block, the gateway's `cycle` in the write block).

PlcError is defined here, the lowest layer that raises it (a block that does not fit the map);
gateway.modbus raises it for every failed exchange and is where the gateway imports it from.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from gateway.regmap import TYPES, Counter, Heartbeat, Register, RegisterMap

_FLOAT32_MAX = 3.4028234663852886e38


class PlcError(RuntimeError):
    """A failed, refused or malformed Modbus exchange (no connection, timeout, exception
    response, a reply that is not the exact answer to the request); one line."""


class Codec:
    """Precompiled conversion between register lists and SI values for one map."""

    def __init__(self, regmap: RegisterMap) -> None:
        self.map = regmap
        self.read_address, self.read_count = regmap.read_span
        self.write_address, self.write_count = regmap.write_span
        self._little = regmap.word_order == "little"

    def decode(self, regs: list[int], reg: Register | Heartbeat | Counter, base: int) -> float:
        """The value of `reg` (SI; a heartbeat's or counter's raw count) from a block read at
        `base`."""
        i = reg.address - base
        code, size = TYPES[reg.type][0], TYPES[reg.type][1]
        if size == 1:
            raw = struct.unpack(">" + code, struct.pack(">H", regs[i]))[0]
        else:
            hi, lo = (regs[i + 1], regs[i]) if self._little else (regs[i], regs[i + 1])
            raw = struct.unpack(">" + code, struct.pack(">HH", hi, lo))[0]
        if isinstance(reg, Heartbeat | Counter):
            return float(raw)
        return raw * reg.factor

    def encode_into(
        self, regs: list[int], reg: Register | Heartbeat | Counter, base: int, value: float
    ) -> None:
        """Write `value` (SI; a heartbeat's or counter's raw count) into a block starting at
        `base`.
        Integers saturate at their type's range (never wrap); a heartbeat counts modulo its
        range; NaN encodes as float32 NaN (0 in an integer register)."""
        code, size, lo, hi = TYPES[reg.type]
        raw: float | int
        if isinstance(reg, Heartbeat | Counter):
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

    def read_ack(self, regs: Sequence[int]) -> int | None:
        """The PLC's lock-step `ack` count from a read block (None: the map has none). The
        block must have passed `read_inputs`' checks."""
        lockstep = self.map.lockstep
        if lockstep is None:
            return None
        return int(self.decode(list(regs), lockstep.ack, self.read_address))

    def write_block(
        self, values: dict[str, float], fault: int, heartbeat: int, cycle: int = 0
    ) -> list[int]:
        """One write block: every output (SI), the fault bits, the gateway heartbeat and, if
        the map has one, the lock-step `cycle` count."""
        base = self.write_address
        regs = [0] * self.write_count
        for r in self.map.outputs:
            self.encode_into(regs, r, base, values[r.name])
        self.encode_into(regs, self.map.fault, base, float(fault))
        if self.map.gateway_heartbeat is not None:
            self.encode_into(regs, self.map.gateway_heartbeat, base, float(heartbeat))
        if self.map.lockstep is not None:
            self.encode_into(regs, self.map.lockstep.cycle, base, float(cycle))
        return regs
