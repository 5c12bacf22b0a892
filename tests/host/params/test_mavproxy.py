"""MAVProxy, the standard ground station, on SITL: it fetches every parameter and sets one, and
the robot's value changes (read back through mecanum.params). MAVProxy runs as a subprocess
with its commands on stdin, command line only (no GUI modules)."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mecanum.params import ParamClient, param_specs

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"


def test_mavproxy_lists_and_sets_a_parameter(sitl, tmp_path):
    if not MAVPROXY.is_file():
        pytest.skip("MAVProxy is not installed in the environment (host/requirements.lock)")
    n = len(param_specs())
    p = subprocess.Popen([sys.executable, str(MAVPROXY), "--master", sitl.address, "--no-state",
                          "--default-modules=param", "--dialect=common"],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, cwd=tmp_path)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(p.stdout.readline, "")), daemon=True)
    reader.start()

    def seen(text: str, timeout_s: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(text in line for line in list(lines)):
                return True
            time.sleep(0.05)
        return False

    try:
        assert seen("Detected vehicle 1:1"), "".join(lines)
        p.stdin.write("param fetch\n")
        p.stdin.flush()
        assert seen(f"Received {n} parameters"), "".join(lines)
        p.stdin.write("param set TLM_WHEEL_HZ 7\n")
        p.stdin.flush()
        time.sleep(1.0)
        p.stdin.write("param show TLM_WHEEL_HZ\n")
        p.stdin.flush()
        assert seen("TLM_WHEEL_HZ     7.0"), "".join(lines)
    finally:
        p.stdin.close()
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    # MAVProxy has disconnected (SITL serves one client): our own client reads the new value
    with ParamClient(sitl.address) as c:
        assert c.get("TLM_WHEEL_HZ") == 7
