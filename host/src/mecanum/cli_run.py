"""The run sub-commands: ``mecanum run`` (run a trajectory file on a robot and write its run
directory), ``mecanum report`` and ``mecanum compare`` (reports of run directories, from
mecanum.run.rebuild) and ``mecanum sitl`` (the SITL program in the foreground).

``add_run_commands(subparsers)`` adds the parsers; each ``cmd_*(args)`` returns the exit code:
0 done, 2 failure with one sentence on stderr, 130 interrupted by Ctrl-C (``run``).
"""

from __future__ import annotations

import argparse
import sys
import time

__all__ = ["add_run_commands", "cmd_run", "cmd_report", "cmd_compare", "cmd_sitl", "default_out_dir"]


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
    key = None
    if args.signing_key_file is not None:
        from .sitl.client import read_key_file

        try:
            key = read_key_file(args.signing_key_file)
        except ValueError as exc:
            print(f"mecanum run: {exc}", file=sys.stderr)
            return 2
    try:
        res = execute_run(args.connect, args.traj_file, out, traj_id=args.traj_id,
                          telemetry_hz=args.telemetry_hz, print_fn=p, secret_key=key)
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
        f"tracking error (reference - odometry, reported by the robot in whole mm): RMS "
        f"{mm(s.get('tracking_error_rms_m'))}, max {mm(s.get('tracking_error_max_m'))} "
        f"over {s.get('tracking_samples')} samples",
        f"energy proxy sum U^2 dt: {s.get('sum_u2_dt_v2s', 0):.4g} V^2 s, peak voltage {s.get('peak_voltage_v', 0):.2f} V",
        f"events: {s.get('saturation_events')} saturation, {s.get('slip_events')} slip; "
        f"faults: {', '.join(s.get('faults_latched') or []) or 'none'}",
    ]


def add_run_commands(subparsers) -> None:
    r = subparsers.add_parser("run", help="run a trajectory file on a robot (or SITL) and log the run")
    r.add_argument("traj_file", metavar="TRAJ_FILE", help="trajectory file (mecanum traj make ...)")
    r.add_argument("--connect", required=True, metavar="ADDRESS",
                   help="the robot: a pymavlink address (tcp:127.0.0.1:5760, udp:..., "
                        "/dev/ttyACM0,921600) or can:SPEC for CAN through python-can "
                        "(can:interface=slcan,channel=socket://127.0.0.1:5761,node=1; bare "
                        "can: takes python-can's own configuration)")
    r.add_argument("--out", metavar="DIR", help="run directory (default: build/runs/run-DATE-TIME)")
    r.add_argument("--traj-id", type=int, default=1, help="trajectory id for the upload, 1 .. 65535 (default 1)")
    r.add_argument("--telemetry-hz", type=int, default=50,
                   help="pose, wheel and trajectory telemetry rate during the run [Hz] (default 50)")
    r.add_argument("--signing-key-file", metavar="FILE",
                   help="MAVLink 2 signing key of a keyed robot: a file of 64 hex digits")
    r.set_defaults(func=cmd_run)

    rp = subparsers.add_parser("report", help="rewrite the summary and plots of a run directory from its logs")
    rp.add_argument("run_dir", metavar="RUN_DIR", help="run directory (mecanum run, make demo)")
    rp.set_defaults(func=cmd_report)

    cp = subparsers.add_parser("compare", help="compare the summaries of two runs and overlay their paths")
    cp.add_argument("run_a", metavar="RUN_A", help="first run directory (A)")
    cp.add_argument("run_b", metavar="RUN_B", help="second run directory (B; differences are B - A)")
    cp.add_argument("--out", metavar="PNG", default="compare.png",
                    help="overlay plot of paths and tracking errors (default: compare.png)")
    cp.set_defaults(func=cmd_compare)

    sp = subparsers.add_parser("sitl", help="run the SITL program in the foreground (Ctrl-C stops it)")
    sp.add_argument("--tcp", type=int, default=5760, metavar="PORT",
                    help="TCP port to listen on (default 5760; 0: a free one)")
    sp.add_argument("--udp", type=int, metavar="PORT", help="also listen on this UDP port")
    mode = sp.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true",
                      help="run trajectories as fast as the machine allows (docs/sitl.md)")
    mode.add_argument("--speedup", type=float, default=1.0, metavar="X",
                      help="simulated seconds per wall-clock second (default 1)")
    sp.add_argument("--duration", type=float, metavar="S", help="exit after S simulated seconds")
    sp.add_argument("--profile", metavar="NAME",
                    help="robot profile the simulated robot and its parameters come from")
    sp.add_argument("--flash", metavar="FILE",
                    help="emulated flash file: saved parameters survive a restart with it")
    sp.add_argument("sitl_args", nargs=argparse.REMAINDER, metavar="-- OPTION ...",
                    help="further options of the SITL program after --, e.g. -- --noise 0.5 --seed 3")
    sp.set_defaults(func=cmd_sitl)


