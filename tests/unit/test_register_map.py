"""Register maps: the shipped map, validation that lists every problem, encoding, binding to
the controller FMU's variables and bands, addresses and fault injections."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest

from gateway.codec import Codec
from gateway.loop import FAULT_BITS, bind_map, describe_fault
from gateway.modbus import parse_address
from gateway.regmap import DEFAULT_MAP, MapError, load_map
from gateway.virtual_rig import parse_injection

MINIMAL = """
[heartbeats.plc]
register = 0
type = "uint16"
[fault]
register = 10
type = "uint16"
[inputs.theta1]
register = 2
type = "float32"
unit = "deg"
min = -30
max = 30
[inputs.tension_meas_1]
register = 4
type = "int16"
scale = 0.1
unit = "N"
[outputs.tension_cmd_1]
register = 11
type = "float32"
unit = "N"
"""

FMU_INPUTS = {"theta1": "rad", "tension_meas_1": "N"}
FMU_OUTPUTS = {"tension_cmd_1": "N", "fault": ""}
FMU_PARAMS = {"F_s_1": 30.0, "delta_1": 15.0}


def write(tmp_path: Path, text: str, name: str = "map.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_shipped_map_loads_and_fits_one_read_and_one_write():
    m = load_map(DEFAULT_MAP)
    assert m.read_span == (0, 37)  # the lock-step ack at 36
    assert m.write_span == (100, 11)  # the lock-step cycle at 110
    assert (m.lockstep.ack.address, m.lockstep.cycle.address) == (36, 110)
    assert {r.name for r in m.inputs} >= {"theta1", "psi1", "tension_meas_4", "hoist_length"}
    assert [r.name for r in m.outputs] == [f"tension_cmd_{j}" for j in range(1, 5)]
    theta1 = m.input("theta1")
    assert theta1.unit == "deg" and theta1.max == pytest.approx(math.radians(45.0))


def test_shipped_map_has_the_crane_base_imu_in_degrees():
    """Ship roll, pitch and rates: deg and deg/s at the PLC, SI (rad, rad/s) after the map."""
    m = load_map(DEFAULT_MAP)
    for name, unit, limit in (
        ("roll", "deg", 30.0),
        ("pitch", "deg", 30.0),
        ("roll_dot", "deg/s", 100.0),
        ("pitch_dot", "deg/s", 100.0),
    ):
        reg = m.input(name)
        assert (reg.unit, reg.type) == (unit, "float32")
        assert reg.si_unit == ("rad" if unit == "deg" else "rad/s")
        assert (reg.min, reg.max) == pytest.approx((-math.radians(limit), math.radians(limit)))
    c = Codec(m)
    regs = [0] * c.read_count
    c.encode_into(regs, m.input("pitch_dot"), c.read_address, math.radians(2.5))
    # the PLC holds degrees per second: the float32 in the registers is 2.5
    i = m.input("pitch_dot").address - c.read_address
    assert struct.unpack(">f", struct.pack(">HH", *regs[i : i + 2]))[0] == pytest.approx(2.5)
    assert c.read_inputs(regs)[0]["pitch_dot"] == pytest.approx(math.radians(2.5), rel=1e-6)


def _spec_ports(model: str) -> tuple[dict[str, str], dict[str, str], dict[str, float | None]]:
    """Inputs, outputs (name -> unit) and parameter start values of a controller FMU's spec."""
    from fmus.build import FMUS_DIR
    from fmus.spec import load_spec

    spec = load_spec(FMUS_DIR / model / "variables.toml")
    ins = {v.name: v.unit or "" for v in spec.variables if v.causality == "input"}
    outs = {v.name: v.unit or "" for v in spec.variables if v.causality == "output"}
    params = {
        v.name: None if v.start is None else float(v.start)
        for v in spec.variables
        if v.causality == "parameter"
    }
    return ins, outs, params


