"""HIL scenarios on the chosen target (--target, default sitl; docs/hil.md).

Each test starts a fresh robot, drives it as an operator's tools would (MAVLink, or CAN on the
sitl-can and can: targets: the target's client, Target.connect), and checks
what the robot itself reports: tracking errors against bounds computed from the robot's
parameters (mecanum.hil.measures), the command watchdog's stop against its timeout and the
planned stop, the emergency stop's latch, and the electrical energy of the minimum-energy
allocation against a naive one. Times are the robot's own (telemetry), not the host's clock.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanum import traj as T
from mecanum.hil.measures import electrical_energy_telemetry, model_energies, robot_facts
from mecanum.hil.scenario import enum, run_trajectory

from hil_support import (TRAJECTORIES, UPLOAD_SEGMENTS_MAX, emergency_stop, link_loss_watchdog, records,
                         track_within_the_bound)
from mecanum.hil import TargetUnavailable

MODE = enum("MEC_MODE")


@pytest.fixture(scope="module")
def facts():
    return robot_facts()


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_trajectory_tracks_within_the_bound(robot, facts, name):
    target, c = robot
    track_within_the_bound(target, c, facts, name)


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
    else:  # sitl, or sitl-can: the same SITL, reached on CAN
        target = type(kind)(extra_args=["--trailer", repr(TRAILER_ROD_M)])
    try:
        target.start()
    except TargetUnavailable as exc:
        pytest.skip(str(exc))
    c = target.connect()
    try:
        run = run_trajectory(c, 9, recs, wheel_hz=target.wheel_hz)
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
        print(f"{target.name} trailer pull: final hitch angle {math.degrees(final['hitch_rad']):.2f} deg (planned "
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
    measured rate, every control period; every tenth on CAN targets, Target.wheel_hz). Naive:
    the host model on the same uploaded trajectory with wheel 4 unpowered
    (mecanum.hil.measures.model_energies); the firmware has only the minimum-energy allocation,
    so the naive one can only be computed, on the same model the firmware's feedforward is built
    on, and the model's minimum-energy figure checks that the measurement is right."""
    target, c = robot
    recs = records("figure_eight")
    run = run_trajectory(c, 8, recs, wheel_hz=target.wheel_hz)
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
    target, c = robot
    link_loss_watchdog(target, c, facts)


def test_emergency_stop_cuts_the_motors_and_latches(robot, facts):
    target, c = robot
    emergency_stop(target, c, facts)
