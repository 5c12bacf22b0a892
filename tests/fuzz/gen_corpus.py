"""Writes the seed corpus of the fuzz targets (tests/fuzz/corpus/<target>/) from the protocol
definitions: MAVLink frames packed with the dialect generated from shared/protocol/mecanum.xml,
CAN frames encoded with shared/protocol/mecanum.dbc, records and CRCs with mecanum.link.records.

Each seed is a small valid session in the input format its target's header comment describes.
Run with the project's Python:  .venv/bin/python tests/fuzz/gen_corpus.py
"""
from __future__ import annotations

import re
import struct
import sys
from pathlib import Path

import cantools

from mecanum.link import mavlink as mlink
from mecanum.link.records import record_bytes, segment_check16, trajectory_crc32

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(__file__).resolve().parent / "corpus"
SYS, COMP = 1, 1          # the robot's ids in the harnesses
CAN_NODE = 5              # fuzz_can.c NODE

# fuzz_mav_app.c k_ids, in the same order
MAV_IDS = ["MEC_COMMAND", "MEC_TELEOP", "MEC_TRAJ_BEGIN", "MEC_TRAJ_SEGMENT", "MEC_TRAJ_END",
           "MEC_TRAJ_ABORT", "MEC_PARAM_GET", "MEC_PARAM_SET", "PARAM_SET", "PARAM_REQUEST_READ",
           "PARAM_REQUEST_LIST", "HEARTBEAT", "MEC_STATUS", "MEC_TRAJ_ACK", "COMMAND_LONG", "MEC_EVENT"]
# fuzz_can.c k_frames, in the same order (first entries only are used here)
CAN_IDS = ["MEC_COMMAND", "MEC_TELEOP", "MEC_TRAJ_BEGIN", "MEC_TRAJ_END", "MEC_TRAJ_ABORT",
           "MEC_PARAM_GET", "MEC_PARAM_SET"]
FIELDS = ("duration_us", "x_um", "y_um", "psi_urad", "vx_um_s", "vy_um_s", "omega_urad_s",
          "ax_um_s2", "ay_um_s2", "alpha_urad_s2")

CMD = {"ARM": 1, "DISARM": 2, "START": 3, "PAUSE": 4, "RESUME": 5, "STOP": 6, "ESTOP": 7, "CLEAR": 8,
       "IDENTIFY": 9}


def rec(duration_us: int = 0, **kw: int) -> dict[str, int]:
    r = {f: 0 for f in FIELDS}
    r["duration_us"] = duration_us
    r.update(kw)
    return r


def trajectory(n: int) -> list[dict[str, int]]:
    """Start at rest at the origin, then n rest-to-rest moves of 20 mm in 0.5 s."""
    recs = [rec(0)]
    for i in range(1, n + 1):
        recs.append(rec(500000, x_um=20000 * i, y_um=(-1) ** i * 5000, psi_urad=10000 * i))
    return recs


def mav_frames(recs: list[dict[str, int]], traj_id: int, tail: list[str]) -> list:
    d = mlink.dialect()
    m = d.MAVLink(None, srcSystem=255, srcComponent=190)
    msgs = [m.heartbeat_encode(6, 0, 0, 0, 0), m.mec_command_encode(SYS, COMP, CMD["ARM"], 0),
            m.mec_traj_begin_encode(SYS, COMP, traj_id, len(recs) - 1, trajectory_crc32(recs))]
    for seq, r in enumerate(recs):
        msgs.append(m.mec_traj_segment_encode(SYS, COMP, traj_id, seq, *[r[f] for f in FIELDS]))
    msgs.append(m.mec_traj_end_encode(SYS, COMP, traj_id))
    for c in tail:
        msgs.append(m.mec_command_encode(SYS, COMP, CMD[c], traj_id))
    return [(msg, msg.pack(m)) for msg in msgs]


def mav_structured(frames: list, ticks: int) -> bytes:
    out = bytearray([1])
    for msg, frame in frames:
        name = msg.get_type()
        plen = frame[1]
        out += bytes([MAV_IDS.index(name), plen]) + frame[10:10 + plen]
        out += bytes([0xFF, ticks, 0])
    return bytes(out)


