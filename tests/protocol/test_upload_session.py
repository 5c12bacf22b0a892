"""Whole uploads across languages: the host's HostUpload (Python) against the core's session
behind the C transport adapters (build/transport/gcc/mec_link_robot), over MAVLink and CAN,
on clean and lossy, duplicating, reordering and corrupting links. The robot's copy of an
accepted trajectory must have the host's CRC; a damaged one must never be READY."""

from __future__ import annotations

import random
import zlib
from pathlib import Path

import pytest

from proto_support import ROOT, Robot
from mecanum.link.bench import line_records
from mecanum.link.can import CanCodec
from mecanum.link.mavlink import MavlinkCodec
from mecanum.link.robot_program import PROGRAM, RobotProgram, RobotProgramError
from mecanum.link.upload import HostUpload, UploadError


@pytest.fixture
def robot():
    r = Robot()
    yield r
    r.close()


def make_records(n_segments: int, seed: int) -> list[dict[str, int]]:
    return line_records(n_segments, seed)


class Channel:
    """Loss, duplication, reordering (swap with the next) and corruption, per frame."""

    def __init__(self, seed: int, loss=0.0, dup=0.0, swap=0.0, corrupt=0.0) -> None:
        self.rng = random.Random(seed)
        self.loss, self.dup, self.swap, self.corrupt = loss, dup, swap, corrupt

    def __call__(self, frames: list) -> list:
        out = []
        for f in frames:
            x = self.rng.random()
            if x < self.loss:
                continue
            if x < self.loss + self.corrupt:
                f = self._flip(f)
            out.append(f)
            if self.rng.random() < self.dup:
                out.append(f)
        for i in range(len(out) - 1):
            if self.rng.random() < self.swap:
                out[i], out[i + 1] = out[i + 1], out[i]
        return out

    def _flip(self, f):
        if isinstance(f, tuple):  # CAN: (id, data)
            fid, data = f
            b = bytearray(data)
            b[self.rng.randrange(len(b))] ^= 1 << self.rng.randrange(8)
            return (fid, bytes(b))
        b = bytearray(f)
        b[self.rng.randrange(10, len(b))] ^= 1 << self.rng.randrange(8)
        return bytes(b)


def run_upload(robot: Robot, host: HostUpload, exchange, max_steps: int = 20000) -> None:
    """Drives ``host`` against ``robot`` until the upload is done: when the host has nothing to
    send, the robot's clock moves on by one host reply timeout and the host is told; otherwise
    ``exchange(pending)`` carries the host's messages to the robot and returns the host's next
    messages (what its handlers answered to the robot's replies)."""
    pending = host.start()
    t_ms = 0
    for _ in range(max_steps):
        if host.done:
            return
        if not pending:
            t_ms += 300  # a reply timeout of the host, well inside the robot's 2 s session timeout
            robot.send(f"T {t_ms}")
            pending = host.on_timeout()
            continue
        pending = exchange(pending)
    pytest.fail("upload did not finish")


def run_mavlink(robot: Robot, host: HostUpload, up: Channel, down: Channel, max_steps=20000) -> None:
    codec = MavlinkCodec(system_id=255, component_id=190)
    robot_codec = MavlinkCodec()

    def exchange(pending: list) -> list:
        frames = up([codec.encode(n, f) for n, f in pending])
        pending = []
        for fr in frames:
            replies = []
            for line in robot.send(f"M {fr.hex()}"):
                kind, hexdata = line.split(" ", 1)
                assert kind == "M"
                replies.append(bytes.fromhex(hexdata))
            for reply in down(replies):
                try:
                    name, fields = robot_codec.decode(reply)
                except ValueError:
                    continue  # corrupted on the way back: as lost
                pending += host.on_message(name, fields)
        return pending

    run_upload(robot, host, exchange, max_steps)


