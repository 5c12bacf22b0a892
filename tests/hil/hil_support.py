"""Scenario bodies shared by the HIL test modules (not tests themselves)."""

from __future__ import annotations

import time

import numpy as np

from mecanum.hil.scenario import enum, set_param

CMDS = enum("MEC_CMD")
MODE = enum("MEC_MODE")
KIND = enum("MEC_EVENT_KIND")
ERR = enum("MEC_ERROR")


def teleop(c, vx_mm_s: int, duration_s: float) -> None:
    """MEC_TELEOP every 50 ms of wall time for duration_s."""
    t_end = time.monotonic() + duration_s
    while time.monotonic() < t_end:
        c.send("MEC_TELEOP", {"vx_mm_s": vx_mm_s, "vy_mm_s": 0, "omega_mrad_s": 0})
        time.sleep(0.05)


def emergency_stop(target, c, facts) -> None:
    """Teleop, then ESTOP: 0 V from the acknowledgement on, the wheels coasting, commands
    refused until CLEAR. On a target with a plant (QEMU), the board's own outputs too: from
    the ESTOP tick on, the HAL is disarmed and the plant gets 0 V."""
    wheel_hz = 200
    assert set_param(c, "TLM_WHEEL_HZ", wheel_hz) == wheel_hz
    assert c.command(CMDS["MEC_CMD_ARM"], timeout_s=5.0)["error"] == 0
    teleop(c, 300, 0.6)
    ack = c.command(CMDS["MEC_CMD_ESTOP"], timeout_s=5.0)
    assert ack["error"] == 0 and ack["mode"] == MODE["MEC_MODE_ESTOP"]
    # every wheel sample after the acknowledgement: zero volts; the wheels coast down
    samples = []
    while len(samples) < 4 * 50:  # 250 ms of robot time
        r = c.recv("MEC_WHEEL_STATE", 5.0)
        assert r is not None, "no wheel telemetry after the emergency stop"
        samples.append(r[1])
    assert all(s["voltage_mv"] == 0 for s in samples)
    first = [s for s in samples[:4]]
    print(f"{target.name} emergency stop: volts 0 from the first sample; wheel rates then "
          f"{[s['rate_mrad_s'] for s in first]} mrad/s, after {len(samples) // 4 * 1000 // wheel_hz} ms "
          f"{[s['rate_mrad_s'] for s in samples[-4:]]} mrad/s")
    # it was moving, and coasts (not driven: the back-EMF braking slows it down)
    assert sum(abs(s["rate_mrad_s"]) for s in samples[:4]) > 0
    assert sum(abs(s["rate_mrad_s"]) for s in samples[-4:]) < sum(abs(s["rate_mrad_s"]) for s in samples[:4])
    c.send("MEC_TELEOP", {"vx_mm_s": 0, "vy_mm_s": 200, "omega_mrad_s": 0})
    deadline = time.monotonic() + 5.0
    ev = None
    while time.monotonic() < deadline:
        ev = c.recv("MEC_EVENT", 1.0)
        if ev is not None and ev[1]["kind"] == KIND["MEC_EVENT_KIND_REFUSED"]:
            break
    assert ev is not None and ev[1]["error"] == ERR["MEC_ERROR_STATE"]
    for cmd in ("MEC_CMD_ARM", "MEC_CMD_START", "MEC_CMD_RESUME", "MEC_CMD_DISARM"):
        a = c.command(CMDS[cmd], 1, timeout_s=5.0)
        assert a["error"] == ERR["MEC_ERROR_STATE"] and a["mode"] == MODE["MEC_MODE_ESTOP"], cmd
    assert c.command(CMDS["MEC_CMD_CLEAR"], timeout_s=5.0)["mode"] == MODE["MEC_MODE_DISARMED"]
    if target.has_plant:
        c.close()
        target.stop()
        rec = target.record
        stopped = np.nonzero(rec["mode"] == MODE["MEC_MODE_ESTOP"])[0]
        assert len(stopped) > 100
        first = int(stopped[0])
        assert np.all(rec["armed"][first:] == 0)
        assert all(np.all(rec[f"volt_{i}"][first:] == 0.0) for i in (1, 2, 3, 4))
        assert np.any(rec["armed"][:first] == 1)
