"""SITL as the robot of a profile, with parameters persisting in its emulated flash.

The profile sets the simulated robot and the firmware's parameters; parameters set over MAVLink
are saved (firmware/storage/ format) in the flash file and read back after a restart.
"""

from __future__ import annotations

import time

import pytest

from mecanum.sitl import MavClient, SitlError, SitlProcess
from mecanum.sitl.process import profile_args, profile_params


def read_param(c: MavClient, name: str) -> float:
    """The value of parameter name (PARAM_REQUEST_READ by name)."""
    return c.param_read(name)


def set_param(c: MavClient, name: str, value: int) -> float:
    """PARAM_SET, then the PARAM_VALUE it is answered with (the value after the request)."""
    return c.param_set_answer(name, value)


def test_profile_sets_the_firmware_parameters():
    expected = profile_params("kit-100mm")
    # The profile differs from the table's defaults in what matters to the demo.
    assert expected["ENC_CPR"] == 38912 and expected["WHEEL_R_UM"] == 50000
    with SitlProcess(speedup=1.0, profile="kit-100mm") as s:
        c = MavClient(s.address)
        try:
            for name in ("ENC_CPR", "WHEEL_R_UM", "GEAR_RATIO_MILLI", "SUPPLY_MV", "MOT_M_STALL_UNM",
                         "WHEEL1_Y_UM", "MASS_BODY_MG", "J_WHEEL_S_GMM2"):
                assert read_param(c, name) == float(expected[name]), name
        finally:
            c.close()
    assert s.storage == "none"


def test_parameters_persist_across_restarts(tmp_path):
    flash = tmp_path / "flash.bin"
    with SitlProcess(speedup=1.0, profile="kit-100mm", flash=flash) as s:
        assert s.storage == "blank"
        c = MavClient(s.address)
        try:
            assert set_param(c, "SLIP_THR_MRADS", 4321) == 4321.0      # robot parameter
            assert set_param(c, "TLM_POSE_HZ", 7) == 7.0               # application parameter
            time.sleep(0.1)
        finally:
            c.close()
    assert flash.stat().st_size == 2 * 16384
    # The same flash, another start: the stored values win over the profile's.
    with SitlProcess(speedup=1.0, profile="kit-100mm", flash=flash) as s:
        assert s.storage == "ok"
        c = MavClient(s.address)
        try:
            assert read_param(c, "SLIP_THR_MRADS") == 4321.0
            assert read_param(c, "TLM_POSE_HZ") == 7.0
            assert read_param(c, "ENC_CPR") == 38912.0
        finally:
            c.close()
    # Without the flash file the profile's values come back.
    with SitlProcess(speedup=1.0, profile="kit-100mm") as s:
        c = MavClient(s.address)
        try:
            assert read_param(c, "SLIP_THR_MRADS") == float(profile_params("kit-100mm")["SLIP_THR_MRADS"])
        finally:
            c.close()


def test_killed_process_keeps_what_was_saved(tmp_path):
    flash = tmp_path / "flash.bin"
    s = SitlProcess(speedup=1.0, profile="kit-100mm", flash=flash).start()
    c = MavClient(s.address)
    try:
        assert set_param(c, "RATE_KI_UV_RAD", 123456) == 123456.0
        time.sleep(0.1)
    finally:
        c.close()
        s.kill()
    with SitlProcess(speedup=1.0, profile="kit-100mm", flash=flash) as s2:
        c = MavClient(s2.address)
        try:
            assert read_param(c, "RATE_KI_UV_RAD") == 123456.0
        finally:
            c.close()


def test_bad_profile_flash_and_parameters_are_refused(tmp_path):
    with pytest.raises(SitlError, match="no-such-robot"):
        SitlProcess(profile="no-such-robot")
    with pytest.raises(SitlError, match="params"):
        profile_args(None, {"ENC_CPR": 1.5})
    with pytest.raises(SitlError, match="params"):
        profile_args(None, {"X" * 17: 1})
    bad = tmp_path / "short.bin"
    bad.write_bytes(b"\xff" * 100)
    with pytest.raises(SitlError, match="not a flash image"):
        SitlProcess(flash=bad).start()
    with pytest.raises(SitlError, match="no parameter is named NOPE"):
        SitlProcess(params={"NOPE": 1}).start()
    with pytest.raises(SitlError, match="outside its range"):
        SitlProcess(params={"ENC_BITS": 40}).start()
    with pytest.raises(SitlError, match="--fault wants"):
        SitlProcess(faults=["1:stall:9"]).start()
