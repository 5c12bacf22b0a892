"""A damaged and a cut link between the host and SITL (mecanum.sitl.faults.LinkProxy).

Expected outcomes (docs/sitl.md, "Fault injection"):
- uploads over a link that drops, corrupts, duplicates, reorders and delays frames end either
  ACCEPTED (and the trajectory then runs to its end) or refused with a documented code (and
  START of it is refused with MEC_ERROR_PROTO_NOT_READY): never a damaged trajectory;
- a link cut in TELEOP: the command watchdog stops the robot within WDG_TIMEOUT_MS plus the
  controlled stop, and the fault WATCHDOG is latched and reported when the link is back;
- a link cut during an upload: the host gives up with a documented code, nothing runs.
"""

from __future__ import annotations

import socket
import time

import pytest

from fault_support import CMD, ERR, FAULT, MODE, collect, run_records, set_param, status, wait_mode
from mecanum.link.definitions import error_codes
from mecanum.link.mavlink import MavlinkCodec
from mecanum.link.upload import UploadError
from mecanum.sitl import MavClient, SitlProcess, upload
from mecanum.sitl.faults import Damage, FaultError, LinkProxy, split_frames


def test_damage_is_seeded_and_does_what_it_says():
    frames = [bytes([0xFD, 3, 0, 0, 0, 1, 1, 0, 0, 0]) + i.to_bytes(2, "little") * 8 for i in range(2000)]

    def run(seed):
        d = Damage(drop=0.1, corrupt=0.1, duplicate=0.1, reorder=0.1, delay=0.1, delay_s=0.2, seed=seed)
        out = [x for f in frames for x in d.feed(f)] + d.flush()
        return d, out

    d1, out1 = run(7)
    d2, out2 = run(7)
    assert out1 == out2                          # same seed, same damage
    assert run(8)[1] != out1
    n = len(frames)
    for k in ("dropped", "corrupted", "duplicated", "reordered", "delayed"):
        assert 0.06 * n < d1.counts[k] < 0.14 * n, k
    sent = [f for _, f in out1]
    assert len(sent) == n - d1.counts["dropped"] + d1.counts["duplicated"]
    originals = set(frames)
    damaged = [f for f in sent if f not in originals]
    # Every corrupted frame is sent (once, or twice when also duplicated) and differs by one bit.
    assert d1.counts["corrupted"] <= len(damaged) <= 2 * d1.counts["corrupted"]
    for f in damaged:
        assert any(len(g) == len(f) and sum(bin(x ^ y).count("1") for x, y in zip(f, g)) == 1 for g in frames)
    delayed = sum(1 for dly, _ in out1 if dly == 0.2)
    assert d1.counts["delayed"] <= delayed <= 2 * d1.counts["delayed"]
    # Reordering: some frame comes out after one that went in after it.
    order = [frames.index(f) for f in sent if f in originals]
    assert any(b < a for a, b in zip(order, order[1:]))
    lossy = Damage(corrupt=0.5, lose_corrupted=True, seed=1)
    out = [x for f in frames for x in lossy.feed(f)]
    assert len(out) == n - lossy.counts["corrupted"] and all(f in originals for _, f in out)
    clean = Damage()
    assert clean.clean and [x for f in frames for x in clean.feed(f)] == [(0.0, f) for f in frames]


def test_damage_and_proxy_refuse_bad_arguments():
    with pytest.raises(FaultError, match="drop"):
        Damage(drop=1.5)
    with pytest.raises(FaultError, match="corrupt"):
        Damage(corrupt=float("nan"))
    with pytest.raises(FaultError, match="delay_s"):
        Damage(delay_s=-1)
    with pytest.raises(FaultError, match="seed"):
        Damage(seed="x")
    with pytest.raises(FaultError, match="target_port"):
        LinkProxy(0)


def test_split_frames_keeps_frame_boundaries():
    codec = MavlinkCodec(255, 190)
    a = codec.encode("MEC_COMMAND", {"target_system": 1, "target_component": 1, "command": 1, "traj_id": 0})
    b = codec.encode("MEC_TRAJ_END", {"target_system": 1, "target_component": 1, "traj_id": 5})
    buf = bytearray(b"\x00\x01" + a + b[:7])
    assert split_frames(buf) == [b"\x00\x01", a]
    assert bytes(buf) == b[:7]
    buf += b[7:]
    assert split_frames(buf) == [b] and not buf


@pytest.fixture
def sitl():
    with SitlProcess(speedup=1.0, profile="kit-100mm") as s:
        yield s


