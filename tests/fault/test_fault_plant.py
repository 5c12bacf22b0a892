"""Plant faults in SITL (--fault), scheduled from the start of a trajectory, in lockstep.

Expected outcomes (docs/sitl.md, "Fault injection"):
- encoder glitch beyond the controller's plausibility limit (a count change in one tick that
  means a wheel rate above MEC_GEOM_RATE_MARGIN = 4 times the no-load rate at the supply limit:
  1,074 counts for the kit robot; on 16- or 32-bit counters) or beyond
  MEC_ODOM_MAX_DELTA_COUNTS = 2^24: the step is refused, the fault ENCODER latches (MEC_EVENT
  FAULT_SET, MEC_STATUS.fault_flags), the mode is FAULT with zero voltages at once, START is
  refused until CLEAR;
- a glitch inside the limit is indistinguishable from motion: the pose estimate jumps by what
  those counts mean (a few mm at most), no fault, the run goes on and ends at rest.
- stalled motor (its driver output held at 0 V) and supply sag (the bus at a fraction of its
  nominal voltage): the firmware cannot measure either, so they show as what they do: the
  tracking error exceeds TRACK_ERR_MM and the TRACKING limit event is reported; the run is not
  latched and ends at rest (IDLE).
A run without a fault, with the same threshold, reports no TRACKING event.
The same faults injected during the run with MAV_CMD_INJECT_FAILURE (SITL's --inject) have the
same outcomes; without --inject the command is denied and changes nothing.
"""

from __future__ import annotations

import pytest

from pymavlink.dialects.v20 import common as mav

from fault_support import CMD, ERR, FAULT, KIND, MODE, collect, run_records, set_param, wait_mode
from mecanum.sitl import MavClient, SitlProcess, upload


def _run(faults: list[str], track_err_mm: int = 20, params: dict[str, int] | None = None, inject=None):
    """Runs the test trajectory with the fault schedule (and inject(client) right after START);
    returns (messages, client, process) with the process still running (the caller closes both)."""
    # Lockstep runs the trajectory before an injected command could arrive: real time then.
    s = SitlProcess(speedup=1.0, lockstep=inject is None, profile="kit-100mm",
                    faults=faults, params=params, inject=inject is not None).start()
    c = MavClient(s.address)
    assert set_param(c, "TRACK_ERR_MM", track_err_mm) == track_err_mm
    assert set_param(c, "TLM_WHEEL_HZ", 100) == 100.0
    assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
    assert upload(c, 7, run_records(3.0)).accepted
    assert c.command(CMD["MEC_CMD_START"], 7)["error"] == 0
    if inject is not None:
        inject(c)
    msgs = collect(c, ["MEC_EVENT", "MEC_STATUS", "MEC_WHEEL_STATE", "MEC_TRAJ_PROGRESS"], 8.0,
                   until=lambda n, f: n == "MEC_STATUS" and f["mode"] in (MODE["MEC_MODE_IDLE"], MODE["MEC_MODE_FAULT"]))
    return msgs, c, s


def _events(msgs, kind: int, flag: int):
    return [f for n, f in msgs if n == "MEC_EVENT" and f["kind"] == kind and f["flag"] == flag]


def test_no_fault_no_tracking_event():
    msgs, c, s = _run([])
    try:
        assert msgs[-1][1]["mode"] == MODE["MEC_MODE_IDLE"]
        assert not _events(msgs, KIND["MEC_EVENT_KIND_LIMIT"], FAULT["MEC_FAULT_TRACKING"])
    finally:
        c.close()
        s.stop()


@pytest.mark.parametrize("glitch, params", [
    ("run+0.5:encoder:2:33554432", {"ENC_BITS": 32}),  # beyond 2^24 counts
    ("run+0.5:encoder:2:20000", None),                 # 16-bit counters, beyond the plausible rate
    # beyond it (1,074 counts) whatever the wheel's own motion in that tick (< 270 counts)
    ("run+0.5:encoder:2:1400", None),
])
def test_encoder_glitch_latches_an_encoder_fault_and_stops(glitch, params):
    msgs, c, s = _run([glitch], params=params)
    try:
        last = msgs[-1][1]
        assert last["mode"] == MODE["MEC_MODE_FAULT"] and last["fault_flags"] & FAULT["MEC_FAULT_ENCODER"]
        fault_set = _events(msgs, KIND["MEC_EVENT_KIND_FAULT_SET"], FAULT["MEC_FAULT_ENCODER"])
        assert fault_set and fault_set[0]["value"] == ERR["MEC_ERROR_ODOM_DELTA"]
        # Progress stopped where the glitch came, not at the end of the trajectory.
        t_ms = max(f["time_ms"] for n, f in msgs if n == "MEC_TRAJ_PROGRESS")
        assert 400 <= t_ms <= 600
        # Motors off from then on.
        after = collect(c, ["MEC_WHEEL_STATE"], 0.3)
        assert after and all(f["voltage_mv"] == 0 for _, f in after)
        assert c.command(CMD["MEC_CMD_START"], 7)["error"] == ERR["MEC_ERROR_STATE"]
        assert c.command(CMD["MEC_CMD_CLEAR"])["mode"] == MODE["MEC_MODE_DISARMED"]
    finally:
        c.close()
        s.stop()


