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
