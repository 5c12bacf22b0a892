"""Upload benchmark: wire efficiency and time to upload a trajectory over a link with latency,
against the standard MAVLink mission protocol carrying the same data over the same link.

Usage::

    python -m mecanum.link.bench [--segments 1000] [--out build/bench/protocol.json]

The robot is the firmware's upload session behind its C adapters (build/transport/gcc/
mec_link_robot); the host is ``mecanum.link.upload.HostUpload``. Both run against a
discrete-event model of the link in virtual time: each frame occupies its direction of the
link (or, on CAN, the one shared bus) for its length on the wire, then arrives after the
one-way latency. Frame lengths are exact: MAVLink 2 frames as encoded (10 bits per byte on a
UART with 8N1, 8 on a datagram link), CAN frames bit by bit with their CRC-15 and stuff bits.

The mission-protocol baseline (MISSION_COUNT, then MISSION_REQUEST_INT / MISSION_ITEM_INT one
at a time, MISSION_ACK) is played by Python on both ends over the same link model: it is the
standard protocol's message sequence, not a firmware implementation. A 40-byte record needs
two MISSION_ITEM_INT items (seven 4-byte fields each carry 28 bytes of data).

Wire efficiency is the trajectory's bytes (40 per record) over every byte on the wire in both
directions during the upload (requests, acknowledgements and retransmissions included; UART
start and stop bits excluded). The robot's copy of the windowed upload is checked against the
host's CRC before any figure is written.
"""

from __future__ import annotations

import argparse
import heapq
import json
import struct
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .can import CanCodec
from .mavlink import MavlinkCodec
from .records import RECORD_BYTES, RECORD_FIELDS
from .robot_program import RobotProgram, RobotProgramError
from .upload import HostUpload


# ---- CAN frame length ---------------------------------------------------------------------------

