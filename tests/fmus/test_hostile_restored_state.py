"""A restored FMU state never brings values the model did not compute.

test_state_restore.py patches one value of a real state; here the patch is the machine state
itself. A state that claims the Error state (an instance that failed) carries outputs the
model never recomputes there: restored, it would report whatever its bytes say (tension
commands of +-1e6 N, far outside every band). It is refused like any other bad state, by
fmi2DeSerializeFMUstate and fmi2SetFMUstate, with one log line, and the instance keeps its
state. A Terminated state may be restored, but its outputs come from the model, not from the
bytes.
"""

from __future__ import annotations

import ctypes
import struct

import pytest
from fmpy.fmi1 import FMICallException

from tests.fmus.test_fmi3 import Slave
from tests.fmus.test_state_restore import (
    CMD,
    STATE_OFFSET,
    in_band,
    real_state,
    refused_by_deserialize,
    running,
)

ST_TERMINATED = 8
ST_ERROR = 16
MODELS = ("MtapsController", "MtapsPositioner")


def _forged(blob: bytes, lay, machine_state: int, command: float) -> bytes:
    """`blob` in `machine_state` with every tension command at +-`command`."""
    out = bytearray(blob)
    struct.pack_into("<I", out, STATE_OFFSET, machine_state)
    for j, name in enumerate(CMD):
        off, fmt = lay.offset(name)
        struct.pack_into(fmt, out, off, command if j % 2 == 0 else -command)
    return bytes(out)


@pytest.mark.parametrize("model", MODELS)
def test_a_state_claiming_the_error_state_is_refused(fmu_dir, open_fmu, model):
    fmu = running(fmu_dir, open_fmu, model)
    blob, lay = real_state(fmu)
    before = fmu.get(*CMD)
    bad = _forged(blob, lay, ST_ERROR, 1e6)
    refused_by_deserialize(fmu, bad, "Error state")
    # fmi2SetFMUstate: the good state deserialized, its machine state patched in memory
    state = fmu.slave.deSerializeFMUstate(blob)
    ctypes.memmove(ctypes.c_void_p(state.value), bad, len(bad))
    fmu.log.clear()
    with pytest.raises(FMICallException):
        fmu.slave.setFMUstate(state)
    fmu.slave.freeFMUstate(state)
    text = fmu.messages()
    assert "fmi2SetFMUstate: state refused" in text and "Error state" in text
    assert len(fmu.log) == 1, text
    # the instance kept its state and steps inside its bands
    assert fmu.get(*CMD) == before
    fmu.slave.doStep(0.3, 0.01)
    assert fmu.get("fault") == [0] and in_band(fmu)


@pytest.mark.parametrize("model", MODELS)
def test_a_terminated_state_reports_the_models_outputs_not_its_bytes(fmu_dir, open_fmu, model):
    fmu = running(fmu_dir, open_fmu, model)
    blob, lay = real_state(fmu)
    assert in_band(fmu)
    state = fmu.slave.deSerializeFMUstate(_forged(blob, lay, ST_TERMINATED, 1e6))
    fmu.slave.setFMUstate(state)
    fmu.slave.freeFMUstate(state)
    assert in_band(fmu), fmu.get(*CMD)


@pytest.mark.parametrize("model", MODELS)
def test_fmi3_refuses_a_state_claiming_the_error_state(fmu3_dir, model):
    """The same rule through the FMI 3.0 layer (one core serves both)."""
    s = Slave(fmu3_dir / f"{model}.fmu").initialize({})
    try:
        for k in range(5):
            s.step(k * 0.01, 0.01)
        state = s.slave.getFMUState()
        blob = bytearray(s.slave.serializeFMUState(state))
        s.slave.freeFMUState(state)
        assert struct.unpack_from("<I", blob, STATE_OFFSET)[0] == 4  # Step mode, as saved
        struct.pack_into("<I", blob, STATE_OFFSET, ST_ERROR)
        s.log.clear()
        with pytest.raises(FMICallException):
            s.slave.deserializeFMUState(bytes(blob))
        text = s.messages()
        assert "fmi3DeserializeFMUState: state refused" in text and "fmi3Reset" in text
        assert len(s.log) == 1, text
        s.step(0.05, 0.01)  # the instance lives on in its own state
    finally:
        s.close()
