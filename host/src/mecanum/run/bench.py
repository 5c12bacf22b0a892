"""Run log writer benchmark: sustained telemetry written with no loss, at and above the full
telemetry rate.

    python -m mecanum.run.bench [--seconds 3] [--speedups 1 2 3] [--out build/bench/host-logs.json]

The robot is SITL with every telemetry group at the control rate (TLM_HB_HZ, TLM_POSE_HZ,
TLM_WHEEL_HZ, TLM_TRAJ_HZ = 1000 Hz: 15 messages per 1 ms tick, 15,000 messages per simulated
second, the most the firmware can send), run at ``--speedup`` times real time, so the offered
load is 15,000 x speedup messages per second. The host reads with the path of ``mecanum run``
(pymavlink parsing in mecanum.run.LoggedLink, every frame to the telemetry log and every
message to its CSV table, mecanum.run.RunWriter) for ``--seconds``.

No loss is proven by counting what a reader gets back: the telemetry log is read again with
pymavlink and must hold every frame the loop received, with the robot's sequence numbers
unbroken (a frame the link or the writer lost leaves a gap), and the CSV tables must hold one
row per received message. The rate achieved is compared with the offered one: a host that fell
behind would have throttled SITL (its sends block on a full socket), which shows as fewer
heartbeats than simulated milliseconds. A second figure is the writer alone, fed pre-decoded
messages, without the socket and the parser.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

__all__ = ["measure_link", "measure_writer", "FULL_RATE_MSG_S", "run"]

#: Messages per control tick with every group due: HEARTBEAT + MEC_STATUS, MEC_POSE +
#: MEC_HEADING_VEL, 4 MEC_WHEEL_STATE + 4 MEC_WHEEL_COUNT + MEC_SLIP, MEC_TRAJ_PROGRESS +
#: MEC_TRACKING_ERROR (firmware/app/mec_app_mav.c, mec_app_mav_after_tick).
MSGS_PER_TICK = 15
FULL_RATE_MSG_S = MSGS_PER_TICK * 1000


def _csv_rows(run_dir: Path) -> int:
    n = 0
    for p in (run_dir / "csv").glob("*.csv"):
        with open(p, newline="") as fh:
            n += sum(1 for _ in csv.reader(fh)) - 1
    return n


def _read_back(tlog: Path) -> tuple[int, int]:
    """(robot frames, sequence gaps) of a telemetry log, read with pymavlink."""
    from .rebuild import iter_tlog

    n = gaps = 0
    last = None
    for m in iter_tlog(tlog):
        if m.get_type() == "BAD_DATA":
            gaps += 1
            continue
        if m.get_srcSystem() == 255:
            continue
        s = m.get_seq()
        if last is not None and s != (last + 1) % 256:
            gaps += 1
        last = s
        n += 1
    return n, gaps


def measure_link(speedup: float, seconds: float, out_dir: Path | None = None) -> dict[str, float]:
    """Receives full-rate telemetry from SITL at speedup for seconds through LoggedLink into a
    RunWriter; returns the figures (rate, offered, frames, gaps, read-back counts)."""
    from ..params import ParamClient
    from ..sitl import MavClient, SitlProcess
    from .follow import LoggedLink
    from .writer import RunWriter

    if not seconds > 0:
        raise ValueError(f"seconds must be > 0, got {seconds!r}")
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory()
        out_dir = Path(tmp.name)
    try:
        with SitlProcess(speedup=speedup) as s:
            with ParamClient(s.address) as p:
                for name in ("TLM_HB_HZ", "TLM_POSE_HZ", "TLM_WHEEL_HZ", "TLM_TRAJ_HZ"):
                    p.set(name, 1000)
            client = MavClient(s.address)
            writer = RunWriter(out_dir)
            link = LoggedLink(client, writer)
            try:
                # warm-up: the stream is steady once the first heartbeat of the new link is in
                if link.recv("HEARTBEAT", 2.0) is None:
                    raise RuntimeError("no telemetry from SITL")
                warm = writer.frames
                counts: dict[str, int] = {}
                n = 0
                t0 = time.monotonic()
                while time.monotonic() - t0 < seconds:
                    r = link.recv(None, 1.0)
                    if r is None:
                        raise RuntimeError("SITL went silent during the benchmark")
                    counts[r[0]] = counts.get(r[0], 0) + 1
                    n += 1
                wall = time.monotonic() - t0
            finally:
                writer.close()
                client.close()
        # SITL's own account at exit: "sitl: ticks N sim_s S wall_s W rtf R"
        words = s.output.split()
        rtf = float(words[words.index("rtf") + 1]) if "rtf" in words else float("nan")
        got, gaps = _read_back(out_dir / "run.tlog")
        rows = _csv_rows(out_dir)
        received = warm + n  # everything received was logged, the warm-up included
        return {"speedup": speedup, "offered_msg_s": FULL_RATE_MSG_S * speedup, "rate_msg_s": n / wall,
                "received": received, "logged_frames": got, "csv_rows": rows, "gaps": gaps,
                "sitl_rtf": rtf, "lost": abs(received - got) + abs(received - rows) + gaps}
    finally:
        if tmp is not None:
            tmp.cleanup()


def measure_writer(n: int = 60000) -> dict[str, float]:
    """RunWriter alone: n pre-encoded, pre-decoded full-rate telemetry messages; msg/s."""
    from ..link.mavlink import MavlinkCodec
    from .writer import RunWriter

    codec = MavlinkCodec(1, 1)
    tick = [("MEC_POSE", {"x_mm": 1, "y_mm": 2}),
            ("MEC_HEADING_VEL", {"psi_mrad": 3, "vx_mm_s": 4, "vy_mm_s": 5, "omega_mrad_s": 6}),
            ("MEC_TRAJ_PROGRESS", {"time_ms": 0, "traj_id": 1, "segment_index": 1}),
            ("MEC_TRACKING_ERROR", {"ex_mm": 1, "ey_mm": -1, "epsi_mrad": 2}),
            ("MEC_SLIP", {"residual_mrad_s": 7})]
    tick += [("MEC_WHEEL_STATE", {"rate_mrad_s": 1000 * w, "voltage_mv": 100 * w, "wheel": w}) for w in (1, 2, 3, 4)]
    tick += [("MEC_WHEEL_COUNT", {"count": 10 * w, "wheel": w}) for w in (1, 2, 3, 4)]
    frames = [(codec.encode(nm, f), nm, f) for nm, f in tick]
    with tempfile.TemporaryDirectory() as d:
        w = RunWriter(d)
        t0 = time.perf_counter()
        for k in range(n):
            raw, nm, f = frames[k % len(frames)]
            w.frame(raw)
            w.message(nm, f)
        w.close()
        dt = time.perf_counter() - t0
        rows = _csv_rows(Path(d))
        got, _ = _read_back(Path(d) / "run.tlog")
    return {"rate_msg_s": n / dt, "messages": n, "csv_rows": rows, "logged_frames": got}


def run(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m mecanum.run.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="measurement time per speedup (default 3)")
    ap.add_argument("--speedups", type=float, nargs="+", default=[1.0, 2.0, 3.0],
                    help="SITL speedups: offered load = 15,000 msg/s x speedup (default 1 2 3)")
    ap.add_argument("--out", type=Path, help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    cmd = "python -m mecanum.run.bench " + " ".join(argv)
    figures = []
    for x in args.speedups:
        m = measure_link(x, args.seconds)
        ok = m["lost"] == 0 and m["rate_msg_s"] >= 0.97 * m["offered_msg_s"]
        print(f"run log, SITL at {x:g}x (offered {m['offered_msg_s']:.0f} msg/s): {m['rate_msg_s']:.0f} msg/s "
              f"written, {m['received']} received, {m['logged_frames']} read back from run.tlog, "
              f"{m['csv_rows']} CSV rows, {m['gaps']} sequence gaps, SITL real-time factor "
              f"{m['sitl_rtf']:g}")
        figures.append({"name": f"run log writer (tlog + CSV) through pymavlink, full telemetry x{x:g} "
                                f"(offered {m['offered_msg_s']:.0f} msg/s)",
                        "value": round(m["rate_msg_s"]), "unit": "msg/s", "command": cmd})
        # "at most" targets: the host time per message must fit the time the offered rate
        # leaves (3 % allowed for the measurement window)
        figures.append({"name": f"run log host time per message, full telemetry x{x:g} "
                                f"(keeps up with {m['offered_msg_s']:.0f} msg/s)",
                        "value": round(1e6 / m["rate_msg_s"], 2), "unit": "us", "command": cmd,
                        "limit": round(1e6 / (0.97 * m["offered_msg_s"]), 2), "pass": ok})
        figures.append({"name": f"run log messages lost at full telemetry x{x:g} (read back from tlog "
                                "and CSV, sequence gaps)", "value": int(m["lost"]), "unit": "messages",
                        "command": cmd, "limit": 0, "pass": m["lost"] == 0})
    w = measure_writer()
    print(f"run log writer alone: {w['rate_msg_s']:.0f} msg/s ({w['messages']} messages, "
          f"{w['logged_frames']} read back, {w['csv_rows']} CSV rows)")
    figures.append({"name": "run log writer alone (pre-decoded messages, tlog + CSV)",
                    "value": round(w["rate_msg_s"]), "unit": "msg/s", "command": cmd})
    figures.append({"name": "full telemetry rate of the firmware (15 messages per 1 kHz tick)",
                    "value": FULL_RATE_MSG_S, "unit": "msg/s", "command": cmd})
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(figures, indent=2) + "\n")
    return 0  # the figures carry pass/fail; make bench reports them all


def main() -> None:
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