def can_frame_bits(arbitration_id: int, data: bytes) -> int:
    """Bits on the bus of a classic CAN 2.0B extended data frame, stuff bits included, plus the
    3-bit interframe space."""
    id_a, id_b = arbitration_id >> 18 & 0x7FF, arbitration_id & 0x3FFFF
    bits = [0]                                              # SOF
    bits += [id_a >> (10 - i) & 1 for i in range(11)]
    bits += [1, 1]                                          # SRR, IDE
    bits += [id_b >> (17 - i) & 1 for i in range(18)]
    bits += [0, 0, 0]                                       # RTR, r1, r0
    bits += [len(data) >> (3 - i) & 1 for i in range(4)]
    for byte in data:
        bits += [byte >> (7 - i) & 1 for i in range(8)]
    crc = 0
    for b in bits:
        nxt = b ^ (crc >> 14 & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    bits += [crc >> (14 - i) & 1 for i in range(15)]
    stuffed = 0
    run_bit, run = None, 0
    for b in bits:                                          # stuffing covers SOF .. CRC
        if b == run_bit:
            run += 1
        else:
            run_bit, run = b, 1
        if run == 5:
            stuffed += 1
            run_bit, run = 1 - b, 1                         # the stuff bit starts a new run
    return len(bits) + stuffed + 1 + 2 + 7 + 3              # CRC delimiter, ACK, EOF, IFS


# ---- link model ---------------------------------------------------------------------------------

@dataclass
class LinkModel:
    name: str
    latency_s: float
    rate_bit_s: float
    bits_per_byte: int      # 10 for a UART with 8N1, 8 otherwise
    shared: bool            # one medium for both directions (CAN)


class Sim:
    def __init__(self, link: LinkModel) -> None:
        self.link = link
        self.now = 0.0
        self.busy = {"up": 0.0, "down": 0.0}
        self.events: list[tuple[float, int, str, object]] = []
        self.n = 0
        self.wire_bits = 0

    def send(self, direction: str, frame: object, bits: int) -> None:
        key = "up" if self.link.shared else direction
        start = max(self.now, self.busy[key])
        self.busy[key] = start + bits / self.link.rate_bit_s
        self.wire_bits += bits
        self.n += 1
        heapq.heappush(self.events, (self.busy[key] + self.link.latency_s, self.n, direction, frame))

    def next(self):
        t, _, direction, frame = heapq.heappop(self.events)
        self.now = t
        return direction, frame


def _robot() -> RobotProgram:
    try:
        return RobotProgram()
    except RobotProgramError as exc:
        raise SystemExit(str(exc)) from None


def line_records(n_segments: int, seed: int = 0) -> list[dict[str, int]]:
    """A feasible trajectory (mec_traj_load accepts it): constant body velocity along a
    straight line while turning, segment durations random multiples of 10 us in
    [10 ms, 50 ms], so every end state is an exact integer."""
    import random

    rng = random.Random(seed)
    vx, vy, om = 200_000, -100_000, 300_000       # um/s, um/s, urad/s
    x, y, psi = -1_000_000, 2_000_000, 100_000
    recs = []
    for i in range(n_segments + 1):
        d = 0 if i == 0 else 10 * rng.randint(1_000, 5_000)
        x, y, psi = x + vx * d // 1_000_000, y + vy * d // 1_000_000, psi + om * d // 1_000_000
        recs.append({"duration_us": d, "x_um": x, "y_um": y, "psi_urad": psi, "vx_um_s": vx,
                     "vy_um_s": vy, "omega_urad_s": om, "ax_um_s2": 0, "ay_um_s2": 0,
                     "alpha_urad_s2": 0})
    return recs


# ---- windowed upload ----------------------------------------------------------------------------

def run_windowed(link: LinkModel, transport: str, n_segments: int, window: int) -> dict:
    recs = line_records(n_segments)
    host = HostUpload(1, recs, window=window)
    robot = _robot()
    sim = Sim(link)
    mav_host, mav_robot = MavlinkCodec(255, 190), MavlinkCodec(1, 1)
    can = CanCodec(1)
    bpb = link.bits_per_byte
    reply_timeout_s = 4 * link.latency_s + 0.05

    def emit(msgs):
        for name, fields in msgs:
            if transport == "mavlink":
                fr = mav_host.encode(name, fields)
                sim.send("up", ("M", fr), len(fr) * bpb)
            else:
                f = {k: v for k, v in fields.items() if k not in ("target_system", "target_component")}
                frames = (can.segment_frames(f.pop("traj_id"), f.pop("seq"), f)
                          if name == "MEC_TRAJ_SEGMENT" else [can.encode(name, f)])
                for fid, data in frames:
                    sim.send("up", ("C", (fid, data)), can_frame_bits(fid, data))

    emit(host.start())
    while not host.done:
        if not sim.events:
            sim.now += reply_timeout_s
            robot.send(f"T {int(sim.now * 1000)}")
            emit(host.on_timeout())
            continue
        direction, (kind, frame) = sim.next()
        if direction == "up":
            robot.send(f"T {int(sim.now * 1000)}")
            line = f"M {frame.hex()}" if kind == "M" else f"C {frame[0]:x} {frame[1].hex()}"
            for reply in robot.send(line):
                k, rest = reply.split(" ", 1)
                if k == "M":
                    fr = bytes.fromhex(rest)
                    sim.send("down", ("M", fr), len(fr) * bpb)
                else:
                    fid_hex, data_hex = rest.split(" ")
                    fid, data = int(fid_hex, 16), bytes.fromhex(data_hex)
                    sim.send("down", ("C", (fid, data)), can_frame_bits(fid, data))
        else:
            if kind == "M":
                name, fields = mav_robot.decode(frame)
            else:
                name, _, fields = can.decode(*frame)
            emit(host.on_message(name, fields))
    (q,) = robot.send("Q 1")
    robot.close()
    outcome = host.raise_for_outcome()
    st, count, crc = q.split()[1:]
    if int(st) != 0 or int(count) != n_segments or int(crc, 16) != host.crc32:
        raise SystemExit(f"robot's copy differs from the host's: {q}")
    payload = (n_segments + 1) * RECORD_BYTES
    wire_bytes = sim.wire_bits / bpb if transport == "mavlink" else sim.wire_bits / 8
    return {"time_s": sim.now, "efficiency": payload / wire_bytes, "records_sent": outcome.records_sent}


# ---- mission protocol baseline ------------------------------------------------------------------

MISSION_ITEM_BYTES = 28  # seven 4-byte fields of MISSION_ITEM_INT carry data


def mission_blob(recs: list[dict[str, int]]) -> bytes:
    """The records' wire bytes, padded to whole MISSION_ITEM_INT items (two per record)."""
    blob = b"".join(struct.pack("<I9i", *[r[f] for f in RECORD_FIELDS]) for r in recs)
    return blob + b"\x5a" * (2 * len(recs) * MISSION_ITEM_BYTES - len(blob))


def mission_item(mod, host_mav, blob: bytes, seq: int) -> bytes:
    """MISSION_ITEM_INT number seq carrying bytes [28 seq, 28 seq + 28) of blob, encoded."""
    chunk = blob[seq * MISSION_ITEM_BYTES:(seq + 1) * MISSION_ITEM_BYTES]
    p = struct.unpack("<4fii f", chunk)
    msg = mod.MAVLink_mission_item_int_message(1, 1, seq, 0, 16, 0, 1, p[0], p[1], p[2], p[3],
                                               p[4], p[5], p[6], 0)
    return bytes(msg.pack(host_mav))


def run_mission(link: LinkModel, n_segments: int) -> dict:
    mav = MavlinkCodec(255, 190)
    mod = mav._mod
    host_mav = mod.MAVLink(None, srcSystem=255, srcComponent=190)
    robot_mav = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    recs = line_records(n_segments)
    blob = mission_blob(recs)
    n_items = 2 * len(recs)
    sim = Sim(link)
    bpb = link.bits_per_byte

    def item(seq: int) -> bytes:
        return mission_item(mod, host_mav, blob, seq)

    def send(direction, msg_bytes):
        sim.send(direction, msg_bytes, len(msg_bytes) * bpb)

    send("up", bytes(mod.MAVLink_mission_count_message(1, 1, n_items, 0).pack(host_mav)))
    done = False
    while not done:
        direction, frame = sim.next()
        m = (robot_mav if direction == "up" else host_mav).parse_buffer(frame)[0]
        t = m.get_type()
        if t == "MISSION_COUNT":
            send("down", bytes(mod.MAVLink_mission_request_int_message(255, 190, 0, 0).pack(robot_mav)))
        elif t == "MISSION_ITEM_INT":
            if m.seq + 1 < n_items:
                send("down", bytes(mod.MAVLink_mission_request_int_message(255, 190, m.seq + 1, 0).pack(robot_mav)))
            else:
                send("down", bytes(mod.MAVLink_mission_ack_message(255, 190, 0, 0).pack(robot_mav)))
        elif t == "MISSION_REQUEST_INT":
            send("up", item(m.seq))
        elif t == "MISSION_ACK":
            done = True
    payload = len(recs) * RECORD_BYTES
    return {"time_s": sim.now, "efficiency": payload / (sim.wire_bits / bpb)}


# ---- figures ------------------------------------------------------------------------------------

LINKS = {
    "serial": LinkModel("UART 115200 baud 8N1, 20 ms one-way latency", 0.020, 115200, 10, False),
    "udp": LinkModel("datagram link 10 Mbit/s, 20 ms one-way latency", 0.020, 10e6, 8, False),
    "can": LinkModel("CAN 1 Mbit/s, 5 ms one-way latency", 0.005, 1e6, 8, True),
}


def figures(n_segments: int, window: int, command: str) -> list[dict]:
    out = []

    def fig(name, value, unit, **kw):
        out.append({"name": name, "value": round(value, 4), "unit": unit, "command": command, **kw})

    for key in ("serial", "udp"):
        link = LINKS[key]
        w = run_windowed(link, "mavlink", n_segments, window)
        m = run_mission(link, n_segments)
        fig(f"upload {n_segments} segments, MAVLink windowed, {link.name}", w["time_s"], "s")
        fig(f"upload {n_segments} segments, MAVLink mission protocol, {link.name}", m["time_s"], "s")
        ratio = w["time_s"] / m["time_s"]
        fig(f"windowed / mission protocol upload time, {link.name}", ratio, "ratio",
            limit=0.2, **{"pass": ratio <= 0.2})
        fig(f"wire efficiency, MAVLink windowed upload ({key})", w["efficiency"], "payload/wire")
        fig(f"wire efficiency, MAVLink mission protocol ({key})", m["efficiency"], "payload/wire")
    link = LINKS["can"]
    c = run_windowed(link, "can", n_segments, window)
    fig(f"upload {n_segments} segments, CAN windowed, {link.name}", c["time_s"], "s")
    fig("wire efficiency, CAN windowed upload (bits with stuffing)", c["efficiency"], "payload/wire")
    return out


def emit_figures(figs: list[dict], out: Path | None) -> None:
    """Prints each figure as a line and, with out, writes them as the JSON list `make bench`
    gathers ({name, value, unit, command, ...})."""
    for f in figs:
        print(f"{f['name']}: {f['value']} {f['unit']}")
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(figs, indent=1) + "\n")


