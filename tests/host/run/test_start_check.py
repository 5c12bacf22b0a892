"""A trajectory that starts away from the robot's pose is refused before the robot moves: by
``mecanum run`` (host side, from the pose telemetry, before arming or uploading) and by the
firmware's START (START_TOL_MM / START_TOL_MRAD), which a host that skips the check meets."""

from __future__ import annotations

import math

import pytest

from mecanum import traj as T
from mecanum.link.mavlink import dialect
from mecanum.run import RunError, execute_run
from mecanum.run.follow import start_pose_error
from mecanum.sitl import MavClient, SitlProcess, upload

from run_helpers import needs_sitl, read_tlog


def _line_file(tmp_path, start, to, name="line.json"):
    seg = T.cut(T.line(start, to, 2.0), knot_spacing_s=0.5)
    p = tmp_path / name
    T.write(p, T.TrajectoryFile(seg, "kit-100mm"))
    return p


def test_start_pose_error_wraps_the_heading():
    d, dpsi = start_pose_error({"x_um": 30000, "y_um": -40000, "psi_urad": int(2 * math.pi * 1e6) + 50000},
                               (0.0, 0.0), -20.0)
    assert d == pytest.approx(50.0)
    assert dpsi == pytest.approx(70.0, abs=0.01)


@pytest.mark.parametrize("start, what", [((0.12, 0.0, 0.0), "120 mm"), ((0.0, 0.0, 0.4), "400 mrad")])
def test_run_refuses_a_start_away_from_the_pose_before_arming(tmp_path, start, what):
    needs_sitl()
    f = _line_file(tmp_path, start, (0.5, 0.2, start[2]))
    with SitlProcess(lockstep=True) as s:
        with pytest.raises(RunError) as exc:
            execute_run(s.address, f, tmp_path / "run", print_fn=lambda line: None)
    msg = str(exc.value)
    assert msg.startswith("the trajectory starts at x ") and what in msg and "START_TOL_MM = 50 mm" in msg
    sent = [(n, fl) for _, n, fl in read_tlog(tmp_path / "run" / "run.tlog")]
    assert not any(n == "MEC_TRAJ_BEGIN" for n, _ in sent)
    assert not any(n == "MEC_COMMAND" and fl["command"] == dialect().MEC_CMD_ARM for n, fl in sent)


def test_run_uses_the_robots_tolerance(tmp_path):
    """With START_TOL_MM raised on the robot, the same 120 mm start runs (the host reads the
    tolerance from the robot; the firmware agrees)."""
    needs_sitl()
    from mecanum.params import ParamClient

    f = _line_file(tmp_path, (0.12, 0.0, 0.0), (0.4, 0.0, 0.0))
    with SitlProcess(lockstep=True) as s:
        with ParamClient(s.address) as p:
            p.set("START_TOL_MM", 150)
        res = execute_run(s.address, f, tmp_path / "run", print_fn=lambda line: None)
    assert res.summary["outcome"] == "completed"


def test_firmware_start_refuses_a_trajectory_away_from_the_pose():
    """Uploaded without the host's check, the START itself is refused and the robot stays still."""
    needs_sitl()
    from mecanum.model.reference import line

    mod = dialect()
    with SitlProcess(speedup=1.0) as s:
        c = MavClient(s.address)
        try:
            from mecanum.sitl import trajectory_records

            assert c.command(mod.MEC_CMD_ARM)["error"] == 0
            recs = trajectory_records(line((0.2, 0.1, 0.0), (0.6, 0.1, 0.0), 2.0), 0.5)
            upload(c, 4, recs)
            ack = c.command(mod.MEC_CMD_START, 4)
            assert ack["error"] == mod.MEC_ERROR_TRAJ_START and ack["mode"] == mod.MEC_MODE_IDLE
            r = c.recv("MEC_POSE", 2.0)
            assert r is not None and abs(r[1]["x_mm"]) <= 1 and abs(r[1]["y_mm"]) <= 1
        finally:
            c.close()
