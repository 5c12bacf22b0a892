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


def _cmd_firmware_flash(args: argparse.Namespace) -> int:
    from .image import FlashError, flash

    try:
        cmd = flash(args.image, args.tool)
    except FlashError as exc:
        raise CliError(str(exc)) from exc
    print("ran: " + " ".join(cmd))
    return 0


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

    fw = sub.add_parser("firmware", help="read a firmware image's header, or flash the robot")
    fw_sub = fw.add_subparsers(dest="firmware_command", metavar="ACTION")
    fw_sub.required = True
    info = fw_sub.add_parser("info", help="print and check the header of an ELF, HEX or BIN image")
    info.add_argument("image")
    info.set_defaults(func=_cmd_firmware_info)
    fl = fw_sub.add_parser(
        "flash", help="program the robot's controller (checks the image and the probe first)"
    )
    fl.add_argument("image", help="the robot image (.elf or .hex)")
    from .image import TOOLS  # stdlib only: cheap to import when the parser is built

    fl.add_argument("--tool", choices=TOOLS, help="flashing tool (default: the first installed)")
    fl.set_defaults(func=_cmd_firmware_flash)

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