def _documented(code: int) -> bool:
    return code in error_codes() and code != 0


def _command(c: MavClient, cmd: int, traj_id: int = 0, tries: int = 20) -> dict:
    """A command over a damaged link: repeated until an acknowledgement gets through."""
    for _ in range(tries):
        try:
            return c.command(cmd, traj_id, timeout_s=0.5)
        except TimeoutError:
            pass
    raise TimeoutError(f"command {cmd} never acknowledged")


def _listener() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("127.0.0.1", 0))
    return s


def test_proxy_reaches_a_robot_that_starts_listening_late():
    robot = _listener()          # bound, not yet listening: connections are refused
    port = robot.getsockname()[1]
    try:
        with LinkProxy(port) as proxy:
            host = socket.create_connection(("127.0.0.1", proxy.port), timeout=5)
            first = MavlinkCodec(255, 190).encode("MEC_COMMAND", {"target_system": 1, "target_component": 1,
                                                                  "command": CMD["MEC_CMD_ARM"], "traj_id": 0})
            host.sendall(first)      # a first command already on its way
            time.sleep(0.4)
            robot.listen(1)
            conn, _ = robot.accept()
            conn.settimeout(5)
            assert conn.recv(256) == first    # nothing the host sent meanwhile is lost
            conn.sendall(b"robot")
            host.settimeout(5)
            assert host.recv(16) == b"robot"
            assert proxy.events == []
            host.close()
            conn.close()
    finally:
        robot.close()


def test_proxy_closes_the_host_cleanly_when_the_robot_never_answers(monkeypatch):
    robot = _listener()
    port = robot.getsockname()[1]
    monkeypatch.setattr(LinkProxy, "CONNECT_TIMEOUT_S", 0.3)
    try:
        with LinkProxy(port) as proxy:
            host = socket.create_connection(("127.0.0.1", proxy.port), timeout=5)
            host.settimeout(5)
            assert host.recv(16) == b""        # an orderly close: nothing was unread
            host.close()
            assert len(proxy.events) == 1 and f"robot at 127.0.0.1:{port} refused the connection" in proxy.events[0]
    finally:
        robot.close()


def test_sitl_serves_the_newest_of_connections_that_arrive_together(sitl):
    """Connections queued before SITL's next poll (a readiness probe, a client that went away
    without closing, a new client): the newest is served, however many wait."""
    old = [socket.create_connection(("127.0.0.1", sitl.tcp_port), timeout=5) for _ in range(6)]
    c = MavClient(sitl.address)
    try:
        assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
    finally:
        c.close()
        for s in old:
            s.close()


def test_uploads_over_a_damaged_link_are_verified_or_refused():
    outcomes = []
    for k, seed in enumerate((11, 12, 13)):
        # A robot at the origin for each, where the trajectory starts.
        with SitlProcess(speedup=1.0, profile="kit-100mm", params={"TLM_TRAJ_HZ": 50}) as sitl:
            rates = dict(drop=0.1, corrupt=0.05, duplicate=0.05, reorder=0.05, delay=0.05, delay_s=0.1)
            with LinkProxy(sitl.tcp_port, Damage(**rates, seed=seed), Damage(**rates, seed=seed + 100)) as proxy:
                c = MavClient(proxy.address)
                try:
                    traj_id = 20 + k
                    try:
                        accepted = upload(c, traj_id, run_records(1.0)).accepted
                    except UploadError as exc:
                        accepted = False
                        assert _documented(exc.code), exc
                    assert _command(c, CMD["MEC_CMD_ARM"])["error"] == 0
                    # START once; its acknowledgement may be lost, the run's progress tells.
                    c.send("MEC_COMMAND", {"command": CMD["MEC_CMD_START"], "traj_id": traj_id})
                    msgs = collect(c, ["MEC_COMMAND_ACK", "MEC_TRAJ_PROGRESS"], 2.5)
                    ran = any(n == "MEC_TRAJ_PROGRESS" and f["traj_id"] == traj_id for n, f in msgs)
                    acks = [f["error"] for n, f in msgs if n == "MEC_COMMAND_ACK" and f["command"] == CMD["MEC_CMD_START"]]
                    if accepted:
                        # A START the link duplicated reaches a running robot: refused as such.
                        assert ran and all(e in (0, ERR["MEC_ERROR_STATE"]) for e in acks)
                    else:
                        assert not ran and all(e == ERR["MEC_ERROR_PROTO_NOT_READY"] for e in acks)
                        assert _command(c, CMD["MEC_CMD_START"], traj_id)["error"] == ERR["MEC_ERROR_PROTO_NOT_READY"]
                    assert wait_mode(c, MODE["MEC_MODE_IDLE"], 5.0) is not None
                    outcomes.append(accepted)
                    _command(c, CMD["MEC_CMD_DISARM"])
                finally:
                    c.close()
                assert proxy.up.counts["dropped"] > 0 and proxy.up.counts["corrupted"] > 0
                assert proxy.down.counts["dropped"] > 0
    assert any(outcomes)


