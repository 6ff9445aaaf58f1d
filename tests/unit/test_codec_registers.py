"""The codec against hand-computed register words: every register type at its boundaries, both
word orders, a read block and a write block that do not start at register 0, saturation and
NaN in integer registers, the float32 range edge, and a malformed read block refused with a
message naming what is wrong (what the gateway logs when a PLC answers garbage).

Every expected word below is written out from the IEEE 754 / two's complement encoding by
hand (the comment gives the value), never computed with struct here.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from gateway.codec import Codec, PlcError
from gateway.regmap import RegisterMap, load_map

#: every type in the read block (200..208) and in the write block (300..312)
ALL_TYPES = """
[heartbeats.plc]
register = 200
type = "uint16"
[heartbeats.gateway]
register = 311
type = "uint32"
[fault]
register = 300
type = "uint16"
[inputs.u16]
register = 201
type = "uint16"
[inputs.i16]
register = 202
type = "int16"
scale = 0.1
unit = "N"
[inputs.u32]
register = 203
type = "uint32"
[inputs.i32]
register = 205
type = "int32"
unit = "mm"
[inputs.f32]
register = 207
type = "float32"
unit = "deg"
[outputs.u16]
register = 301
type = "uint16"
[outputs.i16]
register = 302
type = "int16"
scale = 0.1
unit = "kN"
[outputs.u32]
register = 303
type = "uint32"
[outputs.i32]
register = 305
type = "int32"
unit = "mm"
[outputs.f32]
register = 307
type = "float32"
unit = "deg"
[outputs.f32max]
register = 309
type = "float32"
"""

FLOAT32_MAX = 3.4028234663852886e38  # 0x7F7FFFFF
MINUS_0_1_F32 = -0.10000000149011612  # float32 nearest -0.1: 0xBDCCCCCD

#: a read block (big word order) -> what it holds (SI); heartbeat 0xFFFF
READ_BIG = [
    0xFFFF,  # 200 PLC heartbeat 65535
    0xFFFF,  # 201 uint16 65535
    0x8000,  # 202 int16 -32768 counts of 0.1 N = -3276.8 N
    0xB2D0, 0x5E00,  # 203 uint32 3_000_000_000 = 0xB2D05E00
    0xFFFE, 0x7960,  # 205 int32 -100_000 mm = 0xFFFE7960 -> -100 m
    0xBDCC, 0xCCCD,  # 207 float32 -0.1 deg
]  # fmt: skip
READ_SI = {
    "u16": 65535.0,
    "i16": -3276.8,
    "u32": 3.0e9,
    "i32": -100.0,
    "f32": math.radians(MINUS_0_1_F32),
}


def _little(words: list[int], pairs_at: tuple[int, ...]) -> list[int]:
    """The same block with the two words of each 32-bit value at `pairs_at` swapped."""
    out = list(words)
    for i in pairs_at:
        out[i], out[i + 1] = out[i + 1], out[i]
    return out


def _map(tmp_path: Path, order: str) -> RegisterMap:
    path = tmp_path / f"{order}.toml"
    path.write_text(f'[plc]\nword_order = "{order}"\n' + ALL_TYPES)
    return load_map(path)


@pytest.fixture(params=["big", "little"])
def order(request) -> str:
    return request.param


def test_blocks_start_where_the_map_says(tmp_path):
    c = Codec(_map(tmp_path, "big"))
    assert (c.read_address, c.read_count) == (200, 9)
    assert (c.write_address, c.write_count) == (300, 13)


def test_read_block_words_decode_to_hand_computed_values(tmp_path, order):
    """Each type's extreme bit pattern (sign bit set, all ones) at a non-zero base address."""
    c = Codec(_map(tmp_path, order))
    words = READ_BIG if order == "big" else _little(READ_BIG, (3, 5, 7))
    values, beat = c.read_inputs(words)
    assert beat == 65535
    assert values.keys() == READ_SI.keys()
    for name, want in READ_SI.items():
        assert values[name] == pytest.approx(want, rel=1e-12, abs=0.0), name


def test_encoding_the_inputs_gives_the_same_words(tmp_path, order):
    """The virtual rig's direction (SI -> words) is the exact inverse on these values."""
    c = Codec(_map(tmp_path, order))
    regs = [0] * c.read_count
    for reg in c.map.inputs:
        c.encode_into(regs, reg, c.read_address, READ_SI[reg.name])
    c.encode_into(regs, c.map.plc_heartbeat, c.read_address, 65535.0)
    assert regs == (READ_BIG if order == "big" else _little(READ_BIG, (3, 5, 7)))


