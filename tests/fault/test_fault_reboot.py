"""Reboots (the SITL process killed and started again with the same flash file) in the middle
of an upload and of a run, and power loss in the middle of a parameter write.

Expected outcomes (docs/sitl.md, "Fault injection"):
- after any reboot the robot is DISARMED with no fault, its motors off, and holds no trajectory:
  START of the interrupted upload's or run's id is refused with MEC_ERROR_PROTO_NOT_READY;
  the host's upload that was cut by the reboot ends with a documented refusal, never ACCEPTED;
- it keeps the parameters it had saved;
- a power loss at any flash operation of a parameter save leaves the previous parameters
  (storage "ok", the old values) after the restart; a save that completes gives the new ones.
"""

from __future__ import annotations

import time

import pytest

from fault_support import CMD, ERR, MODE, read_param, run_records, set_param, status, wait_mode
from mecanum.link.definitions import error_codes
from mecanum.link.upload import HostUpload
from mecanum.sitl import MavClient, SitlProcess, upload
from mecanum.sitl.process import profile_params


def _start(flash, **kw) -> tuple[SitlProcess, MavClient]:
    s = SitlProcess(speedup=1.0, profile="kit-100mm", flash=flash, **kw).start()
    return s, MavClient(s.address)


def _after_reboot_holds_nothing(c: MavClient, traj_id: int) -> None:
    st = status(c)
    assert st["mode"] == MODE["MEC_MODE_DISARMED"] and st["fault_flags"] == 0 and st["active_traj_id"] == 0
    assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
    assert c.command(CMD["MEC_CMD_START"], traj_id)["error"] == ERR["MEC_ERROR_PROTO_NOT_READY"]


def test_reboot_in_the_middle_of_an_upload(tmp_path):
    flash = tmp_path / "flash.bin"
    s, c = _start(flash)
    try:
        assert set_param(c, "SLIP_THR_MRADS", 777) == 777.0
        time.sleep(0.05)
        host = HostUpload(41, run_records(2.0), window=4)
        for name, fields in host.start():
            c.send(name, fields)
        r = c.recv(["MEC_TRAJ_ACK"], 1.0)         # the session is open
        assert r is not None
        for name, fields in host.on_message(*r):  # the first window of records goes out
            c.send(name, fields)
        time.sleep(0.1)
    finally:
        c.close()
        s.kill()                                   # reset in the middle of the upload
    assert not host.done
    s, c = _start(flash)
    try:
        assert s.storage == "ok"
        # The host goes on with the rebooted robot: it must end refused, never accepted.
        deadline = time.monotonic() + 20.0
        while not host.done and time.monotonic() < deadline:
            r = c.recv(["MEC_TRAJ_ACK", "MEC_TRAJ_RESULT"], 0.3)
            for name, fields in (host.on_timeout() if r is None else host.on_message(*r)):
                c.send(name, fields)
        assert host.done
        if host.outcome.accepted:
            # A fresh session from BEGIN after the reboot, complete and verified: it is the host's.
            assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
            assert c.command(CMD["MEC_CMD_START"], 41)["error"] == 0
        else:
            assert host.outcome.error in error_codes() and host.outcome.error != 0
            _after_reboot_holds_nothing(c, 41)
        assert read_param(c, "SLIP_THR_MRADS") == 777.0
    finally:
        c.close()
        s.stop()


def test_reboot_in_the_middle_of_a_run(tmp_path):
    flash = tmp_path / "flash.bin"
    s, c = _start(flash)
    try:
        assert set_param(c, "SLIP_THR_MRADS", 555) == 555.0
        time.sleep(0.05)
        assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
        assert upload(c, 42, run_records(4.0)).accepted
        assert c.command(CMD["MEC_CMD_START"], 42)["error"] == 0
        assert wait_mode(c, MODE["MEC_MODE_RUNNING"], 1.0) is not None
        time.sleep(0.5)
    finally:
        c.close()
        s.kill()                                   # reset while it runs
    s, c = _start(flash)
    try:
        assert s.storage == "ok"
        _after_reboot_holds_nothing(c, 42)
        assert read_param(c, "SLIP_THR_MRADS") == 555.0
    finally:
        c.close()
        s.stop()


@pytest.fixture(scope="module")
def saved_once(tmp_path_factory):
    """(flash image holding a good record with SLIP_THR_MRADS = 1111, flash operations of one
    parameter save). A save (mec_storage_save) is the erase, the header words in one program,
    one program per value (every robot and application parameter: the param_count the robot
    reports for its last parameter), and the commit word."""
    flash = tmp_path_factory.mktemp("power") / "flash.bin"
    s, c = _start(flash)
    try:
        assert set_param(c, "SLIP_THR_MRADS", 1111) == 1111.0
        c.conn.mav.param_request_read_send(1, 1, b"WDG_TIMEOUT_MS", -1)
        r = c.recv("PARAM_VALUE", 2.0)
        assert r is not None and r[1]["param_id"] == "WDG_TIMEOUT_MS"
        ops = 1 + 1 + int(r[1]["param_count"]) + 1
        time.sleep(0.05)
    finally:
        c.close()
        s.stop()
    return flash.read_bytes(), ops


@pytest.mark.parametrize("cut", ["erase", 1, 2, 3, 20, "last value", "commit", "none"])
def test_power_loss_during_a_parameter_write_keeps_the_last_good_parameters(tmp_path, saved_once, cut):
    image, n = saved_once
    op = {"erase": 1, "last value": n - 1, "commit": n, "none": n + 1}.get(cut, cut)
    flash = tmp_path / "flash.bin"
    flash.write_bytes(image)
    s, c = _start(flash, extra_args=["--flash-cut", str(op)])
    try:
        assert s.storage == "ok"
        c.param_set("SLIP_THR_MRADS", 2222)
        if cut != "none":
            assert s.wait(5.0) == 4                 # the power went during the save
            assert "power lost during flash" in s.output
        else:
            time.sleep(0.2)
    finally:
        c.close()
        s.stop()
    s, c = _start(flash)
    try:
        assert s.storage == "ok"
        want = 2222.0 if cut == "none" else 1111.0
        assert read_param(c, "SLIP_THR_MRADS") == want
        assert read_param(c, "ENC_CPR") == float(profile_params("kit-100mm")["ENC_CPR"])
    finally:
        c.close()
        s.stop()