def run_can(robot: Robot, host: HostUpload, up: Channel, down: Channel, max_steps=20000) -> None:
    codec = CanCodec(1)

    def exchange(pending: list) -> list:
        frames = []
        for name, fields in pending:
            f = {k: v for k, v in fields.items() if k not in ("target_system", "target_component")}
            if name == "MEC_TRAJ_SEGMENT":
                frames += codec.segment_frames(f.pop("traj_id"), f.pop("seq"), f)
            else:
                frames.append(codec.encode(name, f))
        pending = []
        for fid, data in up(frames):
            replies = []
            for line in robot.send(f"C {fid:x} {data.hex()}"):
                _, id_hex, hexdata = line.split(" ")
                replies.append((int(id_hex, 16), bytes.fromhex(hexdata)))
            for rid, rdata in down(replies):
                try:
                    name, node, fields = codec.decode(rid, rdata)
                except ValueError:
                    continue
                assert node == 1
                pending += host.on_message(name, fields)
        return pending

    run_upload(robot, host, exchange, max_steps)


def robot_crc(robot: Robot, traj_id: int) -> tuple[int, int, int]:
    """Status, segment count and CRC of the READY trajectory; it is taken and released, so
    it is no longer READY afterwards."""
    (line,) = robot.send(f"Q {traj_id}")
    _, st, count, crc = line.split()
    return int(st), int(count), int(crc, 16)


@pytest.mark.parametrize("transport", ["mavlink", "can"])
@pytest.mark.parametrize("link", ["clean", "lossy", "hostile"])
def test_upload_across_languages(robot, transport, link):
    params = {"clean": {}, "lossy": {"loss": 0.1},
              "hostile": {"loss": 0.05, "dup": 0.05, "swap": 0.05, "corrupt": 0.02}}[link]
    recs = make_records(300, seed=zlib.crc32(f"{transport}:{link}".encode()))
    host = HostUpload(17, recs, window=48)
    run = run_mavlink if transport == "mavlink" else run_can
    run(robot, host, Channel(1, **params), Channel(2, **params))
    out = host.raise_for_outcome()
    assert out.accepted
    assert robot_crc(robot, 17) == (0, 300, host.crc32)
    if link == "clean":
        assert out.records_sent == len(recs)
    else:
        assert out.records_sent > len(recs)


@pytest.mark.parametrize("transport", ["mavlink", "can"])
def test_damaged_trajectory_never_becomes_ready(robot, transport):
    recs = make_records(50, seed=3)
    host = HostUpload(18, recs)
    # the record the robot receives differs from the one the CRC was computed over
    host.records[20] = dict(host.records[20], x_um=host.records[20]["x_um"] + 1)
    run = run_mavlink if transport == "mavlink" else run_can
    run(robot, host, Channel(1), Channel(2))
    with pytest.raises(UploadError, match="MEC_ERROR_PROTO_CRC") as exc:
        host.raise_for_outcome()
    assert exc.value.code == 702
    assert host.restarts == 2  # started over twice, the damage persisted, then gave up
    assert robot_crc(robot, 18)[0] == -707


@pytest.mark.parametrize("transport", ["mavlink", "can"])
@pytest.mark.parametrize("damage, code, detail", [
    ({"duration_us": 5}, 400, 25),                     # below MEC_TRAJ_DURATION_MIN_US
    ({"x_um": 1_500_000_000}, 401, 25),                # moves too far for its duration
])
def test_segment_refused_by_mec_traj_load_never_becomes_ready(robot, transport, damage, code, detail):
    recs = make_records(40, seed=7)
    recs[25] = dict(recs[25], **damage)                # the host's CRC covers the damage
    host = HostUpload(19, recs)
    run = run_mavlink if transport == "mavlink" else run_can
    run(robot, host, Channel(1), Channel(2))
    with pytest.raises(UploadError, match=f"record {detail}") as exc:
        host.raise_for_outcome()
    assert exc.value.code == code
    assert robot_crc(robot, 19)[0] == -707


def test_second_begin_supersedes_over_mavlink(robot):
    a = HostUpload(30, make_records(40, seed=4))
    b = HostUpload(31, make_records(40, seed=5))
    codec = MavlinkCodec()
    for name, fields in a.start() + [a._record(s) for s in range(10)]:
        robot.send(f"M {codec.encode(name, fields).hex()}")
    run_mavlink(robot, b, Channel(1), Channel(2))
    b.raise_for_outcome()
    assert robot_crc(robot, 31)[0] == 0
    assert robot_crc(robot, 30)[0] == -707
    (stats,) = robot.send("S")
    assert stats.split()[2] == "1"  # superseded