@pytest.mark.parametrize("model", ["controller", "positioner"])
def test_one_map_fits_both_controller_fmus(model):
    """The shipped map binds to MtapsController and MtapsPositioner (their specs): every FMU
    input has a register, units agree, every command gets its band and safe value."""
    from fmus.build import FMUS_DIR

    if not (FMUS_DIR / model / "variables.toml").is_file():
        pytest.fail(f"fmus/{model}/variables.toml missing")
    ins, outs, params = _spec_ports(model)
    assert {"roll", "pitch", "roll_dot", "pitch_dot"} <= set(ins)
    specs, problems, warnings = bind_map(load_map(DEFAULT_MAP), ins, outs, params)
    assert problems == []
    assert [s.register.name for s in specs] == [f"tension_cmd_{j}" for j in range(1, 5)]
    for s in specs:
        j = s.register.name.removeprefix("tension_cmd_")
        fs, delta = params[f"F_s_{j}"], params[f"delta_{j}"]
        u0 = params.get(f"u0[{j}]")  # the positioner's safe command is clamp(u0)
        own = fs if u0 is None else min(max(u0, fs - delta), fs + delta)
        assert (s.lo, s.hi, s.safe) == (fs - delta, fs + delta, own)
    watched_only = {w.split("'")[1] for w in warnings}
    assert watched_only == set(r.name for r in load_map(DEFAULT_MAP).inputs) - set(ins)


def test_codec_round_trip_and_units(tmp_path):
    m = load_map(write(tmp_path, MINIMAL))
    c = Codec(m)
    regs = [0] * c.read_count
    c.encode_into(regs, m.input("theta1"), c.read_address, math.radians(12.5))
    c.encode_into(regs, m.input("tension_meas_1"), c.read_address, 31.27)
    c.encode_into(regs, m.plc_heartbeat, c.read_address, 70000.0)
    values, beat = c.read_inputs(regs)
    assert values["theta1"] == pytest.approx(math.radians(12.5), rel=1e-6)
    assert values["tension_meas_1"] == pytest.approx(31.3)  # int16 in 0.1 N counts
    assert beat == 70000 % 65536
    block = c.write_block({"tension_cmd_1": 31.5}, FAULT_BITS["read_failed"], 5)
    assert block[0] == FAULT_BITS["read_failed"]
    assert block[1:3] == list(struct.unpack(">HH", struct.pack(">f", 31.5)))


def test_float32_nan_is_the_quiet_nan_pattern(tmp_path):
    m = load_map(write(tmp_path, MINIMAL))
    c = Codec(m)
    regs = [0] * c.read_count
    c.encode_into(regs, m.input("theta1"), 0, math.nan)
    assert regs[2:4] == [0x7FC0, 0x0000]
    assert math.isnan(c.read_inputs(regs)[0]["theta1"])
    c.encode_into(regs, m.input("theta1"), 0, 1e300)  # beyond float32: inf, not an error
    assert c.read_inputs(regs)[0]["theta1"] == math.inf


def test_integers_saturate_instead_of_wrapping(tmp_path):
    m = load_map(write(tmp_path, MINIMAL))
    c = Codec(m)
    regs = [0] * c.read_count
    c.encode_into(regs, m.input("tension_meas_1"), 0, 1e6)
    assert c.read_inputs(regs)[0]["tension_meas_1"] == pytest.approx(3276.7)


def test_little_word_order(tmp_path):
    m = load_map(write(tmp_path, '[plc]\nword_order = "little"\n' + MINIMAL))
    c = Codec(m)
    regs = [0] * c.read_count
    c.encode_into(regs, m.input("theta1"), 0, math.nan)
    assert regs[2:4] == [0x0000, 0x7FC0]


def test_every_problem_is_listed_with_file_and_key(tmp_path):
    text = (
        MINIMAL.replace("register = 4\n", "register = 3\n").replace(  # overlaps theta1 (2..3)
            "register = 11", "register = 12"
        )  # gap at 11 in the write block
        + '\n[inputs.psi1]\ntype = "float64"\nregister = -1\ncolour = "red"\nunit = "furlong"\n'
        + "[bogus]\n"
    )
    path = write(tmp_path, text)
    with pytest.raises(MapError) as err:
        load_map(path)
    lines = str(err.value).splitlines()
    assert all(line.startswith(f"{path}: ") for line in lines)
    text = str(err.value)
    for expected in (
        "bogus: unknown key",
        "inputs.psi1.unit: unknown unit 'furlong'",
        "inputs.psi1.type: unknown type 'float64'",
        "inputs.psi1.register: must be an integer",
        "inputs.psi1.colour: unknown key",
        "inputs.tension_meas_1.register: register 3 is already used by inputs.theta1",
        "must be contiguous",
    ):
        assert expected in text, text
    assert len(lines) >= 7