def test_glitch_inside_the_plausible_rate_is_motion():
    # 500 counts plus the wheel's own motion (< 270 counts in a tick) stay below 1,074
    msgs, c, s = _run(["run+0.5:encoder:2:500"])
    try:
        assert msgs[-1][1]["mode"] == MODE["MEC_MODE_IDLE"]
        assert not [f for n, f in msgs if n == "MEC_STATUS" and f["fault_flags"]]
        assert not _events(msgs, KIND["MEC_EVENT_KIND_FAULT_SET"], FAULT["MEC_FAULT_ENCODER"])
    finally:
        c.close()
        s.stop()


@pytest.mark.parametrize("fault", ["run+0.3:stall:1", "run+0.3:sag:0.2"])
def test_stall_and_sag_are_reported_as_tracking_limits(fault):
    msgs, c, s = _run([fault])
    try:
        assert _events(msgs, KIND["MEC_EVENT_KIND_LIMIT"], FAULT["MEC_FAULT_TRACKING"]), fault
        assert msgs[-1][1]["mode"] == MODE["MEC_MODE_IDLE"]
        assert wait_mode(c, MODE["MEC_MODE_IDLE"], 1.0) is not None
    finally:
        c.close()
        s.stop()


def _inject(c: MavClient, unit: int, ftype: int, instance: int, value: float = 0.0) -> int:
    c.conn.mav.command_long_send(1, 1, mav.MAV_CMD_INJECT_FAILURE, 0, unit, ftype, instance, value, 0, 0, 0)
    for _, f in collect(c, ["COMMAND_ACK"], 2.0, until=lambda n, f: f["command"] == mav.MAV_CMD_INJECT_FAILURE):
        if f["command"] == mav.MAV_CMD_INJECT_FAILURE:
            return f["result"]
    raise AssertionError("no COMMAND_ACK for MAV_CMD_INJECT_FAILURE")


@pytest.mark.parametrize("unit, ftype, instance, value", [
    (mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, 1, 0.0),        # stall of wheel 1
    (mav.FAILURE_UNIT_SYSTEM_BATTERY, mav.FAILURE_TYPE_WRONG, 0, 0.2),    # supply at 20 %
])
def test_injected_faults_are_reported_as_tracking_limits(unit, ftype, instance, value):
    results = []
    msgs, c, s = _run([], inject=lambda cl: results.append(_inject(cl, unit, ftype, instance, value)))
    try:
        assert results == [mav.MAV_RESULT_ACCEPTED]
        assert _events(msgs, KIND["MEC_EVENT_KIND_LIMIT"], FAULT["MEC_FAULT_TRACKING"])
        assert msgs[-1][1]["mode"] == MODE["MEC_MODE_IDLE"]
    finally:
        c.close()
        s.stop()


def test_injection_is_denied_unless_enabled_and_checked():
    with SitlProcess(speedup=1.0, profile="kit-100mm") as s:
        c = MavClient(s.address)
        try:
            assert _inject(c, mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, 1) == mav.MAV_RESULT_DENIED
        finally:
            c.close()
    with SitlProcess(speedup=1.0, profile="kit-100mm", inject=True) as s:
        c = MavClient(s.address)
        try:
            assert _inject(c, mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF, 0) == mav.MAV_RESULT_UNSUPPORTED
            assert _inject(c, mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, 7) == mav.MAV_RESULT_DENIED
            assert _inject(c, mav.FAILURE_UNIT_SYSTEM_BATTERY, mav.FAILURE_TYPE_WRONG, 0, 1.5) == mav.MAV_RESULT_DENIED
            assert _inject(c, mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OK, 0) == mav.MAV_RESULT_ACCEPTED
        finally:
            c.close()
