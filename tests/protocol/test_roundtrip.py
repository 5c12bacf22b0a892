"""Round trips across languages, for every message of both transports.

Python encodes (pymavlink / cantools), the firmware's generated C code decodes into its struct
and encodes again (build/transport/gcc/mec_proto_echo), and the bytes must be identical; Python
then decodes the C-encoded bytes and must find the values it started from.
"""

from __future__ import annotations

import random

import pytest

from proto_support import value_sets
from mecanum.link import limits
from mecanum.link.can import CanCodec, SEGMENT_PARTS
from mecanum.link.mavlink import MavlinkCodec, dialect_messages


def test_every_dialect_message_round_trips_through_c(echo):
    codec = MavlinkCodec(system_id=42, component_id=7)
    cases = []
    for name in sorted(dialect_messages()):
        for i, fields in enumerate(value_sets(name)):
            cases.append((name, fields, codec.encode(name, fields, seq=(len(cases) * 37) % 256)))
    answers = echo([f"M {frame.hex()}" for _, _, frame in cases])
    assert len(answers) == len(cases)
    for (name, fields, frame), answer in zip(cases, answers):
        assert answer == f"M {frame.hex()}", name
        back_name, back = codec.decode(bytes.fromhex(answer[2:]))
        assert back_name == name
        assert back == fields
        assert codec.header(frame)[1:] == (42, 7)
    assert {c[0] for c in cases} == set(dialect_messages())


def test_every_can_message_round_trips_through_c(echo):
    cases = []
    rng = random.Random(5)
    db = limits.dbc()
    for node in (1, 37, 127):
        codec = CanCodec(node)
        for m in db.messages:
            sigs = {s.name: (int(s.minimum), int(s.maximum)) for s in m.signals}
            sets = [{k: lo for k, (lo, hi) in sigs.items()}, {k: hi for k, (lo, hi) in sigs.items()}]
            sets += [{k: rng.randint(lo, hi) for k, (lo, hi) in sigs.items()} for _ in range(4)]
            for fields in sets:
                fid, data = codec.encode(m.name, fields)
                cases.append((codec, m.name, fields, fid, data))
    answers = echo([f"C {fid:x} {data.hex()}" for _, _, _, fid, data in cases])
    for (codec, name, fields, fid, data), answer in zip(cases, answers):
        assert answer == f"C {fid:x} {data.hex()} 1", name
        _, id_hex, hex_data, _ = answer.split(" ")
        back_name, node, back = codec.decode(int(id_hex, 16), bytes.fromhex(hex_data))
        assert (back_name, node, back) == (name, codec.node_id, fields)
    assert {c[1] for c in cases} == {m.name for m in db.messages}


def test_segment_record_over_can_and_mavlink_is_the_same_record(echo):
    """The six CAN frames of a record and the MAVLink segment message carry the same 40 bytes,
    and the core's wire decoder reads them as the same record."""
    can = CanCodec(9)
    mav = MavlinkCodec()
    (values,) = value_sets("MEC_TRAJ_SEGMENT", n_random=1)[-1:]
    frames = can.segment_frames(values["traj_id"], values["seq"], values)
    assert [can.decode(f, d)[0] for f, d in frames] == list(SEGMENT_PARTS)
    seq, rec = can.segment_join(values["traj_id"], frames)
    assert seq == values["seq"]
    frame = mav.encode("MEC_TRAJ_SEGMENT", values)
    _, decoded = mav.decode(frame)
    assert all(decoded[k] == v for k, v in rec.items())
    from mecanum.link.records import record_bytes
    (answer,) = echo([f"W {record_bytes(rec).hex()}"])
    assert answer.split()[-1] == record_bytes(rec).hex()
    assert [int(x) for x in answer.split()[1:11]] == [rec[k] for k in rec]


@pytest.mark.parametrize("bad", ["crc", "truncated", "unknown"])
def test_bad_mavlink_frames_are_refused_by_both_sides(echo, bad):
    from mecanum.link.errors import DecodeError
    codec = MavlinkCodec()
    frame = bytearray(codec.encode("MEC_POSE", {"x_mm": 1, "y_mm": 2}))
    if bad == "crc":
        frame[12] ^= 0x40
        expect = "E crc"
    elif bad == "truncated":
        frame = frame[:-3]
        expect = "E incomplete"
    else:
        hb = codec._mod.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        frame = bytearray(hb.pack(codec._tx))
        expect = "E unknown 0"
    (answer,) = echo([f"M {bytes(frame).hex()}"])
    assert answer.startswith(expect)
    if bad != "unknown":
        with pytest.raises(DecodeError):
            codec.decode(bytes(frame))


def test_bad_can_frames_are_refused_by_both_sides(echo):
    from mecanum.link.errors import DecodeError
    codec = CanCodec(3)
    fid, data = codec.encode("MEC_TELEOP", {"vx_mm_s": 1, "vy_mm_s": 2, "omega_mrad_s": 3})
    unknown = 0x7F << 7 | 3
    answers = echo([f"C {fid:x} {data[:-1].hex()}", f"C {unknown:x} {data.hex()}",
                    # wheel 9 is outside the DBC's [1, 4]: the C range check reports it
                    f"C {(0x23 << 7) | 3:x} 0100000009"])
    assert answers[0].startswith("E length")
    assert answers[1].startswith("E unknown")
    assert answers[2].endswith(" 0")
    with pytest.raises(DecodeError, match="DBC defines 6"):
        codec.decode(fid, data[:-1])
    with pytest.raises(DecodeError, match="unknown CAN identifier"):
        codec.decode(unknown, data)
