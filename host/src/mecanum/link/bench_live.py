"""Upload benchmark over a real link: SITL on loopback TCP behind a proxy that delays every
MAVLink frame by a fixed one-way latency, against the standard MAVLink mission protocol over
the same proxy and latency.

Usage::

    python -m mecanum.link.bench_live [--segments 1000] [--latency-ms 20] [--out build/bench/protocol-live.json]

Where ``mecanum.link.bench`` plays both protocols over a model of the link in virtual time, this
one runs in wall-clock time on sockets:

- windowed upload: ``HostUpload`` (window 64) through ``MavClient`` to the SITL program
  (``build/sitl/mecanum-sitl``, real time), via ``mecanum.sitl.faults.LinkProxy`` with
  ``Damage(delay=1, delay_s=latency)`` in both directions; timed from the first record sent to
  the robot's ``MEC_TRAJ_RESULT`` (ACCEPTED: its CRC over the whole trajectory matched).
- mission protocol: the same records as MISSION_ITEM_INT items (two per record), MISSION_COUNT
  then one MISSION_REQUEST_INT / MISSION_ITEM_INT at a time, MISSION_ACK; the robot side is a
  Python responder on its own TCP port (the firmware has no mission protocol), behind a second
  proxy with the same latency; timed from MISSION_COUNT to MISSION_ACK, and the responder's
  received bytes are compared with what was sent.
"""

from __future__ import annotations

import socket
import threading
import time

from .bench import MISSION_ITEM_BYTES, bench_arguments, emit_figures, line_records, mission_blob, mission_item

__all__ = ["upload_windowed", "upload_mission", "figures", "main"]


def _delay(latency_s: float):
    from ..sitl.faults import Damage

    return Damage(delay=1.0, delay_s=latency_s)


def upload_windowed(n_segments: int, latency_s: float, window: int = 64, timeout_s: float = 120.0) -> dict:
    """Uploads line_records(n_segments) to a fresh SITL through a delaying proxy; returns
    {"time_s", "records", "restarts"}. RuntimeError unless the robot accepts the trajectory."""
    from ..sitl import MavClient, SitlProcess
    from ..sitl.faults import LinkProxy
    from .upload import HostUpload

    recs = line_records(n_segments)
    with SitlProcess(speedup=1.0) as sitl, \
            LinkProxy(sitl.tcp_port, up=_delay(latency_s), down=_delay(latency_s)) as proxy:
        c = MavClient(proxy.address)
        try:
            up = HostUpload(1, recs, window=window)
            deadline = time.monotonic() + timeout_s
            t0 = time.monotonic()
            for m in up.start():
                c.send(*m)
            while not up.done:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"windowed upload of {n_segments} segments not done in {timeout_s:g} s")
                r = c.recv(["MEC_TRAJ_ACK", "MEC_TRAJ_RESULT"], 0.3)
                for m in (up.on_timeout() if r is None else up.on_message(*r)):
                    c.send(*m)
            t1 = time.monotonic()
            up.raise_for_outcome()
        finally:
            c.close()
    return {"time_s": t1 - t0, "records": len(recs), "restarts": up.restarts}