def write(target: str, name: str, data: bytes) -> None:
    d = OUT / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def gen_mav() -> None:
    d = mlink.dialect()
    m = d.MAVLink(None, srcSystem=255, srcComponent=190)
    run = mav_frames(trajectory(2), 7, ["START"])
    write("mav_app", "raw_upload_start", b"\x00" + b"".join(f for _, f in run))
    write("mav_app", "run_ticks", mav_structured(run, 30))
    write("mav_app", "pause_resume_stop",
          mav_structured(mav_frames(trajectory(1), 3, ["START", "PAUSE", "RESUME", "STOP", "DISARM"]), 40))
    tele = [m.mec_command_encode(SYS, COMP, CMD["ARM"], 0), m.mec_teleop_encode(SYS, COMP, 100, -50, 200),
            m.mec_command_encode(SYS, COMP, CMD["ESTOP"], 0), m.mec_command_encode(SYS, COMP, CMD["CLEAR"], 0),
            m.mec_command_encode(SYS, COMP, CMD["IDENTIFY"], 0)]
    write("mav_app", "teleop_estop", mav_structured([(x, x.pack(m)) for x in tele], 30))
    par = [m.param_request_list_encode(SYS, COMP), m.param_request_read_encode(SYS, COMP, b"WDG_TIMEOUT_MS", -1),
           m.param_set_encode(SYS, COMP, b"WDG_TIMEOUT_MS", 500.0, 6),
           m.mec_param_get_encode(SYS, COMP, 0), m.mec_param_set_encode(SYS, COMP, 1, 0)]
    write("mav_app", "params_raw", b"\x00" + b"".join(x.pack(m) for x in par))


def gen_can() -> None:
    db = cantools.database.load_file(str(ROOT / "shared/protocol/mecanum.dbc"))

    def frame(name: str, **sig: int) -> bytes:
        data = db.get_message_by_name(name).encode(sig, strict=False).ljust(8, b"\0")
        return bytes([CAN_IDS.index(name), 0, len(db.get_message_by_name(name).encode(sig, strict=False))]) + data

    recs = trajectory(2)
    tid = 9
    begin = db.get_message_by_name("MEC_TRAJ_BEGIN")
    sig = {s.name: 0 for s in begin.signals}
    sig.update({k: v for k, v in (("traj_id", tid), ("segment_count", len(recs) - 1),
                                  ("crc32", trajectory_crc32(recs))) if k in sig})
    out = bytearray(frame("MEC_TRAJ_BEGIN", **sig))
    for seq, r in enumerate(recs):
        out += bytes([0xF0]) + struct.pack("<H", seq) + record_bytes(r)
    out += frame("MEC_TRAJ_END", traj_id=tid)
    write("can", "upload", bytes(out))
    out += frame("MEC_TRAJ_ABORT", traj_id=tid)
    write("can", "upload_abort", bytes(out))
    write("can", "params", frame("MEC_PARAM_GET", index=0) + frame("MEC_PARAM_SET", index=2, value=0) +
          frame("MEC_COMMAND", command=CMD["IDENTIFY"], traj_id=0))
    # the check signal is computed by the harness; segment_check16 documents the same CRC
    assert segment_check16(tid, 0, recs[0]) >= 0


def gen_upload() -> None:
    recs = trajectory(3)
    crc = trajectory_crc32(recs)
    out = bytearray(struct.pack("<I", 1000))
    out += bytes([0]) + struct.pack("<HHI", 2, len(recs) - 1, crc)
    for seq, r in enumerate(recs):
        out += bytes([1]) + struct.pack("<HH", 2, seq) + record_bytes(r)
    out += bytes([2]) + struct.pack("<H", 2) + bytes([5, 1, 6, 1])
    write("upload", "raw_session_take_release", bytes(out))
    # host uploads: id, segments, damage, order, then 3 bytes per segment
    good = bytes([7, 0, 3, 0, 0]) + bytes([10, 40, 0xF0]) * 3
    damaged = bytes([7, 1, 2, 0x81, 3, 10, 40, 0xF0, 20, 0x10, 0x20, 0x55, 7])
    write("upload", "host_good_take", struct.pack("<I", 0) + good + bytes([5, 0]))
    write("upload", "host_damaged", struct.pack("<I", 0) + damaged + bytes([4, 0xFF, 0x03]) + good)


