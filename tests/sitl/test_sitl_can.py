"""SITL on a CAN bus: its slcan adapter on TCP (``--can-slcan``), reached with python-can only
(interface ``slcan``, channel ``socket://``) through mecanum.link.canbus.CanLink; MAVLink on TCP
beside it is the independent witness of what the robot holds.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from mecanum.link.canbus import CanLink, CanLinkError, parse_can_spec
from mecanum.link.upload import HostUpload, UploadError
from mecanum.model.reference import figure_eight
from mecanum.sitl import MavClient, SitlError, SitlProcess, trajectory_records
from mecanum.link.mavlink import dialect_enum
from mecanum.sitl.process import binary_path, find_free_port


MODE = dialect_enum("MEC_MODE")
CMDS = dialect_enum("MEC_CMD")
ERR = dialect_enum("MEC_ERROR")
KIND = dialect_enum("MEC_EVENT_KIND")


@pytest.fixture
def robot():
    port = find_free_port()
    with SitlProcess(speedup=1.0, extra_args=["--can-slcan", str(port)]) as s:
        link = CanLink(interface="slcan", channel=f"socket://127.0.0.1:{port}", bitrate=500000)
        mav = MavClient(s.address)
        try:
            yield s, link, mav, port
        finally:
            link.close()
            mav.close()


def _param_by_name(mav: MavClient, name: str) -> dict:
    mav.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        r = mav.recv("PARAM_VALUE", 0.5)
        if r is not None and r[1]["param_id"] == name:
            return r[1]
    raise TimeoutError(name)


def _wait_status(link: CanLink, mode: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        r = link.recv("MEC_STATUS", left)
        if r is not None and r[1]["mode"] == mode:
            return True
    return False


def test_spec_and_bad_options_are_refused():
    assert parse_can_spec("interface=slcan, channel=socket://127.0.0.1:5770,bitrate=500000") == {
        "interface": "slcan", "channel": "socket://127.0.0.1:5770", "bitrate": 500000}
    assert parse_can_spec("") == {}
    for bad in ("interface", "=slcan", "a=1,a=2"):
        with pytest.raises(CanLinkError, match="spec"):
            parse_can_spec(bad)
    with pytest.raises(CanLinkError, match="cannot open the CAN bus"):
        CanLink(interface="slcan", channel=f"socket://127.0.0.1:{find_free_port()}")
    # SocketCAN: no vcan module on every machine; where the interface is absent SITL says so.
    r = subprocess.run([str(binary_path()), "--tcp", "0", "--can-if", "mecnosuch0"], capture_output=True,
                       text=True, timeout=5)
    assert r.returncode == 2 and "no such CAN interface" in r.stderr
    for args in (["--can-slcan", "0"], ["--can-slcan", "x"], ["--can-node", "128"], ["--can-node", "0"]):
        r = subprocess.run([str(binary_path()), *args], capture_output=True, text=True, timeout=5)
        assert r.returncode == 2 and "usage" in r.stderr, args
    with pytest.raises(SitlError):
        port = find_free_port()
        with SitlProcess(extra_args=["--can-slcan", str(port)]):
            with SitlProcess(extra_args=["--can-slcan", str(port)]):
                pass


def test_upload_over_can_is_verified_and_runs(robot):
    s, link, mav, _ = robot
    ident = link.identify()
    from mecanum.link.definitions import protocol_hash32

    assert ident["protocol_hash"] == protocol_hash32()
    recs = trajectory_records(figure_eight(0.1, 0.05, 2.0, heading="sinusoid"), 0.1)
    # A record changed after the CRC was computed: only the robot's CRC-32 can tell.
    up = HostUpload(7, recs, window=16)
    up.records[3]["x_um"] += 1000
    link_send = link.send
    for m in up.start():
        link_send(*m)
    while not up.done:
        r = link.recv(("MEC_TRAJ_ACK", "MEC_TRAJ_RESULT"), 0.3)
        for m in (up.on_timeout() if r is None else up.on_message(*r)):
            link_send(*m)
    assert not up.outcome.accepted and up.outcome.error == ERR["MEC_ERROR_PROTO_CRC"] and up.restarts == 2
    assert link.command(CMDS["MEC_CMD_ARM"])["error"] == 0
    assert link.command(CMDS["MEC_CMD_START"], 7)["error"] == ERR["MEC_ERROR_PROTO_NOT_READY"]
    out = link.upload(8, recs, window=16)
    assert out.accepted
    # infeasible: one segment moves 50 m in 10 ms; the robot's segment check refuses it
    bad = [dict(r) for r in recs]
    bad[2].update(duration_us=10000, x_um=bad[2]["x_um"] + 50_000_000)
    with pytest.raises(UploadError) as exc:
        link.upload(9, bad, window=16)
    assert exc.value.code == ERR["MEC_ERROR_TRAJ_VALUE"]
    ack = link.command(CMDS["MEC_CMD_START"], 8)
    assert ack["error"] == 0 and ack["mode"] == MODE["MEC_MODE_RUNNING"]
    seen = set()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        r = link.recv(("MEC_TRAJ_PROGRESS", "MEC_STATUS"), 0.5)
        if r is None:
            continue
        if r[0] == "MEC_TRAJ_PROGRESS" and r[1]["traj_id"] == 8:
            seen.add(r[1]["segment_index"])
        if r[0] == "MEC_STATUS" and r[1]["mode"] == MODE["MEC_MODE_IDLE"] and seen:
            break
    else:
        pytest.fail(f"the run did not end in IDLE (segments seen {sorted(seen)})")
    assert seen <= set(range(1, len(recs))) and len(seen) >= len(recs) // 2


def test_parameters_by_index_over_can_agree_with_mavlink(robot):
    _, link, mav, _ = robot
    wdg = _param_by_name(mav, "WDG_TIMEOUT_MS")
    n_core = int(wdg["param_index"])  # the application's parameters follow the core's
    got = link.param_get(n_core)
    assert got["error"] == 0 and got["value"] == int(wdg["param_value"])
    assert link.param_set(n_core, 400) == {"value": 400, "index": n_core, "error": 0}
    assert _param_by_name(mav, "WDG_TIMEOUT_MS")["param_value"] == 400.0
    bad = link.param_set(n_core, 5)  # below the table's range
    assert bad["value"] == 400 and bad["error"] == ERR["MEC_ERROR_PARAM_RANGE"]
    assert link.param_get(n_core + 100)["error"] == ERR["MEC_ERROR_PARAM_INDEX"]
    # a robot parameter (index 0) set over CAN is the robot's for MAVLink too
    mav.conn.mav.param_request_read_send(1, 1, b"", 0)
    r = mav.recv("PARAM_VALUE", 2.0)
    assert r is not None and r[1]["param_index"] == 0
    v0 = link.param_get(0)
    assert v0["error"] == 0 and v0["value"] == int(r[1]["param_value"])
    name0 = r[1]["param_id"]
    new = v0["value"] + 1
    res = link.param_set(0, new)
    if res["error"] == 0:
        assert res["value"] == new and int(_param_by_name(mav, name0)["param_value"]) == new
    else:  # the geometry refused it: unchanged on both sides
        assert res["value"] == v0["value"] and int(_param_by_name(mav, name0)["param_value"]) == v0["value"]
    # while the robot moves, a robot parameter is refused with MEC_ERROR_STATE
    assert link.command(CMDS["MEC_CMD_ARM"])["error"] == 0
    link.teleop(50, 0, 0)
    assert _wait_status(link, MODE["MEC_MODE_TELEOP"], 2.0)
    moving = link.param_set(0, v0["value"])
    assert moving["error"] == ERR["MEC_ERROR_STATE"]
    assert link.command(CMDS["MEC_CMD_ESTOP"])["mode"] == MODE["MEC_MODE_ESTOP"]


def test_commands_teleop_and_refusals_over_can(robot):
    _, link, _, _ = robot
    ack = link.command(CMDS["MEC_CMD_CLEAR"])
    assert ack["error"] == ERR["MEC_ERROR_STATE"] and ack["mode"] == MODE["MEC_MODE_DISARMED"]
    link.teleop(100, 0, 0)  # disarmed: refused with an event
    ev = link.recv("MEC_EVENT", 1.0)
    assert ev is not None and ev[1]["kind"] == KIND["MEC_EVENT_KIND_REFUSED"]
    assert ev[1]["error"] == ERR["MEC_ERROR_STATE"]
    assert link.command(CMDS["MEC_CMD_ARM"])["mode"] == MODE["MEC_MODE_IDLE"]
    link.teleop(100, 0, 0)
    assert _wait_status(link, MODE["MEC_MODE_TELEOP"], 2.0)
    # no more teleop: the command watchdog (WDG_TIMEOUT_MS, 500 ms by default) stops and latches
    assert _wait_status(link, MODE["MEC_MODE_FAULT"], 5.0)
    assert link.command(CMDS["MEC_CMD_ESTOP"])["mode"] == MODE["MEC_MODE_ESTOP"]
    assert link.command(CMDS["MEC_CMD_CLEAR"])["mode"] == MODE["MEC_MODE_DISARMED"]


def test_python_can_logger_sees_the_traffic(robot, tmp_path):
    import can

    _, link, _, port = robot
    log = tmp_path / "bus.asc"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    lg = subprocess.Popen([sys.executable, "-m", "can.logger", "-i", "slcan", "-c", f"socket://127.0.0.1:{port}",
                           "-f", str(log), "--bus-kwargs", "sleep_after_open=0"], env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(1.5)  # the logger's start (python-can import, open)
        assert lg.poll() is None, lg.stdout.read() if lg.stdout else ""
        assert link.command(CMDS["MEC_CMD_ARM"])["error"] == 0
        assert link.param_get(0)["error"] == 0
        time.sleep(0.5)
    finally:
        lg.send_signal(signal.SIGINT)
        out, _ = lg.communicate(timeout=10)
    names = {}
    for m in can.LogReader(str(log)):
        try:
            name, node, _ = link.codec.decode(m.arbitration_id, bytes(m.data))
        except ValueError:
            continue
        assert m.is_extended_id and node == 1
        names[name] = names.get(name, 0) + 1
    # the host's frames (seen by the other adapter on the bus) and the robot's
    for want in ("MEC_COMMAND", "MEC_COMMAND_ACK", "MEC_PARAM_GET", "MEC_PARAM_VALUE", "MEC_STATUS", "MEC_POSE"):
        assert names.get(want, 0) >= 1, (want, names, out)


def test_mecanum_run_over_can(tmp_path):
    """``mecanum run --connect can:...``: identity, parameters by index, upload, run and the
    run directory, with the raw frames in python-can's ASC format."""
    import argparse
    import json

    import can

    from mecanum import traj as T
    from mecanum.cli_run import add_run_commands
    from mecanum.demo import make_figure_eight

    tf, _ = make_figure_eight("kit-100mm", 2.0, width_m=0.4, height_m=0.2, ramp_s=0.5)
    traj_file = tmp_path / "f8.json"
    T.write(traj_file, tf)
    parser = argparse.ArgumentParser(prog="mecanum")
    add_run_commands(parser.add_subparsers(dest="command"))
    port = find_free_port()
    out = tmp_path / "run"
    with SitlProcess(lockstep=True, extra_args=["--can-slcan", str(port)]):
        spec = f"can:interface=slcan,channel=socket://127.0.0.1:{port},bitrate=500000,node=1"
        args = parser.parse_args(["run", str(traj_file), "--connect", spec, "--out", str(out)])
        assert args.func(args) == 0
        bad = parser.parse_args(["run", str(traj_file), "--connect", "can:interface", "--out", str(tmp_path / "b")])
        assert args.func(bad) == 2
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "completed" and s["faults_latched"] == []
    assert s["tracking_samples"] > 0.9 * 50 * tf.segmented.duration_s
    assert s["tracking_error_max_m"] <= 0.03
    params = json.loads((out / "params.json").read_text())
    from mecanum.link.can import CanCodec
    from mecanum.params import param_specs

    specs = param_specs()
    assert len(params) == len(specs)  # every parameter answered by index
    assert params["WDG_TIMEOUT_MS"] == specs["WDG_TIMEOUT_MS"].default
    codec = CanCodec(1)
    names = [codec.decode(m.arbitration_id, bytes(m.data))[0] for m in can.LogReader(str(out / "run.asc"))]
    assert names.count("MEC_TRAJ_SEG_HEAD") >= tf.segmented.count + 1
    for want in ("MEC_COMMAND", "MEC_IDENTITY", "MEC_PARAM_GET", "MEC_PARAM_VALUE", "MEC_TRAJ_RESULT", "MEC_POSE"):
        assert want in names, want