class _MissionRobot:
    """The far end of the mission protocol: asks for every item in turn and keeps their bytes."""

    def __init__(self) -> None:
        from .mavlink import dialect

        self.mod = dialect()
        self.mav = self.mod.MAVLink(None, srcSystem=1, srcComponent=1)
        self.listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listen.bind(("127.0.0.1", 0))
        self.listen.listen(1)
        self.port = int(self.listen.getsockname()[1])
        self.items: dict[int, bytes] = {}
        self.error: str | None = None
        self.thread = threading.Thread(target=self._serve, name="mission-robot", daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        import struct

        conn, _ = self.listen.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        count = None
        try:
            while True:
                data = conn.recv(65536)
                if not data:
                    return
                for m in self.mav.parse_buffer(data) or []:
                    t = m.get_type()
                    if t == "MISSION_COUNT":
                        count = m.count
                        conn.sendall(self.mod.MAVLink_mission_request_int_message(255, 190, 0, 0).pack(self.mav))
                    elif t == "MISSION_ITEM_INT" and count is not None:
                        self.items[m.seq] = struct.pack("<4fii f", m.param1, m.param2, m.param3, m.param4,
                                                        m.x, m.y, m.z)
                        if m.seq + 1 < count:
                            reply = self.mod.MAVLink_mission_request_int_message(255, 190, m.seq + 1, 0)
                        else:
                            reply = self.mod.MAVLink_mission_ack_message(255, 190, 0, 0)
                        conn.sendall(reply.pack(self.mav))
        except OSError as exc:
            self.error = str(exc)
        finally:
            conn.close()

    def close(self) -> None:
        self.listen.close()


def upload_mission(n_segments: int, latency_s: float, timeout_s: float = 600.0) -> dict:
    """The same records by the mission protocol through a delaying proxy; returns {"time_s",
    "items"}. RuntimeError unless the far end received every byte."""
    from ..sitl.faults import LinkProxy
    from .mavlink import dialect

    recs = line_records(n_segments)
    blob = mission_blob(recs)
    n_items = 2 * len(recs)
    mod = dialect()
    host_mav = mod.MAVLink(None, srcSystem=255, srcComponent=190)
    robot = _MissionRobot()
    try:
        with LinkProxy(robot.port, up=_delay(latency_s), down=_delay(latency_s)) as proxy:
            s = socket.create_connection(("127.0.0.1", proxy.port), timeout=5.0)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            s.settimeout(1.0)
            try:
                t0 = time.monotonic()
                s.sendall(mod.MAVLink_mission_count_message(1, 1, n_items, 0).pack(host_mav))
                deadline = t0 + timeout_s
                done = False
                while not done:
                    if time.monotonic() > deadline:
                        raise RuntimeError(f"mission upload of {n_items} items not done in {timeout_s:g} s")
                    try:
                        data = s.recv(65536)
                    except socket.timeout:
                        continue
                    if not data:
                        raise RuntimeError("the mission responder closed the link")
                    for m in host_mav.parse_buffer(data) or []:
                        if m.get_type() == "MISSION_REQUEST_INT":
                            s.sendall(mission_item(mod, host_mav, blob, m.seq))
                        elif m.get_type() == "MISSION_ACK":
                            done = True
                t1 = time.monotonic()
            finally:
                s.close()
    finally:
        robot.close()
    got = b"".join(robot.items.get(i, b"") for i in range(n_items))
    if robot.error or got != blob[: n_items * MISSION_ITEM_BYTES]:
        raise RuntimeError(f"the mission responder received {len(robot.items)} of {n_items} items intact "
                           f"({robot.error or 'bytes differ'})")
    return {"time_s": t1 - t0, "items": n_items}


def figures(n_segments: int, latency_s: float, command: str) -> list[dict]:
    w = upload_windowed(n_segments, latency_s)
    m = upload_mission(n_segments, latency_s)
    link = f"loopback TCP through a proxy, {latency_s * 1000:g} ms one-way latency"
    ratio = w["time_s"] / m["time_s"]
    return [
        {"name": f"upload {n_segments} segments to SITL, MAVLink windowed, {link}",
         "value": round(w["time_s"], 3), "unit": "s", "command": command},
        {"name": f"upload {n_segments} segments, MAVLink mission protocol, {link}",
         "value": round(m["time_s"], 3), "unit": "s", "command": command},
        {"name": f"windowed / mission protocol upload time, {link}", "value": round(ratio, 4),
         "unit": "ratio", "command": command, "limit": 0.2, "pass": ratio <= 0.2},
    ]


def main(argv: list[str] | None = None) -> int:
    ap, args, command = bench_arguments("mecanum.link.bench_live", __doc__.split("\n")[0], argv,
                                        lambda ap: ap.add_argument("--latency-ms", type=float, default=20.0),
                                        "SITL's upload buffer holds 2,049 records")
    if not 0 < args.latency_ms <= 1000:
        ap.error("--latency-ms must be in (0, 1000]")
    emit_figures(figures(args.segments, args.latency_ms / 1000.0, command), args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
