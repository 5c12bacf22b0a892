"""Bad input on the host side: every refusal is a ValueError subclass naming what is wrong,
and the identity check refuses a robot with another protocol."""

from __future__ import annotations

import math
import zlib

import pytest

from mecanum.link import definitions, records
from mecanum.link.can import CanCodec
from mecanum.link.errors import DecodeError, EncodeError, LinkError, ProtocolMismatchError
from mecanum.link.identity import check_identity, checkout_build_hash
from mecanum.link.mavlink import MavlinkCodec

REC = dict(duration_us=20000, x_um=1, y_um=-2, psi_urad=3, vx_um_s=-4, vy_um_s=5,
           omega_urad_s=-6, ax_um_s2=7, ay_um_s2=-8, alpha_urad_s2=9)


def test_errors_are_value_errors():
    assert issubclass(LinkError, ValueError)
    for cls in (EncodeError, DecodeError, ProtocolMismatchError):
        assert issubclass(cls, LinkError)


@pytest.mark.parametrize("fields, match", [
    ({"x_mm": 1}, "missing fields \\['y_mm'\\]"),
    ({"x_mm": 1, "y_mm": 2, "z_mm": 3}, "unknown fields \\['z_mm'\\]"),
    ({"x_mm": 1.5, "y_mm": 2}, "MEC_POSE.x_mm must be an integer"),
    ({"x_mm": math.nan, "y_mm": 2}, "MEC_POSE.x_mm must be an integer"),
    ({"x_mm": True, "y_mm": 2}, "MEC_POSE.x_mm must be an integer"),
    ({"x_mm": 1 << 31, "y_mm": 2}, "MEC_POSE.x_mm = 2147483648 outside"),
])
def test_mavlink_encode_refuses(fields, match):
    with pytest.raises(EncodeError, match=match):
        MavlinkCodec().encode("MEC_POSE", fields)


def test_mavlink_encode_refuses_enum_limit_and_name():
    c = MavlinkCodec()
    with pytest.raises(EncodeError, match="MEC_COMMAND.command = 0 outside \\[1, 9\\]"):
        c.encode("MEC_COMMAND", {"target_system": 1, "target_component": 1, "command": 0, "traj_id": 0})
    with pytest.raises(EncodeError, match="error = 5 is not a value of enum MEC_ERROR"):
        c.encode("MEC_COMMAND_ACK", {"command": 1, "error": 5, "mode": 0})
    seg = dict(REC, target_system=1, target_component=1, traj_id=1, seq=1, vx_um_s=20000001)
    with pytest.raises(EncodeError, match="MEC_TRAJ_SEGMENT.vx_um_s = 20000001 outside"):
        c.encode("MEC_TRAJ_SEGMENT", seg)
    with pytest.raises(EncodeError, match="unknown message 'MEC_NOPE'"):
        c.encode("MEC_NOPE", {})
    with pytest.raises(EncodeError, match="system_id"):
        MavlinkCodec(system_id=256)


def test_mavlink_decode_refuses_garbage():
    c = MavlinkCodec()
    with pytest.raises(DecodeError):
        c.decode(b"\x00\x01\x02")
    frame = c.encode("MEC_SLIP", {"residual_mrad_s": 5})
    with pytest.raises(DecodeError, match="one MAVLink frame"):
        c.decode(frame + frame)


