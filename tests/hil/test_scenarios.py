"""HIL scenarios on the chosen target (--target, default sitl; docs/hil.md).

Each test starts a fresh robot, drives it over MAVLink as an operator's tools would, and checks
what the robot itself reports: tracking errors against bounds computed from the robot's
parameters (mecanum.hil.measures), the command watchdog's stop against its timeout and the
planned stop, the emergency stop's latch, and the electrical energy of the minimum-energy
allocation against a naive one. Times are the robot's own (telemetry), not the host's clock.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from mecanum import traj as T
from mecanum.hil.measures import (electrical_energy_telemetry, model_energies, plant_deviation, robot_facts,
                                  stop_duration_s, tracking_bound)
from mecanum.hil.scenario import enum, run_trajectory, set_param, wait_mode

from hil_support import emergency_stop, teleop
from mecanum.hil import TargetUnavailable

CMDS = enum("MEC_CMD")
MODE = enum("MEC_MODE")
KIND = enum("MEC_EVENT_KIND")
FAULT = enum("MEC_FAULT")
ERR = enum("MEC_ERROR")
UPLOAD_SEGMENTS_MAX = 32  # the STM32F4 image's upload buffers (main_app.c): the smallest target


@pytest.fixture(scope="module")
def facts():
    return robot_facts()


# The trajectories start where a fresh robot stands (the origin, heading 0) and from rest.
TRAJECTORIES = {
    "figure_eight": lambda: T.ramped(T.figure_eight(0.8, 0.4, 4.0, heading="sinusoid", psi_amplitude_rad=0.3), 0.5),
    "strafing_square": lambda: T.strafing_polygon(4, 0.2, 1.0, center_m=(-0.2, 0.0)),
    "rotation_in_place": lambda: T.rotation(math.pi, 1.5),
    "diagonal": lambda: T.line((0.0, 0.0, 0.0), (0.5, 0.5, 0.0), 1.5),
}


def _records(name: str) -> list[dict[str, int]]:
    seg = T.cut(TRAJECTORIES[name](), knot_spacing_s=0.25)
    assert seg.count <= UPLOAD_SEGMENTS_MAX, (name, seg.count)
    return seg.record_dicts()


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_trajectory_tracks_within_the_bound(robot, facts, name):
    target, c = robot
    recs = _records(name)
    run = run_trajectory(c, 7, recs)
    err = run.tracking()
    duration_ms = sum(r["duration_us"] for r in recs) / 1000
    # the whole trajectory ran, one sample per control period (TLM_TRAJ_HZ = 1000)
    assert len(err) >= duration_ms - 2 and err[-1, 0] >= duration_ms - 2, (len(err), err[-1, 0])
    w = run.wheels()
    # the robot moved: every wheel turned by more than a few counts
    assert np.all(np.ptp(w["counts"][w["running"]], axis=0) > 100), np.ptp(w["counts"], axis=0)
    pos_mm, psi_mrad = tracking_bound(facts, recs)
    worst = np.abs(err[:, 1:]).max(axis=0)
    print(f"{target.name} {name}: worst tracking error x {worst[0]:.0f} mm, y {worst[1]:.0f} mm, "
          f"heading {worst[2]:.0f} mrad (bounds {pos_mm} mm, {psi_mrad} mrad), {len(err)} samples")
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


TRAILER_ROD_M = 0.5


def _trailer_pull():
    """A straight pull along x, then a turn: the path bends by 45 degrees, the heading with it."""
    return T.piecewise([T.line((0.0, 0.0, 0.0), (0.4, 0.0, 0.0), 1.5),
                        T.line((0.4, 0.0, 0.0), (0.7, 0.3, math.pi / 4), 1.5)], "trailer_pull")


def _with_motor(facts):
    """The plant's robot with a motor of the plant's wheel-side constants (gear 1: C_u = M_stall
    / U_n, C_v = (M_stall - M_n) / omega_n; omega_n chosen to give M_n = M_stall / 2) and its
    supply, for the feasibility check's voltage rows."""
    import dataclasses

    from mecanum.model.motor import Motor

    stall = facts.cu_n_m_per_v * facts.supply_v
    motor = Motor("plant", facts.supply_v, stall / 2, stall / 2 / facts.cv_n_m_s_per_rad, stall)
    return dataclasses.replace(facts.robot, motor=motor, gear_ratio=1.0, supply_voltage_limit_v=facts.supply_v)


