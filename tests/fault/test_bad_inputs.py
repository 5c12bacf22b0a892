"""Bad inputs against the whole simulated robot, and the table of docs/bad-inputs.md.

The table names, for every kind of bad input, the MEC_ERROR code it gets, the sentence the
host prints for that code and the tests that prove it; test_table_* checks that every code is
defined in shared/protocol/mecanum.xml with exactly that sentence and that every named test
exists. The other tests here are the rows no other test covers end to end.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from fault_support import CMD, ERR, KIND, MODE, collect, run_records, set_param, status
from mecanum.link.definitions import describe_error, dialect_enums
from mecanum.link.upload import HostUpload
from mecanum.sitl import MavClient, SitlError, SitlProcess, upload

ROOT = Path(__file__).resolve().parents[2]
TABLE = ROOT / "docs" / "bad-inputs.md"
REPLIES = ["MEC_EVENT", "MEC_TRAJ_RESULT", "MEC_TRAJ_ACK", "MEC_COMMAND_ACK", "PARAM_VALUE", "COMMAND_ACK"]


def _rows() -> list[list[str]]:
    rows = []
    for line in TABLE.read_text().splitlines():
        if line.startswith("| ") and not line.startswith("| bad input") and not set(line) <= set("|- "):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            assert len(cells) == 4, line
            rows.append(cells)
    return rows


def test_table_codes_are_defined_with_the_sentence_the_host_prints():
    errors = dialect_enums()["MEC_ERROR"]
    rows = _rows()
    assert len(rows) >= 20
    for inp, code, sentence, _ in rows:
        names = re.findall(r"`(MEC_ERROR_[A-Z0-9_]+)`", code)
        if not names:
            assert code.startswith("none"), f"{inp}: code cell must name MEC_ERROR_* or say none: {code}"
            continue
        for n in names:
            assert n in errors, f"{inp}: {n} is not in MEC_ERROR of mecanum.xml"
        value = errors[names[0]][0]
        assert sentence == describe_error(value), f"{inp}: the host prints {describe_error(value)!r}"


def test_table_tests_exist():
    for inp, _, _, tests in _rows():
        refs = re.findall(r"`([\w/.-]+\.py)::(\w+)`", tests)
        assert refs, f"{inp}: no test named"
        for path, name in refs:
            f = ROOT / path
            assert f.is_file(), f"{inp}: {path} does not exist"
            assert re.search(rf"^\s*def {name}\(", f.read_text(), re.M), f"{inp}: no test {name} in {path}"


@pytest.fixture
def robot():
    with SitlProcess(speedup=1.0, profile="kit-100mm") as s:
        c = MavClient(s.address)
        try:
            yield c
        finally:
            c.close()


def test_malformed_frames_are_dropped_and_change_nothing(robot):
    c = robot
    good = c.codec.encode("MEC_COMMAND", {"target_system": 1, "target_component": 1,
                                          "command": CMD["MEC_CMD_ARM"], "traj_id": 0})
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0x01
    truncated = good[:-3]
    # A frame cut short takes the next bytes as its end (and fails its checksum), so it goes first,
    # with bytes that are no frame after it.
    c.conn.write(truncated)
    c.conn.write(b"\x00\xfe\x55garbage")
    c.conn.write(bytes(bad_crc))
    assert not collect(c, REPLIES, 0.5)
    assert status(c)["mode"] == MODE["MEC_MODE_DISARMED"]            # the ARM never arrived
    # The parser resynchronises: the next good frame is answered.
    assert c.command(CMD["MEC_CMD_ARM"])["mode"] == MODE["MEC_MODE_IDLE"]


def test_unknown_message_is_ignored(robot):
    c = robot
    c.conn.mav.command_long_send(1, 1, 245, 0, 1, 0, 0, 0, 0, 0, 0)    # common.xml, not served
    assert not collect(c, REPLIES, 0.5)
    assert status(c)["mode"] == MODE["MEC_MODE_DISARMED"]


def _refusal(c: MavClient, seconds: float = 1.0) -> dict:
    for name, f in collect(c, ["MEC_EVENT"], seconds, until=lambda n, f: f["kind"] == KIND["MEC_EVENT_KIND_REFUSED"]):
        if f["kind"] == KIND["MEC_EVENT_KIND_REFUSED"]:
            return f
    raise AssertionError("no MEC_EVENT REFUSED")


def test_out_of_range_nan_and_unknown_values_are_refused(robot):
    c = robot
    assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
    c.send("MEC_TELEOP", {"vx_mm_s": 30000, "vy_mm_s": 0, "omega_mrad_s": 0})
    assert _refusal(c)["error"] == ERR["MEC_ERROR_ARG"]
    assert status(c)["mode"] == MODE["MEC_MODE_IDLE"]
    c.conn.mav.send(c.conn.mav.mec_command_encode(1, 1, 99, 0))       # no such MEC_CMD
    ack = c.recv("MEC_COMMAND_ACK", 1.0)
    assert ack is not None and ack[1]["error"] == ERR["MEC_ERROR_ARG"]
    c.conn.mav.param_set_send(1, 1, b"TLM_POSE_HZ", float("nan"), 6)
    assert _refusal(c)["error"] == ERR["MEC_ERROR_PARAM_TYPE"]
    c.conn.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, 6)
    assert _refusal(c)["error"] == ERR["MEC_ERROR_PARAM_NAME"]
    assert set_param(c, "ENC_CPR", 0) == 38912.0                      # unchanged
    c.conn.mav.send(c.conn.mav.mec_param_set_encode(1, 1, 9999, 1))
    r = c.recv("MEC_PARAM_VALUE", 1.0)
    assert r is not None and r[1]["error"] == ERR["MEC_ERROR_PARAM_INDEX"]


def test_upload_messages_out_of_session_and_beyond_the_count(robot):
    c = robot
    c.send("MEC_TRAJ_END", {"traj_id": 9})
    r = c.recv("MEC_TRAJ_RESULT", 1.0)
    assert r is not None and r[1]["result"] == 2 and r[1]["error"] == ERR["MEC_ERROR_PROTO_SESSION"]
    recs = run_records(1.0)
    host = HostUpload(10, recs)
    for name, fields in host.start():
        c.send(name, fields)
    assert c.recv("MEC_TRAJ_ACK", 1.0) is not None
    c.send("MEC_TRAJ_SEGMENT", dict(traj_id=10, seq=len(recs) + 5, **recs[1]))
    assert not collect(c, REPLIES, 0.5)                    # dropped without a reply
    c.send("MEC_TRAJ_SEGMENT", dict(traj_id=10, seq=1, **recs[1]))
    c.send("MEC_TRAJ_END", {"traj_id": 10})
    r = c.recv("MEC_TRAJ_ACK", 1.0)
    # Record 1 is in, record 0 missing, and nothing beyond: the stray record was not stored.
    assert r is not None and r[1]["base_seq"] == 0 and r[1]["received_mask"] == 1


def test_begin_with_the_running_trajectory_id_is_busy(robot):
    c = robot
    assert set_param(c, "TLM_TRAJ_HZ", 20) == 20.0
    assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
    assert upload(c, 12, run_records(3.0)).accepted
    assert c.command(CMD["MEC_CMD_START"], 12)["error"] == 0
    host = HostUpload(12, run_records(1.0))
    for name, fields in host.start():
        c.send(name, fields)
    r = c.recv("MEC_TRAJ_RESULT", 1.0)
    assert r is not None and r[1]["error"] == ERR["MEC_ERROR_PROTO_BUSY"]
    assert status(c)["active_traj_id"] == 12


def test_profile_that_does_not_parse_is_refused(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(SitlError, match="bad.yaml"):
        SitlProcess(profile=bad)


def test_corrupt_flash_boots_with_the_profile(tmp_path):
    flash = tmp_path / "flash.bin"
    flash.write_bytes(bytes(range(256)) * 128)             # neither erased nor a record
    with SitlProcess(speedup=1.0, profile="kit-100mm", flash=flash) as s:
        assert s.storage == "corrupt"
        c = MavClient(s.address)
        try:
            assert status(c)["mode"] == MODE["MEC_MODE_DISARMED"]
            from fault_support import read_param

            assert read_param(c, "ENC_CPR") == 38912.0
            # The next save writes a good record over the damaged sectors.
            assert set_param(c, "SLIP_THR_MRADS", 999) == 999.0
            time.sleep(0.1)
        finally:
            c.close()
    with SitlProcess(speedup=1.0, profile="kit-100mm", flash=flash) as s:
        assert s.storage == "ok"