def test_can_refuses():
    with pytest.raises(EncodeError, match="node_id"):
        CanCodec(0)
    with pytest.raises(EncodeError, match="node_id"):
        CanCodec(128)
    c = CanCodec(4)
    with pytest.raises(EncodeError, match="MEC_WHEEL_COUNT.wheel = 5 outside \\[1, 4\\]"):
        c.encode("MEC_WHEEL_COUNT", {"wheel": 5, "count": 0})
    with pytest.raises(EncodeError, match="must be an integer"):
        c.encode("MEC_WHEEL_COUNT", {"wheel": 1, "count": math.nan})
    with pytest.raises(EncodeError, match="unknown CAN message"):
        c.encode("MEC_NOPE", {})
    frames = c.segment_frames(7, 3, REC)
    with pytest.raises(DecodeError, match="check mismatch"):
        c.segment_join(8, frames)  # another upload's record
    swapped = [frames[0], frames[2], frames[1]] + frames[3:]
    with pytest.raises(DecodeError, match="expected MEC_TRAJ_SEG_P1"):
        c.segment_join(7, swapped)
    other = CanCodec(5)
    with pytest.raises(DecodeError, match="for node 4"):
        other.segment_join(7, frames)
    assert c.segment_join(7, frames) == (3, REC)


def test_records_and_crcs():
    assert records.record_from_bytes(records.record_bytes(REC)) == REC
    assert records.trajectory_crc32([REC, REC]) == zlib.crc32(records.record_bytes(REC) * 2)
    with pytest.raises(EncodeError, match="misses field"):
        records.record_bytes({"duration_us": 1})
    with pytest.raises(EncodeError, match="x_um = 2147483648 outside"):
        records.record_bytes(dict(REC, x_um=1 << 31))
    with pytest.raises(EncodeError, match="40 bytes"):
        records.record_from_bytes(b"\x00" * 39)


def test_crc_of_python_and_core_agree(echo):
    data = b"".join(records.record_bytes(dict(REC, x_um=i)) for i in range(20))
    (answer,) = echo([f"K {data.hex()}"])
    assert int(answer.split()[1], 16) == zlib.crc32(data)


def test_identity_check():
    ok = {"protocol_hash": definitions.protocol_hash32(), "version_major": 1,
          "version_minor": 2, "version_patch": 3}
    assert check_identity(ok) == "1.2.3"
    with pytest.raises(ProtocolMismatchError, match="speaks protocol .* upgrade") as exc:
        check_identity(dict(ok, protocol_hash=ok["protocol_hash"] ^ 1))
    assert exc.value.code == 708
    with pytest.raises(DecodeError, match="version_patch"):
        check_identity({"protocol_hash": 1, "version_major": 1, "version_minor": 2})
    assert "unknown error code" in definitions.describe_error(999)
    with pytest.raises(LinkError):
        definitions.describe_error("x")  # type: ignore[arg-type]


def test_checkout_build_hash_is_the_head_commit(tmp_path):
    import shutil
    import subprocess

    assert checkout_build_hash(tmp_path) is None          # not a checkout
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@example.org"]
    subprocess.run(git + ["init", "-q", "-b", "main"], check=True)
    (tmp_path / "f").write_text("x")
    subprocess.run(git + ["add", "f"], check=True)
    subprocess.run(git + ["commit", "-q", "-m", "c"], check=True)
    head = (tmp_path / ".git" / "refs" / "heads" / "main").read_text().strip()
    assert checkout_build_hash(tmp_path) == int(head[:16], 16)


def test_a_damaged_frame_does_not_poison_the_frames_after_it():
    """After a frame with a damaged start byte, length or checksum, or with bytes beyond one
    frame, the next good frames decode (the codec starts a fresh parser after an error)."""
    from mecanum.link.mavlink import MavlinkCodec

    tx, rx = MavlinkCodec(1, 1), MavlinkCodec(255, 190)
    good = tx.encode("MEC_COMMAND", {"target_system": 1, "target_component": 1, "command": 1, "traj_id": 0})
    damaged = [bytes([good[0] ^ 1]) + good[1:], good[:1] + bytes([good[1] ^ 0x40]) + good[2:],
               good[:-1] + bytes([good[-1] ^ 0xFF]), good + good[:5], good[:7]]
    for bad in damaged:
        with pytest.raises(DecodeError):
            rx.decode(bad)
        for _ in range(3):
            assert rx.decode(good)[0] == "MEC_COMMAND"