def test_robot_program_answers_and_reports_a_missing_or_ended_program(tmp_path):
    with RobotProgram() as r:
        assert r.path == PROGRAM
        (stats,) = r.send("S")
        assert stats.split()[0] == "S"
    with pytest.raises(RobotProgramError, match=r"mec_link_robot is missing: build it with `make proto-robot`"):
        RobotProgram(tmp_path / "mec_link_robot")
    # a program that reads the command, answers half and exits: an error naming the status
    sh = RobotProgram(Path("/bin/sh"), ["-c", "read l; echo \"got $l\"; exit 3"])
    with pytest.raises(RobotProgramError, match=r"ended with exit status 3 before it answered 'S'"):
        sh.send("S")
    assert sh.close() == 3


def test_host_upload_refuses_bad_arguments():
    from mecanum.link.errors import EncodeError
    recs = make_records(3, seed=6)
    with pytest.raises(EncodeError, match="traj_id"):
        HostUpload(0, recs)
    with pytest.raises(EncodeError, match="record 0"):
        HostUpload(1, recs[1:])
    with pytest.raises(EncodeError, match="2 .. 65535 records"):
        HostUpload(1, recs[:1])
    with pytest.raises(EncodeError, match="window"):
        HostUpload(1, recs, window=0)
    with pytest.raises(EncodeError, match="x_um"):
        HostUpload(1, recs[:1] + [dict(recs[1], x_um=1 << 40)])


@pytest.mark.parametrize("transport", ["mavlink", "can"])
def test_identity_across_languages(robot, transport):
    from mecanum.link.identity import check_identity, checkout_build_hash
    from mecanum.link.errors import ProtocolMismatchError
    cmd = {"command": 9, "traj_id": 0}  # MEC_CMD_IDENTIFY
    if transport == "mavlink":
        codec = MavlinkCodec()
        lines = robot.send("M " + codec.encode("MEC_COMMAND", dict(cmd, target_system=1, target_component=1)).hex())
        decoded = [codec.decode(bytes.fromhex(l.split()[1])) for l in lines]
    else:
        can = CanCodec(1)
        fid, data = can.encode("MEC_COMMAND", cmd)
        lines = robot.send(f"C {fid:x} {data.hex()}")
        decoded = [can.decode(int(l.split()[1], 16), bytes.fromhex(l.split()[2]))[::2] for l in lines]
    assert [n for n, _ in decoded] == ["MEC_IDENTITY", "MEC_BUILD_ID"]
    ident, build = decoded[0][1], decoded[1][1]
    import tomllib
    version = tomllib.loads((ROOT / "host" / "pyproject.toml").read_text())["project"]["version"]
    assert check_identity(ident) == version
    head = checkout_build_hash(ROOT)
    if head is not None:
        assert build["build_hash"] == head
    with pytest.raises(ProtocolMismatchError):
        check_identity(ident, host_hash32=ident["protocol_hash"] ^ 0x80000000)


def test_malformed_input_changes_nothing(robot):
    """Random bytes, truncated and bit-flipped frames, frames for another robot, and frames
    of unknown identifiers: the session opens nothing, stores nothing and sends nothing."""
    rng = random.Random(11)
    codec = MavlinkCodec()
    recs = make_records(5, seed=1)
    host = HostUpload(40, recs)
    good = [codec.encode(n, f) for n, f in host.start()]
    other = MavlinkCodec().encode("MEC_TRAJ_BEGIN", {"target_system": 2, "target_component": 1,
                                                     "traj_id": 41, "segment_count": 5, "crc32": 0})
    lines = [f"M {other.hex()}"]
    for _ in range(300):
        b = bytearray(rng.choice(good))
        op = rng.randrange(3)
        if op == 0:
            b = bytearray(rng.randrange(256) for _ in range(rng.randint(1, 80)))
        elif op == 1:
            b = b[: rng.randrange(1, len(b))]
        else:
            b[rng.randrange(1, len(b))] ^= 1 << rng.randrange(8)
        lines.append(f"M {bytes(b).hex()}")
    can = CanCodec(1)
    fid, data = can.encode("MEC_TRAJ_BEGIN", {"traj_id": 42, "segment_count": 5, "crc32": 1})
    lines += [f"C {fid + 1:x} {data.hex()}",            # node 2
              f"C {fid:x} {data[:5].hex()}",             # short
              f"C {(0x7E << 7) | 1:x} {data.hex()}"]     # unknown identifier
    for line in lines:
        assert robot.send(line) == []
    (stats,) = robot.send("S")
    begins, superseded, stored = (int(x) for x in stats.split()[1:4])
    assert (begins, superseded, stored) == (0, 0, 0)


