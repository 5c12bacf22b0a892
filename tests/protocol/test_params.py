"""Parameters by index across languages: MEC_PARAM_GET / MEC_PARAM_SET from Python, answered by
the firmware's parameter table (mec_params.c, through the C adapters) with MEC_PARAM_VALUE, on
MAVLink and CAN. Refusals carry the table's or the geometry's error code and change nothing."""

from __future__ import annotations

import re

import pytest

from proto_support import ROOT, Robot
from mecanum.link.can import CanCodec
from mecanum.link.mavlink import MavlinkCodec

def _table() -> dict[int, tuple[str, int | None]]:
    """Index, name and default (None where the source writes it as a symbol) of every row of
    the firmware's table, read from its source."""
    text = (ROOT / "firmware" / "core" / "src" / "mec_params.c").read_text()
    out = {}
    for chunk in text.split("MEC_PARAM_ROW(")[1:]:
        m = re.match(r'\s*(\d+)u,\s*"(\w+)"', chunk)
        if not m:
            continue  # the macro's definition
        row = chunk[: chunk.index("),")] if ")," in chunk else chunk[: chunk.rindex(")")]
        last = row.rsplit(",", 1)[1].strip()
        out[int(m.group(1))] = (m.group(2), int(last) if re.fullmatch(r"-?\d+", last) else None)
    return out


TABLE = _table()


@pytest.fixture(params=["mavlink", "can"])
def ask(request):
    robot = Robot()
    mav, can = MavlinkCodec(), CanCodec(1)

    def run(name: str, fields: dict) -> dict:
        if request.param == "mavlink":
            frame = mav.encode(name, dict(fields, target_system=1, target_component=1))
            (line,) = robot.send(f"M {frame.hex()}")
            got, out = mav.decode(bytes.fromhex(line.split()[1]))
        else:
            fid, data = can.encode(name, fields)
            (line,) = robot.send(f"C {fid:x} {data.hex()}")
            _, fid_hex, data_hex = line.split()
            got, node, out = can.decode(int(fid_hex, 16), bytes.fromhex(data_hex))
            assert node == 1
        assert got == "MEC_PARAM_VALUE"
        return out

    yield run
    robot.close()


def test_every_parameter_reads_its_default(ask):
    assert len(TABLE) > 10 and sorted(TABLE) == list(range(len(TABLE)))
    literal = 0
    for index, (_, default) in TABLE.items():
        got = ask("MEC_PARAM_GET", {"index": index})
        assert (got["index"], got["error"]) == (index, 0)
        if default is not None:
            literal += 1
            assert got["value"] == default, TABLE[index]
    assert literal > len(TABLE) // 2
    assert ask("MEC_PARAM_GET", {"index": len(TABLE)}) == {"index": len(TABLE), "value": 0, "error": 300}


def test_set_validates_and_refusals_change_nothing(ask):
    roller = next(i for i, (n, _) in TABLE.items() if n == "ROLLER1_MDEG")
    default = TABLE[roller][1]
    # outside the table range: MEC_ERROR_PARAM_RANGE
    assert ask("MEC_PARAM_SET", {"index": roller, "value": 2**31 - 1}) == \
        {"index": roller, "value": default, "error": 303}
    # inside the range but a roller parallel to the wheel's motion: the geometry refuses
    assert ask("MEC_PARAM_SET", {"index": roller, "value": 0}) == \
        {"index": roller, "value": default, "error": 201}
    assert ask("MEC_PARAM_GET", {"index": roller})["value"] == default
    # a valid change is applied and read back
    assert ask("MEC_PARAM_SET", {"index": roller, "value": 40000}) == \
        {"index": roller, "value": 40000, "error": 0}
    assert ask("MEC_PARAM_GET", {"index": roller})["value"] == 40000
    assert ask("MEC_PARAM_SET", {"index": len(TABLE) + 5, "value": 1})["error"] == 300


