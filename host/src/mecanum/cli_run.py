"""The ``mecanum run`` sub-command: run a trajectory file on a robot and write its run directory.

``add_run_commands(subparsers)`` adds the parser; ``cmd_run(args)`` is the command (returns
the exit code: 0 done, 2 failure with one sentence on stderr, 130 interrupted by Ctrl-C).
"""

from __future__ import annotations

import argparse
import sys
import time

__all__ = ["add_run_commands", "cmd_run", "default_out_dir"]


def default_out_dir() -> str:
    return time.strftime("build/runs/run-%Y%m%d-%H%M%S")


def _printer(stream=None):
    """Prints lines; a line starting with "\\r" overwrites the previous one on a terminal and is
    printed as an ordinary line elsewhere (a log file)."""
    out = stream or sys.stdout
    tty = out.isatty()
    state = {"open": False}

    def p(line: str) -> None:
        if line.startswith("\r"):
            if tty:
                out.write("\r" + line[1:] + "\x1b[K")
                out.flush()
                state["open"] = True
                return
            line = line[1:]
        if state["open"]:
            out.write("\n")
            state["open"] = False
        out.write(line + "\n")
        out.flush()

    return p


def cmd_run(args: argparse.Namespace) -> int:
    from .run import RunError, execute_run

    out = args.out or default_out_dir()
    p = _printer()
    try:
        res = execute_run(args.connect, args.traj_file, out, traj_id=args.traj_id,
                          telemetry_hz=args.telemetry_hz, print_fn=p)
    except KeyboardInterrupt:
        p(f"run directory (cut short): {out}")
        return 130
    except RunError as exc:
        print(f"mecanum run: {exc}", file=sys.stderr)
        return 2
    for line in summary_lines(res.summary):
        p(line)
    p(f"run directory: {res.out_dir}")
    return 0


def summary_lines(s: dict) -> list[str]:
    def mm(v):
        return "n/a" if v is None else f"{v * 1000:.1f} mm"

    return [
        f"run: {s.get('trajectory')} ({s.get('duration_s', 0):.2f} s of {s.get('trajectory_duration_s', 0):.2f} s), "
        f"outcome {s.get('outcome')}",
        f"tracking error: RMS {mm(s.get('tracking_error_rms_m'))}, max {mm(s.get('tracking_error_max_m'))} "
        f"over {s.get('tracking_samples')} samples",
        f"energy proxy sum U^2 dt: {s.get('sum_u2_dt_v2s', 0):.4g} V^2 s, peak voltage {s.get('peak_voltage_v', 0):.2f} V",
        f"events: {s.get('saturation_events')} saturation, {s.get('slip_events')} slip; "
        f"faults: {', '.join(s.get('faults_latched') or []) or 'none'}",
    ]


def add_run_commands(subparsers) -> None:
    r = subparsers.add_parser("run", help="run a trajectory file on a robot (or SITL) and log the run")
    r.add_argument("traj_file", metavar="TRAJ_FILE", help="trajectory file (mecanum traj make ...)")
    r.add_argument("--connect", required=True, metavar="ADDRESS",
                   help="pymavlink address of the robot, e.g. tcp:127.0.0.1:5760")
    r.add_argument("--out", metavar="DIR", help="run directory (default: build/runs/run-DATE-TIME)")
    r.add_argument("--traj-id", type=int, default=1, help="trajectory id for the upload, 1 .. 65535 (default 1)")
    r.add_argument("--telemetry-hz", type=int, default=50,
                   help="pose, wheel and trajectory telemetry rate during the run [Hz] (default 50)")
    r.set_defaults(func=cmd_run)
