"""MAVLink 2 signing on SITL, end to end with pymavlink: a robot started with --signing-key, and
one provisioned over the link with SETUP_SIGNING (docs/protocol.md "Message signing").

Frames are written raw through an unkeyed connection where the test needs to send what a keyed
client would not (unsigned, wrongly signed, replayed): an unkeyed pymavlink parser reads the
robot's signed answers without checking them, so the refusals can be seen.
"""

from __future__ import annotations

import time
from contextlib import closing

from mecanum.link.mavlink import MavlinkCodec, dialect
from mecanum.sitl import MavClient, SitlProcess

D = dialect()
KEY = bytes(range(1, 33))
OTHER = bytes(range(101, 133))
ARM = {"target_system": 1, "target_component": 1, "command": D.MEC_CMD_ARM, "traj_id": 0}
DISARM = dict(ARM, command=D.MEC_CMD_DISARM)


def answer(c: MavClient, command: int, timeout_s: float = 1.5) -> tuple[str, dict] | None:
    """The robot's answer to a MEC_COMMAND: its MEC_COMMAND_ACK, or a MEC_EVENT(REFUSED); None
    when neither comes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        r = c.recv(["MEC_COMMAND_ACK", "MEC_EVENT"], deadline - time.monotonic())
        if r is None:
            return None
        name, f = r
        if name == "MEC_COMMAND_ACK" and f["command"] == command:
            return r
        if name == "MEC_EVENT" and f["kind"] == D.MEC_EVENT_KIND_REFUSED:
            return r
    return None


def refused(r: tuple[str, dict] | None, msgid: int) -> bool:
    return (r is not None and r[0] == "MEC_EVENT" and r[1]["error"] == D.MEC_ERROR_PROTO_SIGNATURE
            and r[1]["value"] == msgid)


def mode_now(c: MavClient) -> int:
    r = c.recv("MEC_STATUS", 2.0)
    assert r is not None, "no MEC_STATUS"
    return r[1]["mode"]


def signed_reply(c: MavClient, types: list[str], signed: bool = True, timeout_s: float = 2.0):
    """The first message of types, as pymavlink parsed it, whose frame carries a signature (or
    none): the ones already on their way when the key changed are skipped. None when none comes.
    (An unkeyed pymavlink does not check signatures; a keyed one drops frames that fail.)"""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = c.conn.recv_match(type=types, blocking=True, timeout=0.2)
        if m is not None and m.get_type() != "BAD_DATA" and bool(m.get_msgbuf()[2] & 0x01) == signed:
            return m
    return None


def test_keyed_sitl_refuses_unsigned_wrong_key_and_replay():
    with SitlProcess(speedup=1.0, extra_args=["--signing-key", KEY.hex()]) as s:
        with closing(MavClient(s.address)) as c:   # unkeyed: sends raw frames, reads signed answers unchecked
            good = MavlinkCodec(255, 190, secret_key=KEY, link_id=5)
            wrong = MavlinkCodec(255, 190, secret_key=OTHER, link_id=5)
            c.send("MEC_COMMAND", ARM)                              # unsigned
            assert refused(answer(c, D.MEC_CMD_ARM), D.MAVLINK_MSG_ID_MEC_COMMAND)
            c.conn.write(wrong.encode("MEC_COMMAND", ARM))
            assert refused(answer(c, D.MEC_CMD_ARM), D.MAVLINK_MSG_ID_MEC_COMMAND)
            c.param_set("TLM_POSE_HZ", 3)                           # unsigned: a state change
            r = c.recv("MEC_EVENT", 1.5)
            assert r is not None and refused(r, D.MAVLINK_MSG_ID_PARAM_SET)
            assert mode_now(c) == D.MEC_MODE_DISARMED
            # an unsigned read is on the allow-list
            c.conn.mav.param_request_read_send(1, 1, b"TLM_POSE_HZ", -1)
            r = c.recv("PARAM_VALUE", 1.5)
            assert r is not None and r[1]["param_id"] == "TLM_POSE_HZ" and r[1]["param_value"] != 3.0
            # signed with the key: taken; the same frame again: a replay
            arm = good.encode("MEC_COMMAND", ARM)
            c.conn.write(arm)
            r = answer(c, D.MEC_CMD_ARM)
            assert r is not None and r[0] == "MEC_COMMAND_ACK" and r[1]["error"] == 0
            c.conn.write(good.encode("MEC_COMMAND", DISARM))
            r = answer(c, D.MEC_CMD_DISARM)
            assert r is not None and r[0] == "MEC_COMMAND_ACK" and r[1]["mode"] == D.MEC_MODE_DISARMED
            c.conn.write(arm)
            assert refused(answer(c, D.MEC_CMD_ARM), D.MAVLINK_MSG_ID_MEC_COMMAND)
            assert mode_now(c) == D.MEC_MODE_DISARMED
        # a keyed client: its commands and parameter sets are taken, the robot's answers verified
        with closing(MavClient(s.address, secret_key=KEY)) as k:
            assert k.command(D.MEC_CMD_ARM)["error"] == 0
            m = signed_reply(k, ["HEARTBEAT"])
            assert m is not None and m.get_signed() and m.custom_mode == D.MEC_MODE_IDLE  # verified
            assert k.command(D.MEC_CMD_DISARM)["mode"] == D.MEC_MODE_DISARMED
            k.param_set("TLM_POSE_HZ", 3)
            deadline = time.monotonic() + 2.0
            value = None
            while value is None and time.monotonic() < deadline:
                r = k.recv("PARAM_VALUE", 0.5)
                if r is not None and r[1]["param_id"] == "TLM_POSE_HZ":
                    value = r[1]["param_value"]
            assert value == 3.0


def test_setup_signing_provisions_and_protects_the_key():
    with SitlProcess(speedup=1.0) as s:
        with closing(MavClient(s.address)) as c:
            # no key yet: everything is taken, including the first key
            assert c.command(D.MEC_CMD_ARM)["error"] == 0
            assert c.command(D.MEC_CMD_DISARM)["error"] == 0
            c.setup_signing(KEY)
            assert signed_reply(c, ["HEARTBEAT"]) is not None
            c.send("MEC_COMMAND", ARM)
            assert refused(answer(c, D.MEC_CMD_ARM), D.MAVLINK_MSG_ID_MEC_COMMAND)
            # unsigned, or signed with another key: the key cannot be replaced
            c.setup_signing(OTHER)
            r = c.recv("MEC_EVENT", 1.5)
            assert r is not None and refused(r, D.MAVLINK_MSG_ID_SETUP_SIGNING)
        with closing(MavClient(s.address, secret_key=OTHER)) as w:
            w.setup_signing(bytes(32))
            time.sleep(0.2)
        with closing(MavClient(s.address)) as c:
            c.send("MEC_COMMAND", ARM)                  # still keyed: the clear was refused
            assert refused(answer(c, D.MEC_CMD_ARM), D.MAVLINK_MSG_ID_MEC_COMMAND)
        with closing(MavClient(s.address, secret_key=KEY)) as k:
            assert k.command(D.MEC_CMD_ARM)["error"] == 0
            assert k.command(D.MEC_CMD_DISARM)["error"] == 0
            # signed with the current key: cleared
            k.setup_signing(bytes(32))
            time.sleep(0.2)
        with closing(MavClient(s.address)) as c:
            assert c.command(D.MEC_CMD_ARM)["error"] == 0
            assert signed_reply(c, ["HEARTBEAT"], signed=False) is not None
