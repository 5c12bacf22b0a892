"""The `mecanum` command line.

`main()` is a thin wrapper over `run(argv)`, which returns the exit code, so the command line is
testable in-process. Sub-commands import what they need lazily: a missing optional component
fails only when that sub-command is chosen.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from . import __version__


class CliError(Exception):
    """A failure the user can act on; printed as one sentence, exit code 2."""


def _cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    result = run_demo(Path(args.out), profile=args.profile, duration_s=args.duration)
    for line in result.summary_lines():
        print(line)
    return 0


def _cmd_thesis(args: argparse.Namespace) -> int:
    from .thesis import reproduce

    produced = reproduce(Path(args.out))
    for item in produced:
        print(item)
    print(f"{len(produced)} results of thesis chapter 2 written to {args.out}")
    return 0


def _cmd_firmware_info(args: argparse.Namespace) -> int:
    import json

    from .image import read_header

    print(json.dumps(read_header(args.image), indent=1))
    return 0


def _confirm(image: str, address: str, timeout_s: float) -> int:
    """Prints the confirmation sentence; 1 on a mismatch, 2 when nothing answers."""
    from .image import ConfirmError, confirm, confirm_line

    try:
        result = confirm(image, address, timeout_s)
    except ConfirmError as exc:
        if not exc.mismatch:
            raise CliError(str(exc)) from exc
        print(f"mecanum firmware: {exc}", file=sys.stderr)
        return 1
    print(confirm_line(image, address, result))
    return 0


def _cmd_firmware_flash(args: argparse.Namespace) -> int:
    import shlex

    from .image import FlashError, flash

    try:
        res = flash(args.image, args.tool)
    except FlashError as exc:
        raise CliError(str(exc)) from exc
    for cmd in res.commands:
        print("ran: " + shlex.join(cmd))
    print(f"verified: {res.verified}")
    print(f"reset: {res.reset}")
    if args.connect is None:
        print("not confirmed: give --connect ADDRESS to check the identity of the running firmware")
        return 0
    return _confirm(args.image, args.connect, args.timeout)


def _cmd_firmware_confirm(args: argparse.Namespace) -> int:
    return _confirm(args.image, args.connect, args.timeout)


def _cmd_qemu(args: argparse.Namespace) -> int:
    from .qemu import run_foreground

    return run_foreground(args.image, args.tcp, plant=not args.no_plant)


def hil_suite_dir() -> Path:
    """tests/hil of the repository this package is installed from (editable install)."""
    return Path(__file__).resolve().parents[3] / "tests" / "hil"


def _cmd_hil(args: argparse.Namespace) -> int:
    import shlex
    import subprocess

    from .hil.target import parse_target

    suite = hil_suite_dir()
    if not (suite / "conftest.py").is_file():
        raise CliError(f"no HIL suite at {suite}: mecanum hil runs tests/hil of a repository checkout "
                       "(an installed package does not carry it)")
    parse_target(args.target)  # a malformed spec is refused here, with the forms it takes
    extra = list(args.pytest_args or [])
    if extra and extra[0] == "--":
        extra = extra[1:]
    root = suite.parents[1]
    cmd = [sys.executable, "-m", "pytest", str(suite.relative_to(root)), "--target", args.target, *extra]
    print(f"running (in {root}): {shlex.join(cmd)}", flush=True)
    return subprocess.call(cmd, cwd=root)


def _cmd_profiles(args: argparse.Namespace) -> int:
    from .profiles import available_profiles

    for name in available_profiles():
        print(name)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mecanum",
        description="Host tools for the four-Mecanum-wheel robot controller.",
    )
    parser.add_argument("--version", action="version", version=f"mecanum {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    demo = sub.add_parser(
        "demo",
        help="run a figure-eight on SITL (lockstep) and write its run directory",
    )
    demo.add_argument("--out", default="build/demo", help="output directory (default: build/demo)")
    demo.add_argument("--profile", default="kit-100mm", help="robot profile (default: kit-100mm)")
    demo.add_argument(
        "--duration", type=float, default=20.0, help="trajectory duration in seconds (default: 20)"
    )
    demo.set_defaults(func=_cmd_demo)

    thesis = sub.add_parser("thesis", help="regenerate the results of thesis chapter 2")
    thesis.add_argument("--out", default="build/thesis", help="output directory")
    thesis.set_defaults(func=_cmd_thesis)

    fw = sub.add_parser("firmware", help="read a firmware image's header, flash the robot, confirm what runs")
    fw_sub = fw.add_subparsers(dest="firmware_command", metavar="ACTION")
    fw_sub.required = True
    info = fw_sub.add_parser("info", help="print and check the header of an ELF, HEX or BIN image")
    info.add_argument("image")
    info.set_defaults(func=_cmd_firmware_info)
    fl = fw_sub.add_parser(
        "flash", help="program the robot's controller, verify what was written, reset (and confirm)"
    )
    fl.add_argument("image", help="the robot image (.elf or .hex; a .bin goes to dfu-util)")
    from .image import TOOLS  # stdlib only: cheap to import when the parser is built

    fl.add_argument("--tool", choices=TOOLS, help="flashing tool (default: the first installed)")
    fl.add_argument("--connect", metavar="ADDRESS",
                    help="then confirm: ask the robot at this pymavlink address for its identity")
    fl.add_argument("--timeout", type=float, default=10.0, metavar="S",
                    help="seconds to wait for the restarted robot's identity (default 10)")
    fl.set_defaults(func=_cmd_firmware_flash)
    cf = fw_sub.add_parser(
        "confirm", help="check that the running robot's identity is the image header's"
    )
    cf.add_argument("image", help="the image the robot should run (.elf, .hex or .bin)")
    cf.add_argument("--connect", metavar="ADDRESS", required=True,
                    help="pymavlink address of the robot, e.g. /dev/ttyACM0,921600 or tcp:127.0.0.1:5760")
    cf.add_argument("--timeout", type=float, default=10.0, metavar="S",
                    help="seconds to wait for the identity (default 10)")
    cf.set_defaults(func=_cmd_firmware_confirm)

    qm = sub.add_parser("qemu", help="run the QEMU image in the foreground, MAVLink on TCP (Ctrl-C stops it)")
    qm.add_argument("image", nargs="?", default=None,
                    help="the QEMU image (default: build/stm32f4/qemu/mec_qemu.elf)")
    qm.add_argument("--tcp", type=int, default=5760, metavar="PORT",
                    help="TCP port to listen on (default 5760; 0: a free one)")
    qm.add_argument("--no-plant", action="store_true",
                    help="USART1 straight on TCP, without the host-side plant (encoders stay at 0)")
    qm.set_defaults(func=_cmd_qemu)

    from .hil.target import TARGET_HELP

    hl = sub.add_parser("hil", help="run the HIL suite (tests/hil) on SITL, QEMU or a robot")
    hl.add_argument("--target", default="sitl", metavar="TARGET", help=TARGET_HELP)
    hl.add_argument("pytest_args", nargs=argparse.REMAINDER, metavar="-- PYTEST_ARG ...",
                    help="further pytest arguments after --, e.g. -- -x -k upload")
    hl.set_defaults(func=_cmd_hil)

    profiles = sub.add_parser("profiles", help="list the robot profiles in shared/profiles")
    profiles.set_defaults(func=_cmd_profiles)

    from .cli_run import add_run_commands
    from .cli_traj import add_traj_commands
    from .params.cli import add_params_commands

    add_traj_commands(sub)
    add_run_commands(sub)
    add_params_commands(sub)
    return parser


def run(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (CliError, ValueError, FileNotFoundError) as exc:
        print(f"mecanum {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # commands that stop something on Ctrl-C catch it themselves
        print(f"mecanum {args.command}: interrupted", file=sys.stderr)
        return 130


def main() -> None:
    sys.exit(run())


if __name__ == "__main__":
    main()