class SignedRobot(Robot):
    def __init__(self, key: bytes) -> None:
        super().__init__(key.hex())


KEY = bytes(range(1, 33))


def _refusals(lines: list[str], codec: MavlinkCodec) -> list[tuple[int, int]]:
    out = []
    for l in lines:
        name, f = codec.decode(bytes.fromhex(l.split()[1]))
        if name == "MEC_EVENT":
            assert f["kind"] == 4  # MEC_EVENT_KIND_REFUSED
            out.append((f["error"], f["value"]))
    return out


def test_signed_upload_and_refusal_of_unsigned_wrong_and_replayed():
    robot = SignedRobot(KEY)
    try:
        host_codec = MavlinkCodec(secret_key=KEY)
        # The robot's replies are signed with the same key. Its signing clock starts at the first
        # valid signed message it receives (it has no real-time clock), so before that a keyed
        # host finds its signatures too old and reads them unverified.
        robot_codec = MavlinkCodec(secret_key=KEY)
        unverified = MavlinkCodec()
        recs = make_records(30, seed=9)

        # unsigned, and signed with another key: refused with MEC_ERROR_PROTO_SIGNATURE, nothing opens
        begin = HostUpload(50, recs).start()[0]
        for codec in (MavlinkCodec(), MavlinkCodec(secret_key=bytes(32))):
            lines = robot.send("M " + codec.encode(*begin).hex())
            assert _refusals(lines, unverified) == [(709, 44010)]
        # an unsigned HEARTBEAT is harmless and accepted without a word
        hb = host_codec._mod.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(MavlinkCodec()._tx)
        assert robot.send("M " + bytes(hb).hex()) == []
        (stats,) = robot.send("S")
        assert stats.split()[1] == "0"  # no session opened

        # a signed upload goes through, and the robot's replies verify with the key
        host = HostUpload(51, recs)
        pending = host.start()
        captured = host_codec.encode(*pending[0])
        frames = [captured] + [host_codec.encode(n, f) for n, f in pending[1:]]
        while not host.done:
            pending = []
            for fr in frames:
                for line in robot.send(f"M {fr.hex()}"):
                    name, fields = robot_codec.decode(bytes.fromhex(line.split()[1]))
                    assert name != "MEC_EVENT"
                    pending += host.on_message(name, fields)
            frames = [host_codec.encode(n, f) for n, f in pending]
        host.raise_for_outcome()

        # replaying the captured, correctly signed BEGIN: refused, the verified trajectory stays
        lines = robot.send(f"M {captured.hex()}")
        assert _refusals(lines, robot_codec) == [(709, 44010)]
        (stats,) = robot.send("S")
        assert stats.split()[1] == "1"  # still the one session: the replay opened nothing
        # and a keyless host cannot read the robot as signed-verified
        from mecanum.link.errors import DecodeError
        with pytest.raises(DecodeError, match="signature"):
            MavlinkCodec(secret_key=bytes(32)).decode(bytes.fromhex(
                robot.send("M " + host_codec.encode("MEC_COMMAND", {"target_system": 1, "target_component": 1,
                                                                    "command": 9, "traj_id": 0}).hex())[0].split()[1]))
        # Q takes the trajectory (and frees it): the verified copy survived the replay intact
        assert robot_crc(robot, 51) == (0, 30, host.crc32)
    finally:
        robot.close()
