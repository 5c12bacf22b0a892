"""SITL scenarios: the firmware as a Linux process, reached with pymavlink over TCP as a robot is.

Each test starts its own SITL process on a free port (mecanum.sitl.SitlProcess).
"""

from __future__ import annotations

import time

import pytest

from mecanum.hil.scenario import enum, wait_mode
from mecanum.link.identity import check_identity
from mecanum.model.reference import figure_eight
from mecanum.sitl import MavClient, SitlError, SitlProcess, trajectory_records, upload

# Values of the dialect's enums by entry name.
MODE, CMDS, FAULT, KIND, ERR = (enum(p) for p in ("MEC_MODE", "MEC_CMD", "MEC_FAULT", "MEC_EVENT_KIND",
                                                  "MEC_ERROR"))


def _set_app_param(c: MavClient, name: str, value: int) -> dict:
    c.param_set(name, value)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        r = c.recv("PARAM_VALUE", 0.5)
        if r is not None and r[1]["param_id"] == name:
            return r[1]
    raise TimeoutError(f"no PARAM_VALUE for {name}")


@pytest.fixture
def sitl_rt():
    with SitlProcess(speedup=1.0) as s:
        c = MavClient(s.address)
        try:
            yield s, c
        finally:
            c.close()


def test_bad_arguments_are_refused():
    with pytest.raises(SitlError, match="tcp_port"):
        SitlProcess(tcp_port=0)
    with pytest.raises(SitlError, match="speedup"):
        SitlProcess(speedup=-1)
    with pytest.raises(SitlError, match="no SITL program"):
        SitlProcess(binary="/nonexistent/mecanum-sitl").start()
    # a port that another process holds
    with SitlProcess(speedup=1.0) as first:
        with pytest.raises(SitlError, match="cannot listen"):
            SitlProcess(tcp_port=first.tcp_port).start()
    # a port SitlProcess chose itself, taken by another process before the start: another one
    s = SitlProcess(speedup=1.0)
    chosen = s.tcp_port
    with SitlProcess(tcp_port=chosen, speedup=1.0):
        with s:
            assert s.tcp_port != chosen and s.address == f"tcp:127.0.0.1:{s.tcp_port}"
            assert s.proc is not None and s.proc.poll() is None
    # the program's own refusals: exit status 2 and a line naming the option
    import subprocess

    from mecanum.sitl import binary_path

    for args, needle in ((["--tcp", "70000"], "--tcp"), (["--speedup", "-3"], "--speedup"),
                         (["--tcp", "0"], "no link"), (["--bogus", "1"], "--bogus"), (["--noise"], "--noise")):
        r = subprocess.run([str(binary_path()), *args], capture_output=True, text=True, timeout=5)
        assert r.returncode == 2 and needle in r.stderr, (args, r.stderr)


def test_identity_and_application_parameters(sitl_rt):
    _, c = sitl_rt
    c.send("MEC_COMMAND", {"command": CMDS["MEC_CMD_IDENTIFY"], "traj_id": 0})
    ident = c.recv("MEC_IDENTITY", 2.0)
    assert ident is not None
    assert check_identity(ident[1]) == ".".join(str(ident[1][k]) for k in ("version_major", "version_minor",
                                                                              "version_patch"))
    assert c.recv("MEC_BUILD_ID", 2.0) is not None
    v = _set_app_param(c, "WDG_TIMEOUT_MS", 300)
    assert v["param_value"] == 300.0 and v["param_type"] == 6
    # out of range: refused with a reason, value unchanged
    v = _set_app_param(c, "WDG_TIMEOUT_MS", 5)
    assert v["param_value"] == 300.0
    ev = c.recv("MEC_EVENT", 2.0)
    assert ev is not None and ev[1]["kind"] == KIND["MEC_EVENT_KIND_REFUSED"]
    assert ev[1]["error"] == ERR["MEC_ERROR_PARAM_RANGE"]