def gen_params() -> None:
    src = (ROOT / "firmware/core/src/mec_params.c").read_text()
    names = [n for n in re.findall(r'"([A-Z][A-Z0-9_]*)"', src) if len(n) <= 16][:3]
    out = bytearray()
    for i in range(3):
        out += bytes([0]) + struct.pack("<Ii", i, 0)
        out += bytes([1]) + struct.pack("<Ii", i, 1000)
        out += bytes([2]) + struct.pack("<Ii", i, 100)
    write("params", "by_index", bytes(out))
    out = bytearray()
    for n in names:
        out += bytes([0x40]) + struct.pack("<Ii", 0, 50000) + n.encode().ljust(16, b"\0")
    write("params", "by_name", bytes(out))


def gen_traj() -> None:
    recs = trajectory(3)
    body = b"".join(record_bytes(r) for r in recs)
    times = struct.pack("<4I", 0, 499999, 500000, 1700000)
    write("traj", "three_moves", bytes([2]) + body + times)
    turn = [rec(0, vx_um_s=100000), rec(250000, x_um=30000, y_um=10000, vx_um_s=50000, vy_um_s=80000,
                                         omega_urad_s=2000000, psi_urad=400000, ax_um_s2=-10000)]
    write("traj", "moving_turn", bytes([0]) + b"".join(record_bytes(r) for r in turn) + times)


def gen_can_app() -> None:
    """Seeds of fuzz_can_app.c: frames of its k_frames table (the first entries are CAN_IDS),
    whole uploads by selector 0xF0 | k (the harness frames and checks them), ticks by 0xFF."""
    db = cantools.database.load_file(str(ROOT / "shared/protocol/mecanum.dbc"))

    def frame(name: str, **sig: int) -> bytes:
        msg = db.get_message_by_name(name)
        full = {s.name: 0 for s in msg.signals}
        full.update(sig)
        data = msg.encode(full, strict=False)
        return bytes([CAN_IDS.index(name), 0, len(data)]) + data.ljust(8, b"\0")

    def command(name: str, traj_id: int = 0) -> bytes:
        return frame("MEC_COMMAND", command=CMD[name], traj_id=traj_id)

    def ticks(n: int, wheel: int = 0) -> bytes:
        return bytes([0xFF, n, wheel])

    # upload k = 0 (trajectory 1) of 2 records: one rest-to-rest segment of 1 s, 50 mm in x
    upload = bytes([0xF0, 0, 8, 50, 0, 0])
    write("can_app", "run", command("ARM") + upload + command("START", 1) + ticks(250) * 4 + command("STOP") +
          ticks(50))
    write("can_app", "params", frame("MEC_PARAM_GET", index=0) + frame("MEC_PARAM_SET", index=2, value=0) +
          frame("MEC_PARAM_GET", index=40) + command("IDENTIFY"))
    write("can_app", "teleop", command("ARM") + frame("MEC_TELEOP", vx_mm_s=100) + ticks(100) + command("ESTOP") +
          ticks(10) + command("CLEAR"))
    # k & 8: three records (1.0 s and 0.5 s segments), byte 2 of frame 1 (record 0's x/y frame) xored
    # with 1 (the input ends there): the robot must refuse that record, so no trajectory runs
    write("can_app", "damaged_upload", command("ARM") + bytes([0xF8, 1, 8, 50, 0, 0, 3, 20, 0, 4, 1, 2]) +
          command("START", 1) + ticks(100))


def main() -> int:
    gen_mav()
    gen_can()
    gen_can_app()
    gen_upload()
    gen_params()
    gen_traj()
    total = sum(p.stat().st_size for p in OUT.rglob("*") if p.is_file())
    print(f"corpus: {sum(1 for p in OUT.rglob('*') if p.is_file())} seeds, {total} bytes in {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