def test_link_cut_in_teleop_stops_within_the_watchdog_time(sitl):
    timeout_ms = 300
    with LinkProxy(sitl.tcp_port) as proxy:
        c = MavClient(proxy.address)
        try:
            assert set_param(c, "WDG_TIMEOUT_MS", timeout_ms) == timeout_ms
            assert set_param(c, "TLM_WHEEL_HZ", 50) == 50.0
            assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
            t_end = time.monotonic() + 0.6
            while time.monotonic() < t_end:
                c.send("MEC_TELEOP", {"vx_mm_s": 300, "vy_mm_s": 0, "omega_mrad_s": 0})
                time.sleep(0.05)
            rates = {f["wheel"]: f["rate_mrad_s"] for _, f in collect(c, ["MEC_WHEEL_STATE"], 0.2)}
            assert max(abs(v) for v in rates.values()) > 1000          # it moves
            proxy.cut()
            t_cut = time.monotonic()
        finally:
            c.close()
        # The link is down for the watchdog time plus the controlled stop (15/8 v / decel).
        stop_s = 15 / 8 * 0.3 / 2.0
        time.sleep(timeout_ms / 1000 + stop_s + 0.2)
        proxy.restore()
        c = MavClient(proxy.address)
        try:
            st = wait_mode(c, MODE["MEC_MODE_FAULT"], 3.0)
            assert st is not None, "the robot is not in FAULT after the link cut"
            assert st["fault_flags"] & FAULT["MEC_FAULT_WATCHDOG"]
            assert time.monotonic() - t_cut < timeout_ms / 1000 + stop_s + 0.2 + 3.0
            rates = {f["wheel"]: f["rate_mrad_s"] for _, f in collect(c, ["MEC_WHEEL_STATE"], 0.3)}
            assert len(rates) == 4 and max(abs(v) for v in rates.values()) < 300
            assert c.command(CMD["MEC_CMD_ARM"])["error"] == ERR["MEC_ERROR_STATE"]    # latched
            assert c.command(CMD["MEC_CMD_CLEAR"])["mode"] == MODE["MEC_MODE_DISARMED"]
        finally:
            c.close()


def test_link_cut_during_an_upload_runs_nothing(sitl):
    with LinkProxy(sitl.tcp_port) as proxy:
        c = MavClient(proxy.address)
        try:
            try:
                assert c.command(CMD["MEC_CMD_ARM"])["error"] == 0
            except OSError as exc:      # before any damage: say which side ended the link
                pytest.fail(f"the undamaged link failed ({exc}); proxy: {proxy.events}; SITL exit: {sitl.proc.poll()}")
            recs = run_records(2.0)
            from mecanum.link.upload import HostUpload

            host = HostUpload(31, recs, window=8, max_retries=4)
            for name, fields in host.start():
                c.send(name, fields)
            got_ack = False
            while not host.done:
                try:
                    r = c.recv(["MEC_TRAJ_ACK", "MEC_TRAJ_RESULT"], 0.3)
                except ConnectionResetError:
                    # after the cut: the proxy closed the host's socket with frames of the host
                    # still unread, which resets it; to the host that is silence
                    assert got_ack, f"reset before the cut; proxy: {proxy.events}"
                    r = None
                if r is not None and r[0] == "MEC_TRAJ_ACK" and not got_ack:
                    got_ack = True
                    proxy.cut()        # the link goes after the first acknowledgement
                msgs = host.on_timeout() if r is None else host.on_message(*r)
                for name, fields in msgs:
                    try:
                        c.send(name, fields)
                    except OSError:
                        pass
            assert got_ack and not host.outcome.accepted
            assert _documented(host.outcome.error)
        finally:
            c.close()
        proxy.restore()
        time.sleep(2.2)     # past the robot's session timeout
        c = MavClient(proxy.address)
        try:
            assert c.command(CMD["MEC_CMD_START"], 31)["error"] == ERR["MEC_ERROR_PROTO_NOT_READY"]
            assert status(c)["mode"] == MODE["MEC_MODE_IDLE"]
        finally:
            c.close()
