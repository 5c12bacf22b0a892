"""Fault injection for the simulated robot, and the reliability campaign.

- ``Damage``: what a bad link does to a stream of frames, at set rates with a seed: drops,
  bit errors, duplicates, reordering (a frame held back behind the next one), delays, and cuts.
- ``LinkProxy``: a TCP proxy between a host and SITL (or any TCP robot link) that applies one
  ``Damage`` per direction to whole MAVLink 2 frames, and can cut the link.
- ``campaign``: randomised upload sessions (random trajectories, random damage rates, seeded)
  between the host's ``HostUpload`` and the robot's session behind its MAVLink adapter,
  compiled for the host (``build/transport/gcc/mec_link_robot``), over a damaged link in
  virtual time. Every session must end either *verified* (the host was told ACCEPTED and the
  robot's READY copy has the host's record count and CRC-32, computed by the robot over what
  it stored) or *refused* (the host got a documented MEC_ERROR code, so it starts nothing; the
  robot holds nothing READY under that id, or, counted apart as ``refused-ready-intact``, a
  copy with the host's CRC that nobody starts); anything else (a damaged copy READY, an
  accepted upload whose copy differs, an infeasible trajectory accepted, an undocumented
  code) is a failure.

``python -m mecanum.sitl.faults --sessions 1000 --seed 1 --out build/bench/faults.json`` runs
the campaign and writes its figures ({name, value, unit, command} each).
"""

from __future__ import annotations

import heapq
import json
import random
import select
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mecanum.link.robot_program import PROGRAM, RobotProgram, RobotProgramError

__all__ = ["FaultError", "Damage", "split_frames", "LinkProxy", "SessionResult", "CampaignResult",
           "random_trajectory", "campaign", "main"]

ROOT = Path(__file__).resolve().parents[4]
ROBOT = PROGRAM


class FaultError(ValueError):
    """A fault-injection parameter is out of range; the message names it."""