def test_figure_eight_tracks_within_bound():
    """Upload a figure-eight with the host upload session, run it, and bound the tracking error
    the robot reports (odometry pose against the reference)."""
    bound_mm = 30
    traj = figure_eight(0.8, 0.4, 10.0, heading="sinusoid", psi_amplitude_rad=0.3)
    recs = trajectory_records(traj, 0.1)
    with SitlProcess(speedup=20.0) as s:
        c = MavClient(s.address)
        try:
            assert _set_app_param(c, "TLM_TRAJ_HZ", 100)["param_value"] == 100.0
            assert c.command(CMDS["MEC_CMD_ARM"])["error"] == 0
            out = upload(c, 11, recs)
            assert out.accepted
            ack = c.command(CMDS["MEC_CMD_START"], 11)
            assert ack["error"] == 0 and ack["mode"] == MODE["MEC_MODE_RUNNING"]
            worst = 0
            samples = 0
            last_t = 0
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                r = c.recv(["MEC_TRACKING_ERROR", "MEC_TRAJ_PROGRESS", "MEC_STATUS"], 1.0)
                if r is None:
                    continue
                name, f = r
                if name == "MEC_TRACKING_ERROR" and last_t > 0:
                    worst = max(worst, abs(f["ex_mm"]), abs(f["ey_mm"]))
                    samples += 1
                elif name == "MEC_TRAJ_PROGRESS" and f["traj_id"] == 11:
                    last_t = max(last_t, f["time_ms"])
                elif name == "MEC_STATUS" and last_t > 0 and f["mode"] == MODE["MEC_MODE_IDLE"]:
                    break
            else:
                pytest.fail("the trajectory did not finish")
            assert last_t >= 9900
            assert samples > 500
            print(f"figure-eight: worst tracking error {worst} mm over {samples} samples")
            assert worst <= bound_mm
        finally:
            c.close()


def test_link_loss_in_teleop_stops_within_watchdog_timeout(sitl_rt):
    _, c = sitl_rt
    timeout_ms = 400
    assert _set_app_param(c, "WDG_TIMEOUT_MS", timeout_ms)["param_value"] == timeout_ms
    assert _set_app_param(c, "TLM_WHEEL_HZ", 100)["param_value"] == 100.0
    assert _set_app_param(c, "TLM_HB_HZ", 20)["param_value"] == 20.0
    assert c.command(CMDS["MEC_CMD_ARM"])["error"] == 0
    t_end = time.monotonic() + 0.8
    while time.monotonic() < t_end:
        c.send("MEC_TELEOP", {"vx_mm_s": 300, "vy_mm_s": 0, "omega_mrad_s": 0})
        time.sleep(0.05)
    t_last = time.monotonic()
    rates: dict[int, int] = {}
    moving_seen = False
    fault_value = None
    t_stopped = None
    while time.monotonic() < t_last + 3.0 and (t_stopped is None or fault_value is None):
        r = c.recv(["MEC_WHEEL_STATE", "MEC_EVENT"], 0.5)
        if r is None:
            continue
        name, f = r
        if name == "MEC_EVENT":
            if f["kind"] == KIND["MEC_EVENT_KIND_FAULT_SET"] and f["flag"] == FAULT["MEC_FAULT_WATCHDOG"]:
                fault_value = f["value"]
            continue
        rates[f["wheel"]] = f["rate_mrad_s"]
        if len(rates) == 4 and max(abs(v) for v in rates.values()) > 10000:
            moving_seen = True
        if moving_seen and fault_value is not None and len(rates) == 4 and max(abs(v) for v in rates.values()) < 300:
            t_stopped = time.monotonic()
    assert moving_seen
    # the robot's own account: the watchdog fired timeout_ms after the last command (one tick late at most)
    assert fault_value is not None and timeout_ms <= fault_value <= timeout_ms + 1
    assert t_stopped is not None
    # wheels at rest within the timeout plus the controlled stop (15/8 v / decel) plus link latency
    stop_s = 15 / 8 * 0.3 / 2.0
    assert t_stopped - t_last <= timeout_ms / 1000 + stop_s + 0.6
    assert wait_mode(c, MODE["MEC_MODE_FAULT"], 2.0)
    # latched until cleared
    assert c.command(CMDS["MEC_CMD_ARM"])["error"] == ERR["MEC_ERROR_STATE"]
    assert c.command(CMDS["MEC_CMD_CLEAR"])["mode"] == MODE["MEC_MODE_DISARMED"]