def bench_arguments(module: str, description: str, argv: list[str] | None,
                    add_option: Callable[[argparse.ArgumentParser], object],
                    buffer_note: str) -> tuple[argparse.ArgumentParser, argparse.Namespace, str]:
    """Parses the command line of the upload benchmark ``python -m <module>``.

    Options, in this order in the help: --segments N (default 1000), those ``add_option`` adds
    to the parser, --out FILE. argv None means sys.argv[1:]. --segments outside [1, 2048] is a
    usage error (exit status 2) ending with ``(<buffer_note>)``. Returns the parser (for the
    caller's own checks), the arguments, and the command line as the figures record it.
    """
    ap = argparse.ArgumentParser(prog=f"python -m {module}", description=description)
    ap.add_argument("--segments", type=int, default=1000)
    add_option(ap)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if not 1 <= args.segments <= 2048:
        ap.error(f"--segments must be in [1, 2048] ({buffer_note})")
    command = f"python -m {module} " + " ".join(argv if argv is not None else sys.argv[1:])
    return ap, args, command.strip()


def main(argv: list[str] | None = None) -> int:
    _, args, command = bench_arguments("mecanum.link.bench", __doc__.split("\n")[0], argv,
                                       lambda ap: ap.add_argument("--window", type=int, default=64),
                                       "the robot program's buffer")
    emit_figures(figures(args.segments, args.window, command), args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