def test_float_conversions_agree_with_ieee754(echo):
    """The firmware's integer-only float conversions against Python's IEEE 754 singles."""
    import math
    import random
    import struct

    rng = random.Random(8)
    ints = [0, 1, -1, 2**24, 2**24 + 1, 2**24 + 3, -(2**24 + 1), 2**31 - 1, -(2**31), 2**31 - 64,
            2**31 - 65, 123456789] + [rng.randint(-(2**31), 2**31 - 1) for _ in range(400)]
    bits = [struct.unpack("<I", struct.pack("<f", float(i)))[0] for i in ints]
    floats = [0.5, -0.5, 1.5, 2.5, -2.5, 0.49999997, 1e-40, -0.0, 3e9, -2147483648.0, 2147483520.0,
              float("inf"), float("nan")] + [rng.uniform(-3e9, 3e9) for _ in range(400)]
    fbits = [struct.unpack("<I", struct.pack("<f", f))[0] for f in floats]
    answers = echo([f"F {i}" for i in ints] + [f"I {b:08x}" for b in fbits])
    assert answers[: len(ints)] == [f"F {b:08x}" for b in bits]
    for b, answer in zip(fbits, answers[len(ints):]):
        x = struct.unpack("<f", struct.pack("<I", b))[0]
        if math.isnan(x) or math.isinf(x):
            assert answer == "I E -302"
            continue
        n = int(math.copysign(math.floor(abs(x) + 0.5), x))
        assert answer == (f"I {n}" if -(2**31) <= n < 2**31 else "I E -303"), (x, answer)


def _param_exchange(robot, codec, msg) -> list:
    lines = robot.send("M " + bytes(msg.pack(codec._tx)).hex())
    return [codec.decode(bytes.fromhex(l.split()[1])) for l in lines]


def test_standard_parameter_protocol():
    import struct

    robot = Robot()
    try:
        c = MavlinkCodec()
        mod = c._mod
        got = _param_exchange(robot, c, mod.MAVLink_param_request_list_message(1, 1))
        assert [n for n, _ in got] == ["PARAM_VALUE"] * len(TABLE)
        for i, (_, f) in enumerate(got):
            name, default = TABLE[i]
            assert (f["param_id"], f["param_index"], f["param_count"], f["param_type"]) == \
                (name, i, len(TABLE), 6)  # MAV_PARAM_TYPE_INT32
            if default is not None:
                assert f["param_value"] == struct.unpack("<f", struct.pack("<f", default))[0]
        roller = next(i for i, (n, _) in TABLE.items() if n == "ROLLER1_MDEG")
        (n, f), = _param_exchange(robot, c, mod.MAVLink_param_request_read_message(1, 1, b"ROLLER1_MDEG", -1))
        assert (n, f["param_index"], f["param_value"]) == ("PARAM_VALUE", roller, 45000.0)
        (n, f), = _param_exchange(robot, c, mod.MAVLink_param_request_read_message(1, 1, b"", roller))
        assert f["param_id"] == "ROLLER1_MDEG"
        # a valid set is acknowledged with the new value
        (n, f), = _param_exchange(robot, c, mod.MAVLink_param_set_message(1, 1, b"ROLLER1_MDEG", 44000.0, 6))
        assert (n, f["param_value"]) == ("PARAM_VALUE", 44000.0)
        # refused: geometry (0 deg), range, NaN, unknown name -> unchanged value and the reason
        for value, code in ((0.0, 201), (3e9, 303), (float("nan"), 302)):
            got = _param_exchange(robot, c, mod.MAVLink_param_set_message(1, 1, b"ROLLER1_MDEG", value, 6))
            assert [n for n, _ in got] == ["PARAM_VALUE", "MEC_EVENT"]
            assert got[0][1]["param_value"] == 44000.0
            assert (got[1][1]["kind"], got[1][1]["error"], got[1][1]["value"]) == (4, code, roller)
        got = _param_exchange(robot, c, mod.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, 6))
        assert [(n, f["error"]) for n, f in got] == [("MEC_EVENT", 301)]
        # both views of the table agree
        mav = MavlinkCodec()
        frame = mav.encode("MEC_PARAM_GET", {"target_system": 1, "target_component": 1, "index": roller})
        (line,) = robot.send(f"M {frame.hex()}")
        assert mav.decode(bytes.fromhex(line.split()[1]))[1]["value"] == 44000
    finally:
        robot.close()