def test_emergency_stop_latches(sitl_rt):
    _, c = sitl_rt
    assert _set_app_param(c, "TLM_WHEEL_HZ", 100)["param_value"] == 100.0
    assert c.command(CMDS["MEC_CMD_ARM"])["error"] == 0
    for _ in range(6):
        c.send("MEC_TELEOP", {"vx_mm_s": 0, "vy_mm_s": 200, "omega_mrad_s": 0})
        time.sleep(0.05)
    ack = c.command(CMDS["MEC_CMD_ESTOP"])
    assert ack["error"] == 0 and ack["mode"] == MODE["MEC_MODE_ESTOP"]
    c.send("MEC_TELEOP", {"vx_mm_s": 0, "vy_mm_s": 200, "omega_mrad_s": 0})
    ev = None
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        ev = c.recv("MEC_EVENT", 0.5)
        if ev is not None and ev[1]["kind"] == KIND["MEC_EVENT_KIND_REFUSED"]:
            break
    assert ev is not None and ev[1]["error"] == ERR["MEC_ERROR_STATE"]
    for cmd in ("MEC_CMD_ARM", "MEC_CMD_START", "MEC_CMD_RESUME", "MEC_CMD_DISARM"):
        a = c.command(CMDS[cmd], 1)
        assert a["error"] == ERR["MEC_ERROR_STATE"] and a["mode"] == MODE["MEC_MODE_ESTOP"], cmd
    time.sleep(0.3)
    volts = {}
    while len(volts) < 4:
        r = c.recv("MEC_WHEEL_STATE", 1.0)
        assert r is not None
        volts[r[1]["wheel"]] = r[1]["voltage_mv"]
    assert all(v == 0 for v in volts.values())
    assert wait_mode(c, MODE["MEC_MODE_ESTOP"], 2.0)
    assert c.command(CMDS["MEC_CMD_CLEAR"])["mode"] == MODE["MEC_MODE_DISARMED"]


def _lockstep_run(traj_id: int, recs: list[dict[str, int]], duration_s: float) -> tuple[list, float]:
    """One lockstep run from rest: the run's (trajectory time, tracking error) samples, and its
    real-time factor measured from the host."""
    with SitlProcess(lockstep=True) as s:
        c = MavClient(s.address)
        try:
            for name, hz in (("TLM_POSE_HZ", 0), ("TLM_WHEEL_HZ", 0), ("TLM_TRAJ_HZ", 20)):
                assert _set_app_param(c, name, hz)["param_value"] == hz
            assert c.command(CMDS["MEC_CMD_ARM"])["error"] == 0
            assert upload(c, traj_id, recs).accepted
            t0 = time.monotonic()
            assert c.command(CMDS["MEC_CMD_START"], traj_id)["error"] == 0
            samples = []
            t_ms = None
            t_end = None
            while True:
                r = c.recv(["MEC_TRAJ_PROGRESS", "MEC_TRACKING_ERROR", "MEC_STATUS"], 10.0)
                assert r is not None, "the run did not end"
                name, f = r
                if name == "MEC_TRAJ_PROGRESS":
                    t_ms = f["time_ms"] if f["traj_id"] == traj_id else None
                    if t_ms is not None and t_ms >= duration_s * 1000 - 50 and t_end is None:
                        t_end = time.monotonic()  # after the run the process is paced again
                elif name == "MEC_TRACKING_ERROR" and t_ms is not None:
                    samples.append((t_ms, f["ex_mm"], f["ey_mm"], f["epsi_mrad"]))
                elif name == "MEC_STATUS" and f["mode"] == MODE["MEC_MODE_IDLE"] and samples:
                    break
            assert t_end is not None
            return samples, duration_s / (t_end - t0)
        finally:
            c.close()


def test_lockstep_runs_are_deterministic_and_fast():
    traj = figure_eight(0.8, 0.4, 10.0, heading="sinusoid", psi_amplitude_rad=0.3)
    recs = trajectory_records(traj, 0.1)
    a, rtf_a = _lockstep_run(21, recs, traj.duration_s)
    b, rtf_b = _lockstep_run(21, recs, traj.duration_s)
    print(f"lockstep figure-eight: {len(a)} samples, real-time factor {rtf_a:.0f} / {rtf_b:.0f}")
    assert len(a) >= 190 and a[-1][0] >= 9900
    assert any(s[1] != 0 or s[2] != 0 for s in a)  # the samples carry a real signal
    assert a == b
    assert min(rtf_a, rtf_b) > 50


