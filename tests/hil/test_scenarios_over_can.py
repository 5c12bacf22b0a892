"""The HIL scenarios over CAN, on SITL's CAN bus (target sitl-can), in every run of the suite.

test_scenarios.py runs on the chosen target (--target, default sitl over MAVLink); this module
runs the same scenario functions on sitl-can whatever --target says, so that `make test` drives
the robot over CAN too: SITL with its slcan adapter on a free port, reached only through
python-can's ``slcan`` interface on ``socket://`` (mecanum.link.canclient.CanClient). With
--target sitl-can, test_scenarios.py already does that and the copies here skip.

test_can_carries_the_mavlink_telemetry_message_for_message is this module's own: the same
trajectory on SITL over MAVLink and over CAN gives the same telemetry, message for message.
"""

from __future__ import annotations

import pytest

from mecanum.hil import TargetUnavailable
from mecanum.hil.pytest_plugin import target_spec
from mecanum.hil.scenario import run_trajectory
from mecanum.hil.target import CAN_WHEEL_HZ, SitlCanTarget, SitlTarget

from hil_support import records
from test_scenarios import (facts, test_emergency_stop_cuts_the_motors_and_latches,  # noqa: F401  (collected here)
                            test_link_loss_watchdog_stops_the_wheels_within_its_timeout,
                            test_minimum_energy_allocation_uses_less_energy_than_a_naive_one, test_trailer_pull,
                            test_trajectory_tracks_within_the_bound)


@pytest.fixture
def target_name(pytestconfig) -> str:
    """sitl-can for the scenarios collected here (overrides the conftest's --target)."""
    if target_spec(pytestconfig) == "sitl-can":
        pytest.skip("--target sitl-can: test_scenarios.py runs the scenarios on sitl-can already")
    return "sitl-can"


def _run(target, recs):
    try:
        target.start()
    except TargetUnavailable as exc:
        pytest.skip(str(exc))
    try:
        c = target.connect()
        try:
            return run_trajectory(c, 5, recs, wheel_hz=CAN_WHEEL_HZ)
        finally:
            c.close()
    finally:
        target.stop()


def test_can_carries_the_mavlink_telemetry_message_for_message():
    """SITL in lockstep runs a trajectory started from rest bit for bit the same way every time
    (docs/sitl.md), so the telemetry of the run over CAN (python-can's slcan, decoded with the
    DBC) must equal that over MAVLink (pymavlink, the dialect): same messages, same order, same
    field values, from START to the end. CAN at the CAN targets' wheel rate on both."""
    recs = records("rotation_in_place")
    mav = _run(SitlTarget(), recs)
    can = _run(SitlCanTarget(), recs)
    assert len(mav.messages) > 2 * 1500  # progress and tracking at 1 kHz over 1.5 s, and the wheels
    first = next((i for i, (a, b) in enumerate(zip(mav.messages, can.messages)) if a != b), None)
    assert first is None and len(mav.messages) == len(can.messages), (
        f"first difference at message {first}: MAVLink {mav.messages[first] if first is not None else None}, "
        f"CAN {can.messages[first] if first is not None else None}; {len(mav.messages)} vs {len(can.messages)}")
    names = sorted({n for n, _ in can.messages})
    print(f"sitl-can vs sitl: {len(can.messages)} telemetry messages of the run identical ({', '.join(names)})")
