"""The gateway's watchdog as a pure decision: readings, heartbeat and FMU health in, fault bits
and commands out. No I/O and no clock of its own (times are passed in), so every rule is
unit-tested directly (tests/unit/test_watchdog.py) and the loop only moves data.

Per cycle the loop calls `check` before stepping the FMU (the FMU is stepped only if it returns
0) and `decide` after. The rules:

- fault bits (FAULT_BITS) from the cycle's reading (none: `read_failed`), the PLC heartbeat
  (unchanged for `heartbeat_timeout`: `heartbeat_stale`), each input (non-finite, outside the
  map's min/max), what the loop reports (`write_failed`) and the FMU (an error, its own
  `fault` output, a non-finite command);
- any fault bit commands the safe pretensions, in the same cycle: (fault & ~WARNINGS) != 0
  <=> safe commands;
- `overrun` (the loop's previous cycle, or this one's start, was more than a period late) is a
  warning bit (WARNINGS): written with the commands, it commands nothing. By the time it can
  be written the stall is over and this cycle's inputs are fresh, so the safe pretensions then
  would only add a step to the swing (up to 14 N on a tagline at the positioner's operating
  point) after the fact; the stall itself is the PLC's to catch, by the gateway heartbeat;
- after a fault, `recover_cycles` healthy cycles hold the safe state (bit `recovering`) while
  the FMU steps again;
- then the hand-back: each command ramps linearly from its safe value to the FMU's (clamped)
  command over `handback_s`, with fault 0. A new fault during the ramp commands the safe state
  at once, and the next hand-back starts from it again. The ramp is skipped when only the
  FMU's own `fault` output caused the episode: the controller FMU then commands F_s itself
  and ramps back to its law on its own, so a second ramp here would only slow that one down;
- every command is clamped to its band [lo, hi]; a ramp value is a convex combination of two
  in-band values, so it is in band too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from gateway.regmap import Register

FAULT_BITS: dict[str, int] = {
    "heartbeat_stale": 1,
    "read_failed": 2,
    "write_failed": 4,
    "non_finite_input": 8,
    "input_out_of_range": 16,
    "fmu_error": 32,
    "fmu_fault": 64,
    "non_finite_output": 128,
    "recovering": 256,
    "stopped": 512,
    "overrun": 1024,
}
B = FAULT_BITS
#: episodes caused only by these are handed back without the gateway's ramp (see module doc)
_NO_RAMP = B["fmu_fault"] | B["recovering"]
#: bits that report, and command nothing (see the module doc)
WARNINGS = B["overrun"]


def describe_fault(bits: int) -> str:
    """'read_failed+recovering', or 'healthy' for 0."""
    return "+".join(name for name, bit in FAULT_BITS.items() if bits & bit) or "healthy"


@dataclass(frozen=True)
class OutputSpec:
    """A command the gateway writes: its register, clamp band (SI) and safe value."""

    register: Register
    lo: float
    hi: float
    safe: float


class Watchdog:
    """The fault and command decision of one gateway (see the module doc)."""

    def __init__(
        self,
        inputs: Sequence[Register],
        specs: Sequence[OutputSpec],
        heartbeat_timeout: float,
        recover_cycles: int = 3,
        handback_s: float = 2.0,
    ) -> None:
        if not handback_s >= 0:
            raise ValueError(f"handback_s must be >= 0, got {handback_s}")
        self.inputs = list(inputs)
        self.specs = list(specs)
        self.names = [s.register.name for s in specs]
        self.safe = [s.safe for s in specs]
        self.heartbeat_timeout = heartbeat_timeout
        self.recover_cycles = recover_cycles
        self.handback_s = handback_s
        self._beat: int | None = None
        self._beat_time = -math.inf
        self._streak = 0
        self._cause = B["read_failed"]  # the start is a hand-back from the safe state too
        self._ramp_start: float | None = None
        self._t_prev = -math.inf  # slot time of the previous decision
        self.weight = 0.0  # share of the FMU's command in the last commands (1: all of it)
        self.clamped = 0
        self.handbacks = 0  # ramps started

    def new_connection(self) -> None:
        """A fresh connection must see the PLC heartbeat move again before it counts."""
        self._beat = None

    def check(
        self,
        now: float,
        values: Mapping[str, float] | None,
        beat: int | None,
        fmu_ok: bool,
        extra: int = 0,
    ) -> int:
        """Fault bits known before the FMU step: `values` and `beat` from this cycle's read
        (None: it failed), read at monotonic time `now`; `extra`: fault bits the loop raises
        (write_failed). The FMU is stepped only if this is 0."""
        bits = extra & ~WARNINGS
        if values is None or beat is None:
            bits |= B["read_failed"]
        else:
            if beat != self._beat:
                if self._beat is not None:
                    self._beat_time = now
                self._beat = beat
            if now - self._beat_time > self.heartbeat_timeout:
                bits |= B["heartbeat_stale"]
            for reg in self.inputs:
                v = values.get(reg.name, math.nan)
                if not math.isfinite(v):
                    bits |= B["non_finite_input"]
                elif (reg.min is not None and v < reg.min) or (reg.max is not None and v > reg.max):
                    bits |= B["input_out_of_range"]
        if not fmu_ok:
            bits |= B["fmu_error"]
        return bits

    def decide(
        self, t: float, bits: int, out: Mapping[str, float] | None, overrun: bool = False
    ) -> tuple[int, list[float]]:
        """The cycle's fault bits and commands, at slot time `t`: `bits` from `check`, `out`
        the FMU's outputs (None if it was not stepped, or its step failed); `overrun` adds
        that warning bit to the result and changes nothing else."""
        bits, commands = self._decide(t, bits & ~WARNINGS, out)
        return (bits | B["overrun"] if overrun else bits), commands

    def _decide(
        self, t: float, bits: int, out: Mapping[str, float] | None
    ) -> tuple[int, list[float]]:
        t_prev, self._t_prev = self._t_prev, t
        if bits == 0:
            if out is None:
                bits |= B["fmu_error"]
            else:
                if out.get("fault", 0.0):
                    bits |= B["fmu_fault"]
                if not all(math.isfinite(out.get(n, math.nan)) for n in self.names):
                    bits |= B["non_finite_output"]
        if bits:
            self._streak = 0
            self._cause |= bits
            self._ramp_start = None
            self.weight = 0.0
            return bits, list(self.safe)
        self._streak += 1
        if self._streak <= self.recover_cycles:
            self.weight = 0.0
            return B["recovering"], list(self.safe)
        assert out is not None
        if self._cause:  # the first commanding cycle after an episode
            if self._cause & ~_NO_RAMP and self.handback_s > 0:
                # from the last safe cycle: this one already moves towards the FMU's command
                self._ramp_start = t_prev if math.isfinite(t_prev) else t
                self.handbacks += 1
            self._cause = 0
        w = 1.0
        if self._ramp_start is not None:
            w = min(1.0, (t - self._ramp_start) / self.handback_s)
            if w >= 1.0:
                self._ramp_start = None
        self.weight = w
        commands = []
        for s in self.specs:
            v = out[s.register.name]
            c = min(s.hi, max(s.lo, v))
            if c != v:
                self.clamped += 1
            commands.append(min(s.hi, max(s.lo, s.safe + w * (c - s.safe))))
        return 0, commands