def cmd_report(args: argparse.Namespace) -> int:
    from .run.rebuild import rebuild_report

    s, plots = rebuild_report(args.run_dir)
    for line in summary_lines(s):
        print(line)
    print(f"rewrote {args.run_dir}/summary.json and {len(plots)} plots from the logs "
          f"({s['frames_logged']} frames)")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from .run.rebuild import compare_runs

    c = compare_runs(args.run_a, args.run_b, args.out)
    for line in c.lines():
        print(line)
    print(f"wrote {c.plot}")
    return 0


def cmd_sitl(args: argparse.Namespace) -> int:
    """The SITL program in the foreground, on this terminal: prints the address to connect to;
    Ctrl-C reaches the program too, which stops and prints its tick counts; returns 0, or 2
    when the program ends with an error of its own."""
    import socket
    import subprocess

    from .sitl import SitlProcess, find_free_port, wait_listening
    from .sitl.process import SitlError

    extra = list(args.sitl_args or [])
    if extra and extra[0] == "--":
        extra = extra[1:]
    port = find_free_port() if args.tcp == 0 else args.tcp
    kw: dict = {"lockstep": True} if args.lockstep else {"speedup": args.speedup}
    for name in ("profile", "flash"):
        if getattr(args, name) is not None:
            kw[name] = getattr(args, name)
    try:
        sp = SitlProcess(port, args.udp, duration_s=args.duration, extra_args=extra, **kw)
    except TypeError:
        raise SitlError("this host package's SITL support has no --profile / --flash "
                        "(mecanum.sitl.SitlProcess); pass the program's own options after --") from None
    if not sp.binary.is_file():
        raise SitlError(f"no SITL program at {sp.binary}: build it with 'make sitl-bin'")
    with socket.socket() as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            raise SitlError(f"TCP port {port} is in use (another SITL or ground station?): choose "
                            "another with --tcp PORT, or --tcp 0 for a free one") from None
    # The program writes to this terminal itself (its banner, and its counts at the end), so
    # nothing it prints waits in a pipe when Ctrl-C ends this tool.
    proc = subprocess.Popen(sp.args)
    try:
        try:
            wait_listening(port, 5.0, proc=proc)
        except SitlError as exc:
            raise SitlError(f"SITL did not start ({' '.join(sp.args)}): {exc}") from None
        print(f"SITL ({' '.join(sp.args)}) listening: connect with --connect {sp.address}"
              + (f" or udpout:127.0.0.1:{args.udp}" if args.udp else "") + "; Ctrl-C stops it",
              flush=True)
        status = proc.wait()
    except KeyboardInterrupt:
        try:
            proc.wait(2.0)  # it got the terminal's Ctrl-C as well, and stops by itself
        except subprocess.TimeoutExpired:
            proc.terminate()
            proc.wait(5.0)
        print("SITL stopped", flush=True)
        return 0
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    print(f"SITL exited with status {status}")
    return 0 if status == 0 else 2