def test_missing_sections_and_bad_values(tmp_path):
    path = write(tmp_path, '[inputs.theta1]\nregister = 0\ntype = "float32"\nmin = 5\nmax = 1\n')
    with pytest.raises(MapError) as err:
        load_map(path)
    text = str(err.value)
    for expected in ("heartbeats: missing", "fault: missing", "outputs: missing", "min 5.0"):
        assert expected in text, text


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(MapError, match="invalid TOML"):
        load_map(write(tmp_path, "[inputs\n"))
    with pytest.raises(MapError, match="no such register map"):
        load_map(tmp_path / "none.toml")


def test_commands_inside_the_read_block_are_refused(tmp_path):
    text = MINIMAL.replace("[fault]\nregister = 10", "[fault]\nregister = 1").replace(
        "register = 11", "register = 9"
    )
    with pytest.raises(MapError, match="inside the read block"):
        load_map(write(tmp_path, text))


def test_band_is_fmu_band_intersected_with_map(tmp_path):
    m = load_map(write(tmp_path, MINIMAL.replace('unit = "N"\n"""', 'unit = "N"\n')))
    specs, problems, warnings = bind_map(m, FMU_INPUTS, FMU_OUTPUTS, FMU_PARAMS)
    assert not problems
    (s,) = specs
    assert (s.lo, s.hi, s.safe) == (15.0, 45.0, 30.0)
    assert warnings == []
    m = load_map(write(tmp_path, MINIMAL + "min = 20.0\nmax = 80.0\n", "narrow.toml"))
    (s,) = bind_map(m, FMU_INPUTS, FMU_OUTPUTS, FMU_PARAMS)[0]
    assert (s.lo, s.hi) == (20.0, 45.0)


def test_safe_value_is_the_fmus_own_safe_command(tmp_path):
    """F_s for the tension law; a positioner's operating point u0 clamped into the band (its
    own safe command, so a PLC-side fault commands what the FMU would); the map's `safe` wins."""
    m = load_map(write(tmp_path, MINIMAL))
    for u0, safe in ((20.0, 20.0), (5.0, 15.0), (60.0, 45.0)):
        (s,) = bind_map(m, FMU_INPUTS, FMU_OUTPUTS, {**FMU_PARAMS, "u0[1]": u0})[0]
        assert s.safe == safe, u0
    m = load_map(write(tmp_path, MINIMAL + "safe = 33.0\n", "safe.toml"))
    (s,) = bind_map(m, FMU_INPUTS, FMU_OUTPUTS, {**FMU_PARAMS, "u0[1]": 20.0})[0]
    assert s.safe == 33.0


def test_fmu_input_without_register_is_refused_and_extra_register_only_watched(tmp_path):
    """An FMU input with no register would run on its start value: refused. A register the
    FMU has no input for is read and watched, not passed: a warning naming it."""
    m = load_map(write(tmp_path, MINIMAL))
    _, problems, _ = bind_map(m, {**FMU_INPUTS, "roll": "rad"}, FMU_OUTPUTS, FMU_PARAMS)
    assert len(problems) == 1 and "no register for the FMU's input 'roll'" in problems[0]
    assert problems[0].startswith(str(m.path))
    fewer = {k: v for k, v in FMU_INPUTS.items() if k != "tension_meas_1"}
    _, problems, warnings = bind_map(m, fewer, FMU_OUTPUTS, FMU_PARAMS)
    assert problems == []
    assert len(warnings) == 1 and "'tension_meas_1'" in warnings[0] and "watched" in warnings[0]


def test_binding_problems(tmp_path):
    text = MINIMAL.replace("[inputs.theta1]", "[inputs.wind]").replace(
        '[inputs.tension_meas_1]\nregister = 4\ntype = "int16"\nscale = 0.1\nunit = "N"',
        '[inputs.tension_meas_1]\nregister = 4\ntype = "int16"\nscale = 0.1\nunit = "m"',
    )
    m = load_map(write(tmp_path, text + "min = 50.0\nmax = 80.0\n"))
    outputs = {**FMU_OUTPUTS, "tension_cmd_2": "N"}
    _, problems, _ = bind_map(m, FMU_INPUTS, outputs, FMU_PARAMS)
    text = "\n".join(problems)
    assert "no register for the FMU's input 'theta1'" in text  # mapped as "wind" instead
    assert "inputs.tension_meas_1.unit" in text
    assert "no register for the FMU's tension_cmd_2" in text
    assert "do not overlap" in text


