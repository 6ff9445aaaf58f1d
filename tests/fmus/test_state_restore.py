"""Restoring an FMU state is checked like the instance's own life.

A serialized FMU state is bytes from outside the FMU: an attacker who can write them could
patch a pretension to -500 N and have the controller command -485 N with fault 0. Each test
here takes a real state through FMPy (getFMUstate, serializeFMUstate), patches one value at
its byte offset, and feeds it back: fmi2DeSerializeFMUstate (the bytes) and fmi2SetFMUstate
(a state in memory, patched in place) must refuse it with fmi2Error and a log line naming the
value, and the instance must keep its state: its next doStep commands inside the band it had.

The byte offsets come from the C layout of SavedState in fmus/common/model_core.c
(magic[18], guid[39], unsigned state, then ModelValues: real[N], integer[N], time); the
layout is confirmed against the real blob (its size, the magic, and a distinctive value found
at the offset of the variable it should hold) before any patch is made.
"""

from __future__ import annotations

import ctypes
import math
import struct

import pytest
from fmpy.fmi1 import FMICallException

MAGIC = b"mtaps-fmu-state-1\x00"
GUID_BYTES = 39  # "{8-4-4-4-12}" and its NUL
STATE_OFFSET = 60  # after magic and guid (57 bytes), aligned to 4
REAL_OFFSET = 64  # ModelValues, aligned to 8
ST_STEP = 4

# The rig's bands (every FMU's defaults): F_s +- delta per tagline.
F_S = (30.0, 25.0, 25.0, 30.0)
DELTA = (15.0, 12.0, 12.0, 15.0)
CMD = [f"tension_cmd_{j}" for j in range(1, 5)]
# A distinctive pretension for tagline 1, so its bytes can be found in the blob.
F_S_1 = 30.123


