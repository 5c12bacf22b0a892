"""Scenario bodies shared by the HIL test modules (not tests themselves)."""

from __future__ import annotations

import math
import time

import numpy as np

from mecanum import traj as T
from mecanum.hil.measures import measured_turns, plant_deviation, stop_duration_s, tracking_bound, wheel_turns
from mecanum.hil.scenario import enum, run_trajectory, set_param, wait_mode

CMDS = enum("MEC_CMD")
MODE = enum("MEC_MODE")
KIND = enum("MEC_EVENT_KIND")
FAULT = enum("MEC_FAULT")
ERR = enum("MEC_ERROR")
UPLOAD_SEGMENTS_MAX = 32  # the STM32F4 image's upload buffers (main_app.c): the smallest target

# The trajectories start where a fresh robot stands (the origin, heading 0) and from rest.
TRAJECTORIES = {
    "figure_eight": lambda: T.ramped(T.figure_eight(0.8, 0.4, 4.0, heading="sinusoid", psi_amplitude_rad=0.3), 0.5),
    "strafing_square": lambda: T.strafing_polygon(4, 0.2, 1.0, center_m=(-0.2, 0.0)),
    "rotation_in_place": lambda: T.rotation(math.pi, 1.5),
    "diagonal": lambda: T.line((0.0, 0.0, 0.0), (0.5, 0.5, 0.0), 1.5),
}


def records(name: str) -> list[dict[str, int]]:
    seg = T.cut(TRAJECTORIES[name](), knot_spacing_s=0.25)
    assert seg.count <= UPLOAD_SEGMENTS_MAX, (name, seg.count)
    return seg.record_dicts()


def track_within_the_bound(target, c, facts, name: str, traj_id: int = 7):
    """Runs trajectory ``name`` (tracking at 1 kHz, wheels at the target's wheel_hz): every
    control period reported, each wheel turned as the model's inverse kinematics say (net turn
    within what the tracking bound allows, and the turning ones at least 90 % of the model's
    travel: sampled, a reversal inside a sample is missed), voltages inside the supply, the worst
    tracking error within the bound; on a target with a plant, the plant's true pose too.
    Returns the Run."""
    recs = records(name)
    run = run_trajectory(c, traj_id, recs, wheel_hz=target.wheel_hz)
    err = run.tracking()
    duration_ms = sum(r["duration_us"] for r in recs) / 1000
    # the whole trajectory ran, one sample per control period (TLM_TRAJ_HZ = 1000)
    assert len(err) >= duration_ms - 2 and err[-1, 0] >= duration_ms - 2, (len(err), err[-1, 0])
    w = run.wheels()
    pos_mm, psi_mrad = tracking_bound(facts, recs)
    # the robot moved, each wheel as the path needs (on the diagonal, wheels 1 and 4 stand still)
    want = wheel_turns(facts, recs, pos_mm, psi_mrad)
    got = measured_turns(facts, w["counts"][w["running"]])
    assert np.all(np.abs(got["net"] - want["net"]) <= want["net_tol"]), (got["net"], want["net"], want["net_tol"])
    assert want["travel"].max() > 1000
    assert np.all(got["travel"] >= 0.9 * want["travel"] - want["net_tol"]), (got["travel"], want["travel"])
    worst = np.abs(err[:, 1:]).max(axis=0)
    print(f"{target.name} {name}: worst tracking error x {worst[0]:.0f} mm, y {worst[1]:.0f} mm, "
          f"heading {worst[2]:.0f} mrad (bounds {pos_mm} mm, {psi_mrad} mrad), {len(err)} samples, "
          f"wheels at {run.wheel_hz} Hz")
    # the bound assumes no saturation: the commanded voltages stayed inside the supply
    assert np.abs(w["voltage_mv"]).max() < facts.supply_v * 1000
    assert worst[0] <= pos_mm and worst[1] <= pos_mm and worst[2] <= psi_mrad
    if target.has_plant:
        # the truth behind the robot's estimate, resolved in micrometres (docs/hil.md)
        c.close()
        target.stop()
        dev = plant_deviation(facts, target.record, recs)
        print(f"{target.name} {name}: plant pose vs reference x {dev[0] * 1e6:.0f} um, y {dev[1] * 1e6:.0f} um, "
              f"heading {dev[2] * 1e6:.0f} urad")
        assert dev[0] * 1e3 <= pos_mm and dev[1] * 1e3 <= pos_mm and dev[2] * 1e3 <= psi_mrad
    return run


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