def test_write_block_words_are_hand_computed(tmp_path, order):
    """Every output, the fault bits and the gateway heartbeat land in their own registers,
    integers saturate at their type's range, the heartbeat counts modulo 2**32, float32's
    largest finite value stays finite."""
    c = Codec(_map(tmp_path, order))
    values = {
        "u16": -5.0,  # below 0: saturates at 0
        "i16": -1.0e9,  # N, far below -3276.8 kN: saturates at -32768
        "u32": 3.0e9,
        "i32": -0.1,  # m = -100 mm = 0xFFFFFF9C
        "f32": math.radians(MINUS_0_1_F32),
        "f32max": FLOAT32_MAX,  # exactly the largest float32: not infinity
    }
    block = c.write_block(values, fault=0b101, heartbeat=2**32 + 0x12345)
    big = [
        0x0005,  # 300 fault bits
        0x0000,  # 301 uint16
        0x8000,  # 302 int16 -32768
        0xB2D0, 0x5E00,  # 303 uint32
        0xFFFF, 0xFF9C,  # 305 int32 -100
        0xBDCC, 0xCCCD,  # 307 float32 -0.1 deg
        0x7F7F, 0xFFFF,  # 309 float32 max
        0x0001, 0x2345,  # 311 gateway heartbeat (2**32 + 0x12345) mod 2**32
    ]  # fmt: skip
    assert block == (big if order == "big" else _little(big, (3, 5, 7, 9, 11)))


@pytest.mark.parametrize(
    ("output", "value", "words"),
    [
        ("u16", 65535.0, [0xFFFF]),
        ("u16", 1.0e9, [0xFFFF]),
        ("i16", 3276.7e3, [0x7FFF]),  # N: 32767 counts of 0.1 kN
        ("i16", 1.0e12, [0x7FFF]),
        ("i16", -100.0, [0xFFFF]),  # -1 count
        ("u32", -1.0, [0x0000, 0x0000]),
        ("u32", 1.0e12, [0xFFFF, 0xFFFF]),
        ("i32", 2147483.647, [0x7FFF, 0xFFFF]),  # m: 2**31 - 1 mm
        ("i32", -1.0e9, [0x8000, 0x0000]),
        ("f32max", -1.0e39, [0xFF80, 0x0000]),  # beyond float32: -infinity, not OverflowError
        ("f32max", 1.0e39, [0x7F80, 0x0000]),
    ],
)
def test_boundaries_and_saturation(tmp_path, output, value, words):
    m = _map(tmp_path, "big")
    c = Codec(m)
    regs = [0] * c.write_count
    reg = m.output(output)
    c.encode_into(regs, reg, c.write_address, value)
    i = reg.address - c.write_address
    assert regs[i : i + reg.size] == words


@pytest.mark.parametrize("output", ["u16", "i16", "u32", "i32"])
def test_nan_in_an_integer_register_is_zero_not_a_bound(tmp_path, output):
    """NaN has no integer: the register gets 0 (never the type's minimum, which a NaN would
    saturate to through min/max)."""
    m = _map(tmp_path, "big")
    c = Codec(m)
    regs = [0x5555] * c.write_count
    reg = m.output(output)
    c.encode_into(regs, reg, c.write_address, math.nan)
    i = reg.address - c.write_address
    assert regs[i : i + reg.size] == [0] * reg.size
    assert regs[:i] + regs[i + reg.size :] == [0x5555] * (c.write_count - reg.size)


def test_malformed_read_blocks_are_one_plc_error_naming_the_problem(tmp_path):
    """A short, long or garbage reply never reaches the decoder: one PlcError whose message
    says what was wrong (the gateway logs it), never an IndexError/struct.error."""
    c = Codec(_map(tmp_path, "big"))
    for bad, message in (
        (READ_BIG[:5], "read block of 5 registers, expected 9"),
        ([*READ_BIG, 0], "read block of 10 registers, expected 9"),
        ([], "read block of 0 registers, expected 9"),
        ([*READ_BIG[:-1], 0x10000], "read block holds a value that is not a 16-bit register"),
        ([-1, *READ_BIG[1:]], "read block holds a value that is not a 16-bit register"),
        ([*READ_BIG[:-1], 1.0], "read block holds a value that is not a 16-bit register"),
        ([None, *READ_BIG[1:]], "read block holds a value that is not a 16-bit register"),
    ):
        with pytest.raises(PlcError) as err:
            c.read_inputs(bad)
        assert str(err.value) == message