def _rate(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= float(v) <= 1.0:
        raise FaultError(f"{name} must be a probability in [0, 1], got {v!r}")
    return float(v)


@dataclass
class Damage:
    """Per-frame damage of one direction of a link. Each frame is, independently: dropped with
    probability ``drop``; else one of its bits flipped with probability ``corrupt``; sent twice
    with probability ``duplicate``; delayed by ``delay_s`` with probability ``delay`` (so later
    frames overtake it); held back behind the next frame with probability ``reorder``.
    ``seed`` makes the sequence of decisions repeatable. ``lose_corrupted``: the receiver's own
    check catches every bit error (CAN's CRC-15 in the controller), so a corrupted frame is lost
    instead of delivered."""

    drop: float = 0.0
    corrupt: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay: float = 0.0
    delay_s: float = 0.0
    seed: int = 0
    lose_corrupted: bool = False
    counts: Counter = field(default_factory=Counter, repr=False)

    def __post_init__(self) -> None:
        for n in ("drop", "corrupt", "duplicate", "reorder", "delay"):
            setattr(self, n, _rate(n, getattr(self, n)))
        if isinstance(self.delay_s, bool) or not isinstance(self.delay_s, (int, float)) or not 0 <= self.delay_s <= 60:
            raise FaultError(f"delay_s must be a number of seconds in [0, 60], got {self.delay_s!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise FaultError(f"seed must be an int, got {self.seed!r}")
        self._rng = random.Random(self.seed)
        self._held: tuple[float, bytes] | None = None

    @property
    def clean(self) -> bool:
        return not (self.drop or self.corrupt or self.duplicate or self.reorder or self.delay)

    def feed(self, frame: bytes) -> list[tuple[float, bytes]]:
        """The frames to send now for one frame in, as (extra delay s, bytes), in order."""
        r = self._rng
        self.counts["frames"] += 1
        out: list[tuple[float, bytes]] = []
        if r.random() < self.drop:
            self.counts["dropped"] += 1
            return self.flush()
        if r.random() < self.corrupt and frame:
            b = bytearray(frame)
            b[r.randrange(len(b))] ^= 1 << r.randrange(8)
            frame = bytes(b)
            self.counts["corrupted"] += 1
            if self.lose_corrupted:
                return self.flush()
        d = 0.0
        if r.random() < self.delay:
            d = float(self.delay_s)
            self.counts["delayed"] += 1
        out.append((d, frame))
        if r.random() < self.duplicate:
            out.append((d, frame))
            self.counts["duplicated"] += 1
        if self._held is None and r.random() < self.reorder:
            self._held = out.pop(0)
            self.counts["reordered"] += 1
            return out
        return out + self.flush()

    def flush(self) -> list[tuple[float, bytes]]:
        """Releases a frame held back for reordering (call when the link goes idle)."""
        h, self._held = self._held, None
        return [h] if h is not None else []


def split_frames(buf: bytearray) -> list[bytes]:
    """Takes whole MAVLink 2 frames (and bytes before a frame start, as one piece) from the
    front of buf; what may be the start of an incomplete frame stays in buf."""
    out: list[bytes] = []
    while buf:
        start = buf.find(0xFD)
        if start < 0:
            out.append(bytes(buf))
            buf.clear()
            break
        if start > 0:
            out.append(bytes(buf[:start]))
            del buf[:start]
        if len(buf) < 3:
            break
        total = 12 + buf[1] + (13 if buf[2] & 0x01 else 0)
        if len(buf) < total:
            break
        out.append(bytes(buf[:total]))
        del buf[:total]
    return out


class LinkProxy:
    """A TCP proxy on 127.0.0.1 (a free port, ``address``) to the robot at 127.0.0.1:target_port.

    One host connection at a time; for it the proxy opens one connection to the robot. Whole
    MAVLink 2 frames go through ``up`` (host to robot) and ``down`` (robot to host) ``Damage``.
    ``cut()`` closes both connections and refuses new ones until ``restore()``: the link is gone,
    as an unplugged radio. Use as a context manager; the proxy runs in a thread.

    For a new host connection the proxy tries to reach the robot for ``CONNECT_TIMEOUT_S``
    before it gives up and closes the host's connection. ``events`` says why each pair of
    connections ended.
    """

    #: How long the proxy keeps trying to reach the robot for a new host connection.
    CONNECT_TIMEOUT_S = 3.0

    def __init__(self, target_port: int, up: Damage | None = None, down: Damage | None = None) -> None:
        if isinstance(target_port, bool) or not isinstance(target_port, int) or not 1 <= target_port <= 65535:
            raise FaultError(f"target_port must be an int in [1, 65535], got {target_port!r}")
        self.target_port = target_port
        self.up = up or Damage()
        self.down = down or Damage()
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listen.bind(("127.0.0.1", 0))
        self._listen.listen(1)
        self.port = int(self._listen.getsockname()[1])
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._cut = False
        self._host: socket.socket | None = None
        self._robot: socket.socket | None = None
        self._pending: list[tuple[float, int, str, bytes]] = []
        self._n = 0
        self._buf = {"up": bytearray(), "down": bytearray()}
        self._idle_since = {"up": 0.0, "down": 0.0}
        self._t0 = time.monotonic()
        #: Why connections ended, oldest first ("1.234 s: robot closed its connection"): what a
        #: failing test prints to tell a link fault from a robot fault.
        self.events: list[str] = []
        self._thread = threading.Thread(target=self._run, name="link-proxy", daemon=True)

    @property
    def address(self) -> str:
        return f"tcp:127.0.0.1:{self.port}"

    def start(self) -> LinkProxy:
        self._thread.start()
        return self

    def __enter__(self) -> LinkProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._drop_connections()
        self._listen.close()

    def cut(self) -> None:
        """The link goes: both connections close, nothing passes until restore()."""
        with self._lock:
            self._cut = True
            self._event("link cut")
            self._drop_connections()

    def restore(self) -> None:
        with self._lock:
            self._cut = False

    def _drop_connections(self) -> None:
        for s in (self._host, self._robot):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        self._host = self._robot = None
        self._pending.clear()
        for b in self._buf.values():
            b.clear()

    def _event(self, what: str) -> None:
        self.events.append(f"{time.monotonic() - self._t0:.3f} s: {what}")

    def _queue(self, direction: str, items: list[tuple[float, bytes]], now: float) -> None:
        for d, fr in items:
            self._n += 1
            heapq.heappush(self._pending, (now + d, self._n, direction, fr))

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                socks = [self._listen] + [s for s in (self._host, self._robot) if s is not None]
                wait = 0.02
                if self._pending:
                    wait = max(0.0, min(wait, self._pending[0][0] - time.monotonic()))
            try:
                ready, _, _ = select.select(socks, [], [], wait)
            except (OSError, ValueError):
                continue
            with self._lock:
                now = time.monotonic()
                for s in ready:
                    if s is self._listen:
                        self._accept()
                    elif s is self._host or s is self._robot:
                        direction = "up" if s is self._host else "down"
                        try:
                            data = s.recv(65536)
                        except OSError:
                            data = b""
                        if not data:
                            self._event(("host" if direction == "up" else "robot") + " closed its connection")
                            self._drop_connections()
                            break
                        buf = self._buf[direction]
                        buf += data
                        dmg = self.up if direction == "up" else self.down
                        for fr in split_frames(buf):
                            self._queue(direction, dmg.feed(fr), now)
                        self._idle_since[direction] = now
                # A frame held back for reordering goes out once its direction is idle.
                for direction, dmg in (("up", self.up), ("down", self.down)):
                    if now - self._idle_since[direction] > 0.05:
                        self._queue(direction, dmg.flush(), now)
                while self._pending and self._pending[0][0] <= now:
                    _, _, direction, fr = heapq.heappop(self._pending)
                    dst = self._robot if direction == "up" else self._host
                    if dst is None:
                        continue
                    try:
                        dst.sendall(fr)
                    except OSError as exc:
                        self._event(f"sending to the {'robot' if direction == 'up' else 'host'} failed: {exc}")
                        self._drop_connections()
                        break

    def _accept(self) -> None:
        try:
            c, _ = self._listen.accept()
        except OSError:
            return
        if self._cut:
            c.close()
            return
        # A robot that has just started (or is replacing its previous client) may not take the
        # connection at the first attempt: retry for a while rather than reset a host whose
        # first command is already on its way.
        deadline = time.monotonic() + self.CONNECT_TIMEOUT_S
        while True:
            try:
                r = socket.create_connection(("127.0.0.1", self.target_port), timeout=1.0)
                break
            except OSError as exc:
                if time.monotonic() >= deadline or self._stop.is_set():
                    self._event(f"robot at 127.0.0.1:{self.target_port} refused the connection: {exc}")
                    c.close()
                    return
                time.sleep(0.05)
        self._drop_connections()
        for s in (c, r):
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._host, self._robot = c, r


# ---- the campaign ------------------------------------------------------------------------------

def random_trajectory(rng: random.Random, max_segments: int = 60) -> tuple[list[dict[str, int]], bool]:
    """(records, feasible): a start record and 1 .. max_segments segments of straight motion
    at a random constant body velocity, durations random multiples of 10 us in [10 ms, 0.5 s],
    every end state an exact integer, so that mec_traj_load accepts it; with probability 0.1
    one segment is made to move too far for its duration (feasible False: the robot must
    refuse it with a trajectory error after the CRC check)."""
    n = rng.randint(1, max_segments)
    vx, vy = rng.randint(-400_000, 400_000), rng.randint(-400_000, 400_000)   # um/s
    om = rng.randint(-800_000, 800_000)                                        # urad/s
    x, y, psi = rng.randint(-5_000_000, 5_000_000), rng.randint(-5_000_000, 5_000_000), rng.randint(-3_000_000, 3_000_000)
    recs = []
    for i in range(n + 1):
        d = 0 if i == 0 else 10 * rng.randint(1_000, 50_000)
        x, y, psi = x + vx * d // 1_000_000, y + vy * d // 1_000_000, psi + om * d // 1_000_000
        recs.append({"duration_us": d, "x_um": x, "y_um": y, "psi_urad": psi, "vx_um_s": vx, "vy_um_s": vy,
                     "omega_urad_s": om, "ax_um_s2": 0, "ay_um_s2": 0, "alpha_urad_s2": 0})
    feasible = rng.random() >= 0.1
    if not feasible:
        k = rng.randint(1, n)
        recs[k]["duration_us"] = 10_000
        for j in range(k, n + 1):
            recs[j]["x_um"] += 50_000_000 if recs[k]["x_um"] < 0 else -50_000_000
    return recs, feasible


class _Robot(RobotProgram):
    """The robot program of the campaign; its failures are the campaign's (FaultError)."""

    def __init__(self, path: Path) -> None:
        try:
            super().__init__(path)
        except RobotProgramError as exc:
            raise FaultError(str(exc)) from None

    def send(self, line: str) -> list[str]:
        try:
            return super().send(line)
        except RobotProgramError as exc:
            raise FaultError(str(exc)) from None


@dataclass(frozen=True)
class SessionResult:
    index: int
    outcome: str          # "verified", "refused", or a failure ("wrong-accepted", "ran-refused", ...)
    error: int            # MEC_ERROR magnitude of a refusal, 0 when verified
    transport: str        # "mavlink" or "can"
    segments: int
    feasible: bool
    records_sent: int
    crc_restarts: int     # uploads the robot discarded for a CRC-32 mismatch, restarted by the host
    virtual_s: float
    damage: dict[str, float]


@dataclass
class CampaignResult:
    sessions: list[SessionResult]
    wall_s: float

    @property
    def failures(self) -> list[SessionResult]:
        return [s for s in self.sessions if s.outcome not in ("verified", "refused", "refused-ready-intact")]

    def counts(self) -> Counter:
        return Counter(s.outcome for s in self.sessions)

    def errors(self) -> Counter:
        return Counter(s.error for s in self.sessions if s.outcome in ("refused", "refused-ready-intact"))


def _session(robot: _Robot, clock: list[float], i: int, rng: random.Random, documented: set[int],
             transport: str) -> SessionResult:
    from mecanum.link.can import CanCodec
    from mecanum.link.mavlink import MavlinkCodec
    from mecanum.link.upload import HostUpload, UploadError

    recs, feasible = random_trajectory(rng)
    rates = {"drop": rng.uniform(0, 0.3), "corrupt": rng.uniform(0, 0.1), "duplicate": rng.uniform(0, 0.1),
             "reorder": rng.uniform(0, 0.1), "delay": rng.uniform(0, 0.1), "delay_s": rng.uniform(0, 0.5),
             "tamper": rng.uniform(0, 0.02) if rng.random() < 0.3 else 0.0}
    seed = rng.getrandbits(32)
    link_rates = {k: v for k, v in rates.items() if k != "tamper"}
    # On CAN the controllers' CRC-15 turns a bit error into a lost frame.
    up = Damage(**link_rates, seed=seed, lose_corrupted=transport == "can")
    down = Damage(**link_rates, seed=seed + 1, lose_corrupted=transport == "can")
    # A cut: for a random interval nothing passes in either direction.
    t0 = clock[0]
    cut = None
    if rng.random() < 0.2:
        a = t0 + rng.uniform(0, 1.0)
        cut = (a, a + rng.uniform(0.1, 3.0))
        rates["cut_s"] = cut[1] - cut[0]
    traj_id = 1 + i % 65535
    host = HostUpload(traj_id, recs, window=rng.choice([8, 16, 32, 64]))
    hc = MavlinkCodec(255, 190)
    rc = MavlinkCodec(1, 1)
    can = CanCodec(1)
    latency, reply_timeout = 0.005, 0.3
    events: list[tuple[float, int, str, bytes]] = []
    n = [0]

    def now() -> float:
        return clock[0]

    def push(direction: str, frame: bytes) -> None:
        if cut is not None and cut[0] <= now() < cut[1]:
            return
        dmg = up if direction == "up" else down
        for d, fr in dmg.feed(frame):
            n[0] += 1
            heapq.heappush(events, (now() + latency + d, n[0], direction, fr))

    def can_bytes(fid: int, data: bytes) -> bytes:
        return fid.to_bytes(4, "little") + data

    def emit(msgs) -> None:
        for name, fields in msgs:
            if name == "MEC_TRAJ_SEGMENT" and rates["tamper"] and rng.random() < rates["tamper"]:
                # Damage the link cannot see: a record changed before framing, with a valid
                # checksum (MAVLink's, or the CAN head check). Only the trajectory's CRC-32 can tell.
                fields = dict(fields, x_um=fields["x_um"] + rng.choice([-1, 1]))
            if transport == "mavlink":
                push("up", hc.encode(name, fields))
                continue
            f = {k: v for k, v in fields.items() if k not in ("target_system", "target_component")}
            if name == "MEC_TRAJ_SEGMENT":
                frames = can.segment_frames(f.pop("traj_id"), f.pop("seq"), f)
            else:
                frames = [can.encode(name, f)]
            for fid, data in frames:
                push("up", can_bytes(fid, data))

    def deliver(direction: str, fr: bytes) -> None:
        if direction == "up":
            robot.send(f"T {int(now() * 1000)}")
            if transport == "mavlink":
                line_out = f"M {fr.hex()}"
            else:
                # A bit error may leave an identifier beyond 29 bits: no CAN controller sends it.
                fid = int.from_bytes(fr[:4], "little")
                if fid >= 1 << 29 or len(fr) - 4 > 8:
                    return
                line_out = f"C {fid:x} {fr[4:].hex()}"
            for line in robot.send(line_out):
                kind, rest = line.split(" ", 1)
                if kind == "M":
                    push("down", bytes.fromhex(rest))
                elif kind == "C":
                    fid_hex, data_hex = (rest.split(" ") + [""])[:2]
                    push("down", can_bytes(int(fid_hex, 16), bytes.fromhex(data_hex)))
        elif transport == "can":
            try:
                name, node, fields = can.decode(int.from_bytes(fr[:4], "little"), fr[4:])
            except ValueError:
                return  # a damaged frame: not ours or not a message
            if node == 1:
                emit(host.on_message(name, fields))
        else:
            try:
                name, fields = rc.decode(fr)
            except ValueError:
                return  # a damaged frame: dropped (the codec resynchronises on the next one)
            emit(host.on_message(name, fields))

    emit(host.start())
    deadline = now() + reply_timeout
    steps = 0
    while not host.done:
        steps += 1
        if steps > 200_000:
            raise FaultError(f"session {i}: the upload did not end")
        if not events or events[0][0] > deadline:
            held = [("up", x) for x in up.flush()] + [("down", x) for x in down.flush()]
            if held:
                # The link went idle: a frame held back for reordering goes out now.
                for direction, (d, fr) in held:
                    n[0] += 1
                    heapq.heappush(events, (now() + latency + d, n[0], direction, fr))
                continue
            clock[0] = max(now(), deadline)
            robot.send(f"T {int(now() * 1000)}")
            emit(host.on_timeout())
            deadline = now() + reply_timeout
            continue
        t, _, direction, fr = heapq.heappop(events)
        clock[0] = max(now(), t)
        deliver(direction, fr)
        if direction == "down":
            deadline = now() + reply_timeout
    # Whatever is still on the wire arrives; then the robot's READY copy, if any, is compared.
    while events:
        t, _, direction, fr = heapq.heappop(events)
        clock[0] = max(now(), t)
        if direction == "up":
            deliver(direction, fr)
    clock[0] += 0.01
    robot.send(f"T {int(now() * 1000)}")
    (q,) = robot.send(f"Q {traj_id}")
    _, st, count, crc = q.split()
    ready = int(st) == 0
    out = host.outcome
    assert out is not None
    if out.accepted:
        outcome = "verified" if ready and int(count) == len(recs) - 1 and int(crc, 16) == host.crc32 else "wrong-accepted"
        if not feasible:
            outcome = "infeasible-accepted"
        error = 0
    else:
        error = out.error
        if ready and int(crc, 16) != host.crc32:
            outcome = "damaged-ready"
        elif ready:
            # The host gave up (every answer lost until its retries ran out) after the robot had
            # verified the upload: the robot holds a correct copy READY that nobody starts.
            outcome = "refused-ready-intact" if error in documented else "undocumented-error"
        elif error not in documented:
            outcome = "undocumented-error"
        else:
            outcome = "refused"
    try:
        host.raise_for_outcome()
    except UploadError:
        pass
    # The next session starts with the robot's session closed and the link idle.
    clock[0] += 2.5
    robot.send(f"T {int(now() * 1000)}")
    return SessionResult(index=i, outcome=outcome, error=error, transport=transport, segments=len(recs) - 1,
                         feasible=feasible,
                         records_sent=out.records_sent, crc_restarts=host.restarts, virtual_s=now() - t0, damage=rates)


def campaign(sessions: int, seed: int = 1, robot_path: Path | None = None, can_share: float = 0.3) -> CampaignResult:
    """Runs `sessions` randomised upload sessions (seeded) against one mec_link_robot, a share
    can_share of them over CAN (the six frames of a record each damaged on their own), the
    others over MAVLink."""
    from mecanum.link.definitions import error_codes

    if isinstance(sessions, bool) or not isinstance(sessions, int) or not 1 <= sessions <= 1_000_000:
        raise FaultError(f"sessions must be an int in [1, 1000000], got {sessions!r}")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise FaultError(f"seed must be an int, got {seed!r}")
    can_share = _rate("can_share", can_share)
    documented = {c for c in error_codes() if c != 0}
    robot = _Robot(robot_path or ROBOT)
    clock = [0.0]
    t0 = time.monotonic()
    try:
        results = []
        for i in range(sessions):
            rng = random.Random(f"{seed}:{i}")
            transport = "can" if rng.random() < can_share else "mavlink"
            results.append(_session(robot, clock, i, rng, documented, transport))
    finally:
        robot.close()
    return CampaignResult(results, time.monotonic() - t0)


def figures(res: CampaignResult, command: str) -> list[dict]:
    c = res.counts()
    n = len(res.sessions)
    figs = [{"name": "fault campaign: upload sessions", "value": n, "unit": "sessions", "command": command},
            {"name": "fault campaign: sessions over CAN", "value": sum(s.transport == "can" for s in res.sessions),
             "unit": "sessions", "command": command},
            {"name": "fault campaign: verified correct", "value": c["verified"], "unit": "sessions", "command": command},
            {"name": "fault campaign: cleanly refused", "value": c["refused"] + c["refused-ready-intact"],
             "unit": "sessions", "command": command},
            {"name": "fault campaign: refused by the host, a correct copy READY on the robot",
             "value": c["refused-ready-intact"], "unit": "sessions", "command": command},
            {"name": "fault campaign: failures (neither)", "value": len(res.failures), "unit": "sessions",
             "command": command},
            {"name": "fault campaign: uploads discarded by the robot's CRC-32 check (then restarted)",
             "value": sum(s.crc_restarts for s in res.sessions), "unit": "uploads", "command": command},
            {"name": "fault campaign: wall time", "value": round(res.wall_s, 3), "unit": "s", "command": command}]
    for code, k in sorted(res.errors().items()):
        figs.append({"name": f"fault campaign: refused with MEC_ERROR {code}", "value": k, "unit": "sessions",
                     "command": command})
    return figs


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="python -m mecanum.sitl.faults", description="upload fault campaign")
    ap.add_argument("--sessions", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    a = ap.parse_args(argv)
    try:
        res = campaign(a.sessions, a.seed)
    except FaultError as exc:
        print(f"fault campaign: {exc}", file=sys.stderr)
        return 2
    cmd = f"python -m mecanum.sitl.faults --sessions {a.sessions} --seed {a.seed}"
    figs = figures(res, cmd)
    for f in figs:
        print(f"{f['name']}: {f['value']} {f['unit']}")
    for s in res.failures:
        print(f"FAILED session {s.index}: {s.outcome} (error {s.error}, damage {s.damage})")
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(figs, indent=1) + "\n")
    return 1 if res.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