def test_trailer_pull(target_name, facts):
    """The plant pulls its passive trailer (firmware/sim/plant.h, hitched at G: the planner's
    trailer, mecanum.traj.feasibility.trailer_path) along a straight pull then a turn that the
    feasibility check accepts for the hitch limit.

    qemu (the plant on the host, recorded every tick): the hitch angle stays within the limit
    all along, and the plant's trailer heading and axle centre match the model's prediction for
    the robot's measured path (the plant's recorded pose, a cubic spline through its 1 ms
    samples). sitl (``--trailer``: the final state printed on exit): the final hitch angle within
    the limit, and the final heading within 2 (e + 1 mm) / l of the model's prediction for the
    planned path, e the worst tracking error the robot reported: pulled forward, the trailer's
    heading error obeys d' = -(v/l) d + dv_perp / l, whose solution is bounded by twice the
    largest perpendicular path error over l (integration by parts; the 1 mm is the reports'
    resolution)."""
    from mecanum.hil.target import QemuTarget, SitlTarget, parse_target
    from mecanum.sitl import MavClient
    from mecanum.traj.feasibility import trailer_path

    kind = parse_target(target_name)
    if not isinstance(kind, (QemuTarget, SitlTarget)):
        pytest.skip(f"trailer pull: on the {target_name} target the plant is a real robot's "
                    "surroundings, with no trailer state to read")
    traj = _trailer_pull()
    limits = T.Limits(trailer_rod_m=TRAILER_ROD_M)
    report = T.check(traj, _with_motor(facts), limits)
    assert report.feasible, report.sentence()
    limit = limits.hitch_limit_rad
    seg = T.cut(traj, knot_spacing_s=0.25)
    assert seg.count <= UPLOAD_SEGMENTS_MAX, seg.count
    recs = seg.record_dicts()
    if isinstance(kind, QemuTarget):
        target = QemuTarget(trailer_length_m=TRAILER_ROD_M)
    else:
        target = SitlTarget(extra_args=["--trailer", repr(TRAILER_ROD_M)])
    try:
        target.start()
    except TargetUnavailable as exc:
        pytest.skip(str(exc))
    c = MavClient(target.address)
    try:
        run = run_trajectory(c, 9, recs)
        err = run.tracking()
        assert len(err) > 0
    finally:
        c.close()
        target.stop()
    if isinstance(target, SitlTarget):
        final = target.trailer_final
        assert final is not None, "SITL printed no trailer state on exit"
        t_end = np.array([0.0, traj.duration_s])
        theta_plan, hitch_plan = trailer_path(traj, t_end, TRAILER_ROD_M)
        e_m = float(np.abs(err[:, 1:3]).max()) * 1e-3
        bound = 2 * (e_m + 1e-3) / TRAILER_ROD_M
        d_theta = abs(final["theta_rad"] - theta_plan[-1])
        print(f"sitl trailer pull: final hitch angle {math.degrees(final['hitch_rad']):.2f} deg (planned "
              f"{math.degrees(hitch_plan[-1]):.2f} deg, limit {math.degrees(limit):.0f} deg); heading vs the "
              f"planned path's {d_theta * 1e3:.3f} mrad (bound {bound * 1e3:.1f} mrad)")
        assert abs(hitch_plan[-1]) > math.radians(5.0)
        assert abs(final["hitch_rad"]) <= limit
        assert d_theta <= bound
        return
    rec = target.record
    running = np.nonzero(rec["mode"] == MODE["MEC_MODE_RUNNING"])[0]
    assert len(running) > 0
    k0 = int(running[0]) - 2              # the robot still at rest (plant_deviation's alignment)
    n = int(round(traj.duration_s / facts.period_s))
    rows = np.arange(k0, k0 + n + 1)
    assert rows[-1] < len(rec["tick"]), "the record ends before the trajectory"
    hitch = rec["hitch_rad"][rows]
    # the trailer swung in the turn, and stayed within the hitch limit
    assert abs(hitch[0]) < 1e-12 and np.abs(hitch).max() > math.radians(10.0)
    assert np.abs(hitch).max() <= limit
    t = (rows - k0) * facts.period_s
    measured = T.from_waypoints(np.column_stack([t, rec["x_m"][rows], rec["y_m"][rows], rec["psi_rad"][rows]]),
                                mode="spline")
    theta_model, _ = trailer_path(measured, t, TRAILER_ROD_M)
    theta = rec["trailer_theta_rad"][rows]
    centre_model = np.column_stack([rec["x_m"][rows] - TRAILER_ROD_M * np.cos(theta_model),
                                    rec["y_m"][rows] - TRAILER_ROD_M * np.sin(theta_model)])
    centre = np.column_stack([rec["trailer_x_m"][rows], rec["trailer_y_m"][rows]])
    d_theta = np.abs(theta - theta_model).max()
    d_centre = np.abs(centre - centre_model).max()
    print(f"qemu trailer pull: largest hitch angle {math.degrees(np.abs(hitch).max()):.1f} deg (limit "
          f"{math.degrees(limit):.0f} deg); plant vs model on the measured path: heading "
          f"{d_theta * 1e6:.2f} urad, axle centre {d_centre * 1e6:.2f} um")
    # the spline's velocity error on a path sampled at 1 ms whose acceleration changes by one
    # control step each tick is far below this; a wrong constraint or rod gives degrees
    assert d_theta < 1e-6 and d_centre < 1e-6