class Layout:
    """Byte offsets of SavedState for one FMU with n variables (value references 0..n-1)."""

    def __init__(self, fmu) -> None:
        self.fmu = fmu
        self.n = len(fmu.md.modelVariables)
        self.integer = REAL_OFFSET + 8 * self.n
        self.time = -(-(self.integer + 4 * self.n) // 8) * 8
        self.size = self.time + 8

    def offset(self, name: str) -> tuple[int, str]:
        vr = self.fmu.vr[name]
        if self.fmu.types[name] == "Integer":
            return self.integer + 4 * vr, "<i"
        return REAL_OFFSET + 8 * vr, "<d"

    def read(self, blob: bytes, name: str) -> float:
        off, fmt = self.offset(name)
        return struct.unpack_from(fmt, blob, off)[0]

    def patch(self, blob: bytes, name: str, value: float) -> bytes:
        off, fmt = self.offset(name)
        out = bytearray(blob)
        struct.pack_into(fmt, out, off, int(value) if fmt == "<i" else value)
        return bytes(out)


def _controller_inputs() -> dict[str, float]:
    return {
        "hoist_length": 1.2,
        "theta1": 0.05,
        "theta1_dot": 0.3,
        "psi1_dot": -0.2,
        **{f"tension_meas_{j}": 28.0 for j in range(1, 5)},
    }


def _positioner_inputs() -> dict[str, float]:
    return {"theta1": 0.01, "psi1": -0.01, **{f"tension_meas_{j}": 28.0 for j in range(1, 5)}}


SETUPS = {
    "MtapsController": ({"F_s_1": F_S_1}, _controller_inputs),
    "MtapsPositioner": ({"F_s_1": F_S_1}, _positioner_inputs),
    "ShipMotion": ({}, dict),
}


def running(fmu_dir, open_fmu, model: str, instance: str = "test", steps: int = 30):
    """An initialised FMU stepped `steps` times with credible inputs."""
    params, inputs = SETUPS[model]
    fmu = open_fmu(fmu_dir / f"{model}.fmu", instance).initialize(params)
    fmu.set(**inputs())
    for k in range(steps):
        fmu.slave.doStep(k * 0.01, 0.01)
    return fmu


def real_state(fmu) -> tuple[bytes, Layout]:
    """The serialized state of a running FMU, its layout checked against the bytes."""
    state = fmu.slave.getFMUstate()
    blob = bytes(fmu.slave.serializeFMUstate(state))
    fmu.slave.freeFMUstate(state)
    lay = Layout(fmu)
    assert len(blob) == lay.size
    assert blob[: len(MAGIC)] == MAGIC
    assert blob[len(MAGIC) : len(MAGIC) + GUID_BYTES] == fmu.md.guid.encode() + b"\x00"
    assert struct.unpack_from("<I", blob, STATE_OFFSET)[0] == ST_STEP
    assert struct.unpack_from("<d", blob, lay.time)[0] == pytest.approx(0.3)
    if "F_s_1" in fmu.vr:
        assert lay.read(blob, "F_s_1") == F_S_1  # the distinctive value, where it should be
    return blob, lay


def in_band(fmu) -> bool:
    bands = [(F_S_1 if j == 0 else f) for j, f in enumerate(F_S)]
    return all(f - d <= c <= f + d for c, f, d in zip(fmu.get(*CMD), bands, DELTA, strict=True))


def refused_by_deserialize(fmu, blob: bytes, *words: str) -> None:
    fmu.log.clear()
    with pytest.raises(FMICallException):
        fmu.slave.deSerializeFMUstate(blob)
    text = fmu.messages()
    assert "fmi2DeSerializeFMUstate" in text
    assert "state refused" in text or "not a state" in text
    for w in words:
        assert w in text


def refused_by_set(fmu, blob: bytes, lay: Layout, name: str, value: float, *words: str) -> None:
    """Deserialize the good blob, patch the state in the FMU's memory, then set it."""
    state = fmu.slave.deSerializeFMUstate(blob)
    off, fmt = lay.offset(name)
    raw = struct.pack(fmt, int(value) if fmt == "<i" else value)
    ctypes.memmove(ctypes.c_void_p(state.value + off), raw, len(raw))
    fmu.log.clear()
    with pytest.raises(FMICallException):
        fmu.slave.setFMUstate(state)
    fmu.slave.freeFMUstate(state)
    text = fmu.messages()
    assert "fmi2SetFMUstate: state refused" in text
    for w in words:
        assert w in text


# ---- the case: F_s_1 = -500 -------------------------------------------------------


@pytest.mark.parametrize("model", ["MtapsController", "MtapsPositioner"])
def test_patched_pretension_is_refused_and_the_band_holds(fmu_dir, open_fmu, model):
    fmu = running(fmu_dir, open_fmu, model)
    blob, lay = real_state(fmu)
    before = fmu.get(*CMD)
    assert in_band(fmu)
    bad = lay.patch(blob, "F_s_1", -500.0)
    refused_by_deserialize(fmu, bad, "'F_s_1' = -500")
    refused_by_set(fmu, blob, lay, "F_s_1", -500.0, "'F_s_1' = -500")
    # the instance kept its state: same commands, F_s_1 unchanged, and the next step is in band
    assert fmu.get(*CMD) == before and fmu.get("F_s_1") == [F_S_1]
    fmu.slave.doStep(0.3, 0.01)
    assert fmu.get("fault") == [0] and in_band(fmu)
    # the unpatched state is still accepted (the check refuses what is wrong, not everything)
    good = fmu.slave.deSerializeFMUstate(blob)
    fmu.slave.setFMUstate(good)
    fmu.slave.freeFMUstate(good)
    assert fmu.get(*CMD) == before


# ---- each rule of the check ----------------------------------------------------------------


CASES = [
    # model, variable, value, words in the log line
    ("MtapsController", "K", math.nan, ("parameter 'K' = nan",)),
    ("MtapsController", "B", -1.0, ("parameter 'B' = -1",)),
    ("MtapsController", "mode", 7, ("parameter 'mode' = 7",)),
    ("MtapsController", "delta_1", 14.0, ("fixed parameter 'delta_1'", "differs")),
    ("MtapsController", "transfer_s", 11.0, ("parameter 'transfer_s' = 11",)),
    ("MtapsController", "transfer_left", -1.0, ("transfer_left must be in",)),
    ("MtapsController", "transfer_left", math.inf, ("local variable 'transfer_left'",)),
    ("MtapsController", "last_cmd[1]", 1000.0, ("last_cmd must be inside the tension bands",)),
    ("MtapsController", "last_fault", 3, ("last_fault must be 0 or 1",)),
    ("MtapsPositioner", "nx", 40, ("fixed parameter 'nx'",)),
    ("MtapsPositioner", "x[3]", math.nan, ("local variable 'x[3]' = nan",)),
    ("MtapsPositioner", "Ac[2,5]", math.inf, ("parameter 'Ac[2,5]' = inf",)),
    ("MtapsPositioner", "Cc[1,1]", 0.5, ("fixed parameter 'Cc[1,1]'",)),
    ("MtapsPositioner", "fault", 2, ("fault must be 0 or 1",)),
    ("MtapsPositioner", "sample_time", 0.0, ("parameter 'sample_time' = 0",)),
    ("ShipMotion", "roll_amplitude", math.nan, ("parameter 'roll_amplitude' = nan",)),
    ("ShipMotion", "roll_period", 0.02, ("fixed parameter 'roll_period'",)),
]


@pytest.mark.parametrize("model,name,value,words", CASES)
def test_every_rule_refuses_a_patched_state(fmu_dir, open_fmu, model, name, value, words):
    fmu = running(fmu_dir, open_fmu, model)
    blob, lay = real_state(fmu)
    refused_by_deserialize(fmu, lay.patch(blob, name, value), *words)
    refused_by_set(fmu, blob, lay, name, value, *words)
    fmu.slave.doStep(0.3, 0.01)  # still steps, from its own state
    if model != "ShipMotion":
        assert fmu.get("fault") == [0] and in_band(fmu)


def test_model_relations_are_checked_for_a_state_past_initialization(fmu_dir, open_fmu):
    """A fresh instance (not yet initialised) may take other fixed parameters from a state, as
    fmi2SetReal lets it, but a state past initialization must pass model_check_parameters, as
    fmi2ExitInitializationMode would: delta_1 = 40 > F_s_1 is a band reaching below zero
    (delta_j >= F_s_j is refused)."""
    fmu = running(fmu_dir, open_fmu, "MtapsController")
    blob, lay = real_state(fmu)
    fresh = open_fmu(fmu_dir / "MtapsController.fmu", "fresh").instantiate()
    refused_by_deserialize(fresh, lay.patch(blob, "delta_1", 40.0), "delta_1 >= F_s_1")
    ok = fresh.slave.deSerializeFMUstate(lay.patch(blob, "delta_1", 14.0))  # consistent: fine
    fresh.slave.setFMUstate(ok)
    fresh.slave.freeFMUstate(ok)
    assert fresh.get("delta_1") == [14.0]
    ship = running(fmu_dir, open_fmu, "ShipMotion", "ship")
    sblob, slay = real_state(ship)
    other = open_fmu(fmu_dir / "ShipMotion.fmu", "other").instantiate()
    refused_by_deserialize(other, slay.patch(sblob, "roll_period", -1.0), "'roll_period' = -1")


@pytest.mark.parametrize(
    "where,patch,words",
    [
        ("magic", lambda b, lay: b"x" + b[1:], ("not a state",)),
        ("guid", lambda b, lay: b[:19] + b"x" + b[20:], ("not a state",)),
        ("machine state", lambda b, lay: b[:60] + struct.pack("<I", 6) + b[64:], ("not a state",)),
        ("time", lambda b, lay: b[: lay.time] + struct.pack("<d", math.inf), ("time inf",)),
        ("short", lambda b, lay: b[:-8], ("bytes is not a state",)),
        ("long", lambda b, lay: b + b"\x00" * 8, ("bytes is not a state",)),
    ],
)
def test_structure_of_the_bytes_is_checked(fmu_dir, open_fmu, where, patch, words):
    fmu = running(fmu_dir, open_fmu, "MtapsController")
    blob, lay = real_state(fmu)
    refused_by_deserialize(fmu, patch(blob, lay), *words)
    fmu.slave.doStep(0.3, 0.01)
    assert fmu.get("fault") == [0] and in_band(fmu)


def test_a_state_from_the_other_model_is_refused(fmu_dir, open_fmu):
    pos = running(fmu_dir, open_fmu, "MtapsPositioner", "pos")
    blob, _ = real_state(pos)
    ctrl = running(fmu_dir, open_fmu, "MtapsController", "ctrl")
    refused_by_deserialize(ctrl, blob, "bytes is not a state")  # other size
    ship = running(fmu_dir, open_fmu, "ShipMotion", "ship")
    sblob, _ = real_state(ship)
    other_guid = b"{" + b"0" * 36 + b"}"  # a ShipMotion state of another build
    refused_by_deserialize(ship, sblob[:18] + other_guid + sblob[56:], "not a state")