def test_robot_parameters_apply_at_rest_and_are_refused_while_moving(sitl_rt):
    """The core's parameters through the standard protocol: taken by the controller at rest,
    refused with MEC_ERROR_STATE (value unchanged) while the robot moves."""
    _, c = sitl_rt
    assert c.command(CMDS["MEC_CMD_ARM"])["error"] == 0
    v = _set_app_param(c, "RATE_KP_UV_RADS", 30000)
    assert v["param_value"] == 30000.0
    index = v["param_index"]
    c.send("MEC_TELEOP", {"vx_mm_s": 100, "vy_mm_s": 0, "omega_mrad_s": 0})
    assert wait_mode(c, MODE["MEC_MODE_TELEOP"], 2.0)
    v = _set_app_param(c, "RATE_KP_UV_RADS", 40000)
    assert v["param_value"] == 30000.0
    deadline = time.monotonic() + 2.0
    ev = None
    while time.monotonic() < deadline:
        ev = c.recv("MEC_EVENT", 0.5)
        if ev is not None and ev[1]["kind"] == KIND["MEC_EVENT_KIND_REFUSED"]:
            break
    assert ev is not None and ev[1]["error"] == ERR["MEC_ERROR_STATE"]
    c.send("MEC_PARAM_SET", {"index": index, "value": 40000})
    r = c.recv("MEC_PARAM_VALUE", 2.0)
    assert r is not None and r[1]["value"] == 30000 and r[1]["error"] == ERR["MEC_ERROR_STATE"]


class _ScriptedLink:
    """send/recv of MavClient's interface: records what is sent, answers from a list."""

    def __init__(self, answers: list[tuple[str, dict] | None]) -> None:
        self.sent: list[tuple[str, dict]] = []
        self.answers = list(answers)
        self.asked: list = []

    def send(self, name: str, fields: dict) -> None:
        self.sent.append((name, fields))

    def recv(self, types, timeout_s: float):
        assert timeout_s > 0
        self.asked.append(types)
        if not self.answers:
            time.sleep(timeout_s)
            return None
        return self.answers.pop(0)


def test_command_ack_skips_other_commands_and_times_out():
    from mecanum.sitl.client import command_ack

    arm, start = CMDS["MEC_CMD_ARM"], CMDS["MEC_CMD_START"]
    ack = {"command": start, "error": 0, "mode": 2}
    link = _ScriptedLink([None, ("MEC_COMMAND_ACK", {"command": arm, "error": 0, "mode": 1}),
                          ("MEC_COMMAND_ACK", ack)])
    assert command_ack(link, start, 7, 1.0) == ack
    assert link.sent == [("MEC_COMMAND", {"command": start, "traj_id": 7})]
    assert link.asked == ["MEC_COMMAND_ACK"] * 3
    # only acknowledgements of another command: None once the time is up
    link = _ScriptedLink([("MEC_COMMAND_ACK", {"command": arm, "error": 0, "mode": 1})])
    t0 = time.monotonic()
    assert command_ack(link, start, 0, 0.1) is None
    assert time.monotonic() - t0 >= 0.1


def test_recv_matching_returns_the_first_match_or_none():
    from mecanum.sitl.client import recv_matching

    types = ["MEC_STATUS", "MEC_EVENT"]
    link = _ScriptedLink([("MEC_STATUS", {"mode": 1}), None, ("MEC_EVENT", {"mode": 3}),
                          ("MEC_STATUS", {"mode": 3}), ("MEC_STATUS", {"mode": 4})])
    assert recv_matching(link, types, lambda f: f["mode"] == 3, 1.0) == ("MEC_EVENT", {"mode": 3})
    assert link.asked == [types] * 3 and link.sent == []
    assert recv_matching(link, types, lambda f: f["mode"] == 4, 1.0) == ("MEC_STATUS", {"mode": 4})
    assert recv_matching(link, types, lambda f: True, 0.05) is None
