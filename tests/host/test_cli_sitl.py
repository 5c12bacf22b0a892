"""``mecanum sitl``: the SITL program in the foreground, its address printed, stopped cleanly by
Ctrl-C (SIGINT to the terminal's process group, as a terminal sends it)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

from mecanum.cli import run
from mecanum.sitl import binary_path


def _needs_sitl():
    if not binary_path().is_file():
        pytest.skip(f"{binary_path()} not built: run make sitl-bin")


def _start(*argv):
    return subprocess.Popen([sys.executable, "-m", "mecanum", "sitl", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


def _address(p) -> str:
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        m = re.search(r"listening: connect with --connect (tcp:127\.0\.0\.1:\d+)", line)
        if m:
            return m.group(1)
        if not line and p.poll() is not None:
            break
    raise AssertionError("mecanum sitl printed no address")


def test_sitl_runs_in_the_foreground_and_stops_on_ctrl_c():
    _needs_sitl()
    from mecanum.params import ParamClient

    p = _start("--tcp", "0")
    try:
        address = _address(p)
        with ParamClient(address) as c:
            assert c.get("CTRL_PERIOD_US") == 1000
        os.killpg(p.pid, signal.SIGINT)     # Ctrl-C reaches the tool and the SITL program
        out, _ = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 0, out
    assert "SITL stopped" in out and "sitl: ticks" in out and "Traceback" not in out


def test_sitl_with_a_duration_exits_by_itself():
    _needs_sitl()
    p = _start("--tcp", "0", "--speedup", "20", "--duration", "1")
    try:
        _address(p)
        out, _ = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 0 and "SITL exited with status 0" in out, out


def test_sitl_not_built_says_how_to_build_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MECANUM_SITL_BIN", str(tmp_path / "no-such-sitl"))
    assert run(["sitl", "--tcp", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mecanum sitl: no SITL program at") and "make sitl-bin" in err[0]


def test_sitl_port_in_use_is_one_sentence(capsys):
    _needs_sitl()
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert run(["sitl", "--tcp", str(port)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mecanum sitl: TCP port {port} is in use (another SITL or ground station?): choose "
                   "another with --tcp PORT, or --tcp 0 for a free one"]


def test_sitl_with_a_profile_simulates_that_robot():
    _needs_sitl()
    from mecanum.params import ParamClient
    from mecanum.sitl import process

    if not hasattr(process, "profile_params"):
        pytest.skip("mecanum.sitl has no profile support")
    expected = process.profile_params("kit-100mm")
    p = _start("--tcp", "0", "--profile", "kit-100mm")
    try:
        address = _address(p)
        with ParamClient(address) as c:
            got = c.list()
        os.killpg(p.pid, signal.SIGINT)
        p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert {k: got[k] for k in expected} == expected
    assert expected["WHEEL_R_UM"] != 10000  # not the table's default: the profile's robot


def test_sitl_with_a_flash_file_keeps_parameters_across_restarts(tmp_path):
    _needs_sitl()
    from mecanum.params import ParamClient

    flash = tmp_path / "robot.flash"
    for value in (9, None):
        p = _start("--tcp", "0", "--flash", str(flash))
        try:
            address = _address(p)
            with ParamClient(address) as c:
                if value is not None:
                    assert c.set("TLM_HB_HZ", value) == value
                    time.sleep(0.2)  # saved while disarmed, within a few ticks
                else:
                    assert c.get("TLM_HB_HZ") == 9
            os.killpg(p.pid, signal.SIGINT)
            out, _ = p.communicate(timeout=10)
            assert p.returncode == 0, out
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