def test_minimum_energy_allocation_uses_less_energy_than_a_naive_one(robot, facts):
    """Measured: the electrical energy from the robot's own wheel telemetry (commanded voltage,
    measured rate, every control period). Naive: the host model on the same uploaded trajectory
    with wheel 4 unpowered (mecanum.hil.measures.model_energies); the firmware has only the
    minimum-energy allocation, so the naive one can only be computed, on the same model the
    firmware's feedforward is built on, and the model's minimum-energy figure checks that the
    measurement is right."""
    target, c = robot
    recs = _records("figure_eight")
    run = run_trajectory(c, 8, recs)
    w = run.wheels()
    rows = w["running"]
    measured = electrical_energy_telemetry(facts, w["voltage_mv"][rows], w["rate_mrad_s"][rows], 1.0 / run.wheel_hz)
    model = model_energies(facts, recs)
    print(f"{target.name} figure-eight energy: measured {measured:.3f} J, model min-energy "
          f"{model['min_energy_j']:.3f} J, naive (wheel 4 unpowered) {model['naive_j']:.3f} J "
          f"({model['naive_j'] / model['min_energy_j']:.2f}x)")
    assert model["naive_j"] > model["min_energy_j"] > 0
    # the measurement agrees with the model's minimum within the rate quantisation's share
    assert abs(measured - model["min_energy_j"]) <= 0.05 * model["min_energy_j"]
    assert measured < model["naive_j"]


def test_link_loss_watchdog_stops_the_wheels_within_its_timeout(robot, facts):
    """Teleop commands stop mid-run; the watchdog fires WDG_TIMEOUT_MS after the last one (the
    robot's account: its fault event's value) and the controlled stop brings the wheels to rest
    within the planned stop duration (robot time: wheel telemetry samples)."""
    target, c = robot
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
          f"{timeout_ms} ms); wheels at rest {rest_after_ms:.0f} ms after the last command (bound {bound_ms:.0f} ms: timeout, one tick, the planned stop, one telemetry period)")
    assert rest_after_ms <= bound_ms
    assert wait_mode(c, MODE["MEC_MODE_FAULT"], 5.0)
    assert c.command(CMDS["MEC_CMD_ARM"], timeout_s=5.0)["error"] == ERR["MEC_ERROR_STATE"]
    assert c.command(CMDS["MEC_CMD_CLEAR"], timeout_s=5.0)["mode"] == MODE["MEC_MODE_DISARMED"]


def test_emergency_stop_cuts_the_motors_and_latches(robot, facts):
    target, c = robot
    emergency_stop(target, c, facts)
