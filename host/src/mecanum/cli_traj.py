"""The ``mecanum traj`` sub-commands: make, check, preview (docs/trajectories.md).

``add_traj_commands(subparsers)`` adds the ``traj`` parser to the top-level sub-parsers of
mecanum.cli. Handlers return the exit code: 0 success / feasible; 1 infeasible (one sentence on
stderr); bad input raises ``ValueError`` (the top level prints it as one sentence, exit 2).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

__all__ = ["add_traj_commands", "cmd_make", "cmd_check", "cmd_preview", "KINDS"]

KINDS = ("line", "circle", "figure-eight", "lemniscate", "polygon", "rotate", "waypoints", "expr")


def _limits(args: argparse.Namespace):
    from .traj import Limits

    return Limits(wheel_rate_rad_s=args.wheel_rate_limit, voltage_v=args.voltage_limit,
                  accel_m_s2=args.accel_limit, alpha_rad_s2=args.alpha_limit,
                  trailer_rod_m=args.trailer,
                  hitch_limit_rad=math.radians(args.hitch_limit_deg))


def _robot(name: str | None):
    from .profiles import load_robot

    if not name:
        raise ValueError("--profile is required (the file names no profile)")
    return load_robot(name)


def _periodic(args: argparse.Namespace):
    from . import traj as T

    k = args.kind
    modes = {"circle": ("tangent", "free"), "figure-eight": ("tangent", "sinusoid")}
    if k in modes and args.heading_mode not in modes[k]:
        raise ValueError(f"--heading-mode {args.heading_mode} does not apply to the {k} "
                         f"(choose {' or '.join(modes[k])})")
    if k == "circle":
        return T.circle((0.0, 0.0), args.radius, args.period, heading=args.heading_mode,
                        psi0_rad=args.psi, psi_rate_rad_s=args.psi_rate)
    if k == "figure-eight":
        return T.figure_eight(args.width, args.height, args.period, heading=args.heading_mode,
                              psi0_rad=args.psi, psi_amplitude_rad=args.psi_amplitude)
    return T.lemniscate(args.size, args.period, psi_rad=args.psi)


def _source(args: argparse.Namespace):
    from . import traj as T

    k = args.kind
    if k in ("circle", "figure-eight", "lemniscate"):
        return T.ramped(_periodic(args), args.ramp)
    if k == "line":
        return T.line(args.start, args.to, args.duration)
    if k == "polygon":
        return T.strafing_polygon(args.sides, args.radius, args.edge_time, psi_rad=args.psi)
    if k == "rotate":
        return T.rotation(math.radians(args.angle_deg), args.duration)
    if k == "waypoints":
        if not args.csv:
            raise ValueError("traj make waypoints needs --csv FILE")
        return T.from_waypoints(T.read_waypoints(args.csv), mode=args.mode, name=Path(args.csv).name)
    if k == "expr":
        if args.x is None or args.y is None or args.psi_expr is None:
            raise ValueError("traj make expr needs --x, --y and --psi-expr")
        return T.from_expressions(args.x, args.y, args.psi_expr, args.duration)
    raise ValueError(f"unknown trajectory kind {k!r}")


def _report(rep, out) -> None:
    for line in rep.lines():
        print("  " + line, file=out)


def _finish(seg, robot, args, profile: str | None, out_path: str, verb: str) -> int:
    from . import traj as T

    if args.fix:
        res = T.fit(seg, robot, _limits(args))
        _report(res.before, sys.stdout)
        T.write(out_path, T.TrajectoryFile(res.segmented, profile, res.k))
        if res.k > 1.0:
            print(f"{res.before.sentence()}; wrote the trajectory slowed down by "
                  f"{res.k:.4f} to {out_path}")
        else:
            print(f"{res.before.sentence()}; wrote {out_path}")
        return 0
    rep = T.check(seg.trajectory(), robot, _limits(args))
    _report(rep, sys.stdout)
    if verb == "make":
        T.write(out_path, T.TrajectoryFile(seg, profile))
        print(f"wrote {seg.count} segments, {seg.duration_s:.3f} s, to {out_path}")
    if not rep.feasible:
        print(f"mecanum traj {verb}: {rep.sentence()}" + ("" if math.isinf(rep.k_required)
              else "; --fix writes the time-scaled trajectory"), file=sys.stderr)
        return 1
    print(rep.sentence())
    return 0


def cmd_make(args: argparse.Namespace) -> int:
    from . import traj as T

    robot = _robot(args.profile)
    src = _source(args)
    seg = T.cut(src, knot_spacing_s=args.knot_spacing)
    print(f"{src.name}: {seg.count} segments, largest reconstruction error "
          f"{seg.max_error[0, :2].max() * 1e6:.2f} um, {seg.max_error[0, 2] * 1e6:.2f} urad")
    return _finish(seg, robot, args, args.profile, args.out, "make")


def cmd_check(args: argparse.Namespace) -> int:
    from . import traj as T

    tf = T.read(args.file)
    robot = _robot(args.profile or tf.profile)
    out = args.out or str(Path(args.file).with_name(Path(args.file).stem + "-scaled.json"))
    return _finish(tf.segmented, robot, args, args.profile or tf.profile, out, "check")


def cmd_preview(args: argparse.Namespace) -> int:
    from . import traj as T
    from .traj.preview import preview_png

    tf = T.read(args.file)
    robot = _robot(args.profile or tf.profile)
    rep = T.check(tf.segmented.trajectory(), robot, _limits(args))
    preview_png(rep, args.out, title=f"{tf.segmented.name} ({robot.name})")
    print(f"wrote {args.out}: {rep.sentence()}")
    return 0


def _add_limit_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("limits (defaults: docs/trajectories.md)")
    g.add_argument("--wheel-rate-limit", type=float, metavar="RAD_S",
                   help="largest wheel rate (default: no-load speed at the supply limit)")
    g.add_argument("--voltage-limit", type=float, metavar="V",
                   help="largest motor voltage (default: the profile's supply limit)")
    g.add_argument("--accel-limit", type=float, metavar="M_S2",
                   help="largest linear acceleration (default: the record range, 100)")
    g.add_argument("--alpha-limit", type=float, metavar="RAD_S2",
                   help="largest angular acceleration (default: the record range, 1000)")
    g.add_argument("--trailer", type=float, metavar="ROD_M",
                   help="check a trailer with this rod length (conventional axle, fixed joint)")
    g.add_argument("--hitch-limit-deg", type=float, default=60.0,
                   help="largest trailer hitch angle (default 60)")


def add_traj_commands(subparsers) -> argparse.ArgumentParser:
    """Add ``traj`` with ``make``, ``check`` and ``preview`` to the top-level sub-parsers."""
    traj = subparsers.add_parser("traj", help="make, check and preview trajectories")
    sub = traj.add_subparsers(dest="traj_command", metavar="TRAJ_COMMAND")
    sub.required = True

    mk = sub.add_parser("make", help="make a trajectory file from a generator, CSV or expressions")
    mk.add_argument("kind", choices=KINDS, metavar="KIND", help="one of " + ", ".join(KINDS))
    mk.add_argument("--profile", required=True, help="robot profile name or path")
    mk.add_argument("--out", required=True, help="trajectory file to write (JSON)")
    mk.add_argument("--fix", action="store_true", help="time-scale it if it is infeasible")
    mk.add_argument("--knot-spacing", type=float, default=0.5, metavar="S",
                    help="initial spacing of the segment knots before refinement (default 0.5)")
    mk.add_argument("--duration", type=float, default=10.0, help="line, rotate, expr: duration [s]")
    mk.add_argument("--start", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "PSI"),
                    help="line: start pose [m m rad]")
    mk.add_argument("--to", type=float, nargs=3, default=(1.0, 0.0, 0.0), metavar=("X", "Y", "PSI"),
                    help="line: end pose [m m rad]")
    mk.add_argument("--radius", type=float, default=1.0, help="circle, polygon: radius [m]")
    mk.add_argument("--period", type=float, default=20.0, help="circle, figure-eight, lemniscate: period [s]")
    mk.add_argument("--ramp", type=float, default=2.0, metavar="S",
                    help="circle, figure-eight, lemniscate: start from and stop at rest over S "
                         "seconds each (0: start and end at cruise speed; default 2)")
    mk.add_argument("--width", type=float, default=2.0, help="figure-eight: width [m]")
    mk.add_argument("--height", type=float, default=1.0, help="figure-eight: height [m]")
    mk.add_argument("--size", type=float, default=1.0, help="lemniscate: half-width a [m]")
    mk.add_argument("--heading-mode", default="tangent", choices=("tangent", "free", "sinusoid"),
                    help="circle: tangent|free; figure-eight: tangent|sinusoid")
    mk.add_argument("--psi", type=float, default=0.0, help="heading or heading offset [rad]")
    mk.add_argument("--psi-rate", type=float, default=0.0, help="circle, free heading: turn rate [rad/s]")
    mk.add_argument("--psi-amplitude", type=float, default=0.0, help="figure-eight sinusoid heading amplitude [rad]")
    mk.add_argument("--sides", type=int, default=4, help="polygon: number of sides")
    mk.add_argument("--edge-time", type=float, default=4.0, help="polygon: time per edge [s]")
    mk.add_argument("--angle-deg", type=float, default=360.0, help="rotate: angle [deg]")
    mk.add_argument("--csv", help="waypoints: CSV file with columns t_s, x_m, y_m, psi_rad")
    mk.add_argument("--mode", default="stop", choices=("stop", "spline"),
                    help="waypoints: stop at each (minimum jerk) or pass through (C2 spline)")
    mk.add_argument("--x", help="expr: x(t) [m]")
    mk.add_argument("--y", help="expr: y(t) [m]")
    mk.add_argument("--psi-expr", help="expr: psi(t) [rad]")
    _add_limit_options(mk)
    mk.set_defaults(func=cmd_make)

    ck = sub.add_parser("check", help="check a trajectory file against a robot's limits")
    ck.add_argument("file")
    ck.add_argument("--profile", help="robot profile (default: the one the file names)")
    ck.add_argument("--fix", action="store_true", help="write the time-scaled trajectory")
    ck.add_argument("--out", help="with --fix: where to write (default: FILE-scaled.json)")
    _add_limit_options(ck)
    ck.set_defaults(func=cmd_check)

    pv = sub.add_parser("preview", help="draw a trajectory file as a PNG")
    pv.add_argument("file")
    pv.add_argument("--out", required=True, help="PNG file to write")
    pv.add_argument("--profile", help="robot profile (default: the one the file names)")
    _add_limit_options(pv)
    pv.set_defaults(func=cmd_preview)
    return traj


def run(argv) -> int:
    """``mecanum traj ARGS`` in-process, as mecanum.cli.run does (for tests and scripts)."""
    parser = argparse.ArgumentParser(prog="mecanum")
    sub = parser.add_subparsers(dest="command")
    add_traj_commands(sub)
    args = parser.parse_args(["traj", *argv])
    try:
        return int(args.func(args))
    except (ValueError, FileNotFoundError) as exc:
        print(f"mecanum traj: {exc}", file=sys.stderr)
        return 2
