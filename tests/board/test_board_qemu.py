"""The QEMU variant of the image (netduinoplus2, an STM32F405 model) boots and talks MAVLink
over its USART1: a HEARTBEAT arrives unasked, MEC_COMMAND(IDENTIFY) is answered with
MEC_IDENTITY and MEC_BUILD_ID that match the image header, and a parameter read answers with
the parameter table's default.

Skipped only when qemu-system-arm is not installed. Bounded to 25 s of wall time each; the plant
link (MEC_PLANT_COUNTS / MEC_PLANT_DRIVE) is checked frame by frame here, the lockstep runs in
tests/hil/.
"""
from __future__ import annotations

import os
import select
import shutil
import subprocess
import time

import pytest

from board_support import OUT, fw_version, image, load_tool, protocol_hash32

QEMU = shutil.which("qemu-system-arm")
pytestmark = pytest.mark.skipif(QEMU is None, reason="qemu-system-arm is not installed")
import mecanum.image as mi


class Qemu:
    def __init__(self, elf):
        # USART1 is QEMU's first serial port: on stdio, raw bytes both ways.
        self.p = subprocess.Popen([QEMU, "-M", "netduinoplus2", "-display", "none", "-monitor", "none",
                                   "-serial", "stdio", "-kernel", str(elf)],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        from mecanum.link.mavlink import dialect
        self.mav = dialect().MAVLink(None)
        self.got: list = []

    def send(self, frame: bytes):
        self.p.stdin.write(frame)
        self.p.stdin.flush()

    def wait_for(self, names: set[str], timeout_s: float) -> dict:
        deadline = time.monotonic() + timeout_s
        found: dict = {}
        while time.monotonic() < deadline and not names <= set(found):
            r, _, _ = select.select([self.p.stdout], [], [], 0.1)
            if not r:
                if self.p.poll() is not None:
                    raise AssertionError(f"QEMU exited: {self.p.stderr.read().decode(errors='replace')}")
                continue
            data = os.read(self.p.stdout.fileno(), 4096)
            for m in self.mav.parse_buffer(data) or []:
                self.got.append(m)
                if m.get_type() in names:
                    found.setdefault(m.get_type(), m.to_dict())
        missing = names - set(found)
        assert not missing, f"no {sorted(missing)} within {timeout_s} s; received {[m.get_type() for m in self.got]}"
        return found

    def close(self):
        self.p.kill()
        self.p.wait(timeout=5)


@pytest.fixture
def qemu():
    q = Qemu(image("qemu", "elf"))
    yield q
    q.close()


def test_boots_and_answers_identity(qemu):
    from mecanum.link.mavlink import MavlinkCodec
    from mecanum.link.identity import check_identity
    hdr = mi.read_header(image("qemu", "elf"))
    t0 = time.monotonic()
    beat = qemu.wait_for({"HEARTBEAT"}, 10.0)["HEARTBEAT"]
    assert beat["system_status"] == 3  # MAV_STATE_STANDBY: no fault latched at boot
    codec = MavlinkCodec()
    qemu.send(codec.encode("MEC_COMMAND", {"command": 9, "traj_id": 0, "target_system": 1, "target_component": 1}))
    got = qemu.wait_for({"MEC_IDENTITY", "MEC_BUILD_ID"}, 8.0)
    assert check_identity(got["MEC_IDENTITY"]) == fw_version() == hdr["version"]
    assert got["MEC_IDENTITY"]["protocol_hash"] == protocol_hash32() == hdr["protocol_hash32"]
    assert got["MEC_BUILD_ID"]["build_hash"] == hdr["build_hash"]
    assert time.monotonic() - t0 < 25.0


def test_parameter_read(qemu):
    from mecanum.link.mavlink import MavlinkCodec, message_fields
    qemu.wait_for({"HEARTBEAT"}, 10.0)
    codec = MavlinkCodec()
    fields = {f for f, _, _ in message_fields("MEC_PARAM_GET")}
    req = {"index": 0, "target_system": 1, "target_component": 1}
    assert set(req) == fields, fields
    qemu.send(codec.encode("MEC_PARAM_GET", req))
    v = qemu.wait_for({"MEC_PARAM_VALUE"}, 8.0)["MEC_PARAM_VALUE"]
    # No parameters stored in the QEMU machine's (RAM) flash at power-on: the table's default,
    # read from the host build of the same core.
    from mecanum.fw import core as fwcore
    from mecanum.fw.params import param_table
    row = param_table(fwcore.load())[0]
    assert (v["index"], v["error"], v["value"]) == (0, 0, row.default)


def test_arm_and_disarm_through_the_application(qemu):
    """Through the application layer: ARM is acknowledged with mode IDLE (the QEMU board has no
    latched fault, so the HAL arms), DISARM with mode DISARMED."""
    from mecanum.link.mavlink import MavlinkCodec
    qemu.wait_for({"HEARTBEAT"}, 10.0)
    codec = MavlinkCodec()
    for cmd, mode in ((1, 1), (2, 0)):  # MEC_CMD_ARM -> MEC_MODE_IDLE, MEC_CMD_DISARM -> DISARMED
        qemu.got.clear()
        qemu.send(codec.encode("MEC_COMMAND", {"command": cmd, "traj_id": 0, "target_system": 1,
                                               "target_component": 1}))
        deadline = time.monotonic() + 8.0
        ack = None
        while ack is None and time.monotonic() < deadline:
            qemu.wait_for({"MEC_COMMAND_ACK"}, max(0.1, deadline - time.monotonic()))
            acks = [m.to_dict() for m in qemu.got if m.get_type() == "MEC_COMMAND_ACK" and m.command == cmd]
            ack = acks[0] if acks else None
        assert ack is not None and (ack["error"], ack["mode"]) == (0, mode), ack


def _plant_counts(codec, tick, counts, system=1):
    return codec.encode("MEC_PLANT_COUNTS", {"target_system": system, "target_component": 1, "tick": tick,
                                             "count_1": counts[0], "count_2": counts[1], "count_3": counts[2],
                                             "count_4": counts[3]})


def _drives(qemu):
    return [m for m in qemu.got if m.get_type() == "MEC_PLANT_DRIVE"]


def _wait_drives(qemu, n, timeout_s):
    deadline = time.monotonic() + timeout_s
    while len(_drives(qemu)) < n and time.monotonic() < deadline:
        try:
            qemu.wait_for({"MEC_PLANT_DRIVE"}, 0.2)
        except AssertionError:
            pass
    return _drives(qemu)


def test_plant_link_runs_one_tick_per_counts_message(qemu):
    """The plant link (board_qemu.c plant_link): each MEC_PLANT_COUNTS runs exactly one tick and
    is answered by MEC_PLANT_DRIVE of the same tick; a repeated tick is answered again with the
    same frame, not run again; one addressed to another system is ignored; from the first one on
    the plant is the clock (no tick, hence no telemetry, without it); the counters it brings are
    the encoders the application reads (MEC_WHEEL_COUNT)."""
    from mecanum.link.mavlink import MavlinkCodec
    qemu.wait_for({"HEARTBEAT"}, 10.0)
    codec = MavlinkCodec()
    qemu.got.clear()
    qemu.send(_plant_counts(codec, 0, (5, 6, 7, 8)))
    d = _wait_drives(qemu, 1, 8.0)
    assert len(d) == 1 and d[0].tick == 0 and d[0].armed == 0 and d[0].mode == 0
    assert (d[0].duty_1, d[0].duty_2, d[0].duty_3, d[0].duty_4) == (0, 0, 0, 0)
    raw0 = d[0].get_msgbuf()
    qemu.send(_plant_counts(codec, 0, (5, 6, 7, 8)))            # the same tick again
    qemu.send(_plant_counts(codec, 1, (9, 9, 9, 9), system=7))  # not ours
    d = _wait_drives(qemu, 2, 8.0)
    assert len(d) == 2 and d[1].get_msgbuf() == raw0
    # the plant stopped: time stands still, nothing more arrives
    qemu.got.clear()
    time.sleep(1.0)
    try:
        qemu.wait_for({"HEARTBEAT"}, 0.5)
        pytest.fail("a heartbeat without a plant tick: the tick timer still runs the loop")
    except AssertionError as exc:
        assert "no ['HEARTBEAT']" in str(exc)
    # 500 more ticks (heartbeat at 2 Hz, wheel telemetry at 20 Hz: both are due), each
    # answered with its own number; the counters are the encoders the application reads
    for k in range(1, 501):
        qemu.send(_plant_counts(codec, k, (5 + k, 6, 7, 8)))
        if k % 50 == 0:
            _wait_drives(qemu, k, 8.0)
    d = _wait_drives(qemu, 500, 8.0)
    assert [m.tick for m in d] == list(range(1, 501))
    assert any(m.get_type() == "HEARTBEAT" for m in qemu.got)
    wheel = {}
    for m in qemu.got:
        if m.get_type() == "MEC_WHEEL_COUNT":
            wheel.setdefault(m.wheel, set()).add(m.count)
    assert wheel[2] == {6} and wheel[3] == {7} and wheel[4] == {8}, wheel
    assert len(wheel[1]) >= 5 and all(6 <= c <= 505 for c in wheel[1]), wheel[1]
