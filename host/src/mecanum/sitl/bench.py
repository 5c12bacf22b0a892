"""SITL's real-time factor in lockstep on a figure-eight, with the full plant.

    python -m mecanum.sitl.bench [--period 60] [--out build/bench/sitl.json]

Starts SITL in lockstep, uploads a figure-eight of the given period (0.1 s segments) with the
host upload session, runs it and measures, on the host, the wall time from the START command to
the run's last progress message. Telemetry other than the heartbeat and a 10 Hz progress stream
is switched off for the run, so the figure is the firmware's and the plant's, not the host's
reading speed. Writes the figures in the format of mecanum.bench.report.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Sequence

from mecanum.model.reference import figure_eight

from .client import MavClient, trajectory_records, upload
from .process import SitlProcess

RTF_TARGET = 200.0


def measure(period_s: float) -> dict[str, float]:
    if not period_s > 0:
        raise ValueError(f"period must be > 0 s, got {period_s!r}")
    traj = figure_eight(0.8, 0.4, period_s, heading="sinusoid", psi_amplitude_rad=0.3)
    recs = trajectory_records(traj, 0.1)
    with SitlProcess(lockstep=True) as s:
        c = MavClient(s.address)
        try:
            for name in ("TLM_POSE_HZ", "TLM_WHEEL_HZ"):
                c.param_set(name, 0)
            c.param_set("TLM_TRAJ_HZ", 10)
            if c.command(1)["error"] != 0:           # MEC_CMD_ARM
                raise RuntimeError("SITL refused ARM")
            upload(c, 1, recs)
            t0 = time.monotonic()
            if c.command(3, 1)["error"] != 0:        # MEC_CMD_START
                raise RuntimeError("SITL refused START")
            last = 0
            while last < period_s * 1000 - 100:
                r = c.recv("MEC_TRAJ_PROGRESS", 30.0)
                if r is None:
                    raise RuntimeError("no progress from SITL")
                if r[1]["traj_id"] == 1:
                    last = max(last, r[1]["time_ms"])
            wall = time.monotonic() - t0
        finally:
            c.close()
    return {"sim_s": last / 1000.0, "wall_s": wall, "rtf": (last / 1000.0) / wall}


def run(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m mecanum.sitl.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--period", type=float, default=60.0, help="figure-eight period, s (default 60)")
    ap.add_argument("--out", type=Path, default=None, help="write the figures to this JSON file")
    args = ap.parse_args(argv)
    m = measure(args.period)
    cmd = "python -m mecanum.sitl.bench " + " ".join(argv)
    figures = [
        {"name": f"SITL lockstep real-time factor, {args.period:g} s figure-eight, full plant",
         "value": round(m["rtf"], 1), "unit": "x", "command": cmd},
        {"name": f"SITL lockstep wall time per simulated second (target: {RTF_TARGET:g}x real time)",
         "value": round(1000.0 * m["wall_s"] / m["sim_s"], 3), "unit": "ms", "command": cmd,
         "limit": 1000.0 / RTF_TARGET, "pass": m["rtf"] >= RTF_TARGET},
    ]
    print(f"sitl lockstep: {m['sim_s']:.1f} s simulated in {m['wall_s']:.3f} s: {m['rtf']:.0f}x real time")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


def main() -> None:
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