def link_loss_watchdog(target, c, facts) -> None:
    """Teleop commands stop mid-run; the watchdog fires WDG_TIMEOUT_MS after the last one (the
    robot's account: its fault event's value) and the controlled stop brings the wheels to rest
    within the planned stop duration (robot time: wheel telemetry samples)."""
    timeout_ms, wheel_hz, vx = 400, 200, 300
    assert set_param(c, "WDG_TIMEOUT_MS", timeout_ms) == timeout_ms
    assert set_param(c, "TLM_WHEEL_HZ", wheel_hz) == wheel_hz
    dec_mm_s2, dec_mrad_s2 = 2000, 8000
    assert set_param(c, "STOP_DEC_MM_S2", dec_mm_s2) == dec_mm_s2
    assert set_param(c, "STOP_DEC_MRAD_S2", dec_mrad_s2) == dec_mrad_s2
    assert c.command(CMDS["MEC_CMD_ARM"], timeout_s=5.0)["error"] == 0
    teleop(c, vx, 1.0)
    # the link is lost here: nothing more is sent
    rest_rate = 2 * math.pi / facts.counts_per_rev / facts.period_s  # one count per tick, rad/s
    fault_ms = None
    after_fault = 0
    moving = False
    rest_after_ms = None
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline and rest_after_ms is None:
        r = c.recv(["MEC_WHEEL_STATE", "MEC_EVENT"], 1.0)
        if r is None:
            continue
        name, f = r
        if name == "MEC_EVENT":
            if f["kind"] == KIND["MEC_EVENT_KIND_FAULT_SET"] and f["flag"] == FAULT["MEC_FAULT_WATCHDOG"]:
                fault_ms = f["value"]
            continue
        if f["wheel"] != 4:
            continue
        fast = abs(f["rate_mrad_s"]) * 1e-3 > rest_rate
        moving = moving or fast
        if fault_ms is not None:
            after_fault += 1
            if not fast:
                rest_after_ms = fault_ms + after_fault * 1000 / wheel_hz
    assert moving, "the robot never moved under teleop"
    assert fault_ms is not None, "no watchdog fault event"
    period_ms = facts.period_s * 1000
    assert timeout_ms <= fault_ms <= timeout_ms + period_ms
    assert rest_after_ms is not None, "the wheels did not come to rest"
    stop_ms = 1000 * stop_duration_s(vx * 1e-3, 0.0, dec_mm_s2, dec_mrad_s2)
    bound_ms = timeout_ms + period_ms + stop_ms + 1000 / wheel_hz
    print(f"{target.name} link loss: watchdog fired {fault_ms} ms after the last command (timeout "
          f"{timeout_ms} ms); wheels at rest {rest_after_ms:.0f} ms after the last command (bound {bound_ms:.0f} ms: "
          "timeout, one tick, the planned stop, one telemetry period)")
    assert rest_after_ms <= bound_ms
    assert wait_mode(c, MODE["MEC_MODE_FAULT"], 5.0)
    assert c.command(CMDS["MEC_CMD_ARM"], timeout_s=5.0)["error"] == ERR["MEC_ERROR_STATE"]
    assert c.command(CMDS["MEC_CMD_CLEAR"], timeout_s=5.0)["mode"] == MODE["MEC_MODE_DISARMED"]