def test_parse_address_defaults_to_loopback():
    assert parse_address(":1502") == ("127.0.0.1", 1502)
    assert parse_address("10.0.0.5:502") == ("10.0.0.5", 502)
    assert parse_address("plc.local", 502) == ("plc.local", 502)
    for bad in ("host:port", "host:0", "host:70000"):
        with pytest.raises(ValueError):
            parse_address(bad)


def test_parse_injection():
    inj = parse_injection("theta1=nan@5+1")
    assert inj.signal == "theta1" and math.isnan(inj.value) and inj.active(5.5)
    assert not inj.active(6.0)
    assert parse_injection("heartbeat=freeze@3+0.5").value is None
    for bad in ("theta1=nan", "theta1=x@1+1", "heartbeat=3@1+1", "theta1=1@1+0"):
        with pytest.raises(ValueError):
            parse_injection(bad)


def test_describe_fault():
    assert describe_fault(0) == "healthy"
    bits = FAULT_BITS["read_failed"] | FAULT_BITS["recovering"]
    assert describe_fault(bits) == "read_failed+recovering"


def test_read_block_of_the_wrong_size_is_a_plc_error_not_an_index_error():
    """The codec checks the register count (and that each is a 16-bit register) before it
    decodes: a halved, long or empty block, or a value beyond 16 bits, is one PlcError."""
    from gateway.modbus import PlcError

    c = Codec(load_map(DEFAULT_MAP))
    good = [0] * c.read_count
    assert c.read_inputs(good)[1] == 0
    for bad in (good[: c.read_count // 2], [*good, 0], [], [*good[:-1], 0x10000], [*good[:-1], -1]):
        with pytest.raises(PlcError):
            c.read_inputs(bad)


LOCKSTEP = """
[lockstep.ack]
register = 6
type = "uint16"
[lockstep.cycle]
register = 13
type = "uint16"
"""


def test_lockstep_counters_widen_the_blocks_and_wrap(tmp_path):
    """[lockstep]: the ack joins the read block, the cycle the write block; both count
    modulo 65536 (uint16), so cycle 65537 is written as 1 and an ack of 7 reads as 7."""
    m = load_map(write(tmp_path, MINIMAL + LOCKSTEP))
    assert m.read_span == (0, 7) and m.write_span == (10, 4)
    assert m.lockstep.ack.modulus == 65536
    c = Codec(m)
    block = c.write_block({"tension_cmd_1": 30.0}, 0, 5, cycle=65537)
    assert block[13 - 10] == 1
    regs = [0] * c.read_count
    c.encode_into(regs, m.lockstep.ack, c.read_address, 7.0)
    assert c.read_ack(regs) == 7
    assert Codec(load_map(write(tmp_path, MINIMAL, "bare.toml"))).read_ack(regs) is None


def test_lockstep_problems_are_listed(tmp_path):
    text = MINIMAL + LOCKSTEP.replace("register = 13", "register = 3").replace(
        '[lockstep.ack]\nregister = 6\ntype = "uint16"',
        '[lockstep.ack]\nregister = 6\ntype = "float32"',
    )
    with pytest.raises(MapError) as err:
        load_map(write(tmp_path, text))
    text_err = str(err.value)
    assert "lockstep.ack.type: a lock-step counter is uint16 or uint32" in text_err, text_err
    with pytest.raises(MapError) as err:
        load_map(write(tmp_path, MINIMAL + LOCKSTEP.replace("register = 13", "register = 3")))
    text_err = str(err.value)
    assert "lockstep.cycle.register: register 3 is already used by inputs.theta1" in text_err
    assert "lockstep.cycle.register: 3 lies inside the read block" in text_err, text_err
    with pytest.raises(MapError, match=r"lockstep.ack: missing table \[lockstep.ack\]"):
        load_map(write(tmp_path, MINIMAL + "[lockstep.cycle]\nregister = 13\n"))
