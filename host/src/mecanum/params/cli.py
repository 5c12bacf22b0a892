"""``mecanum params list|get|set|save|load|diff``: the robot's parameters from the command line.

Each handler returns the exit code: 0 done (diff: equal), 1 (diff only) different; failures
raise ParamsError, which mecanum.cli prints as one sentence with exit code 2.
"""

from __future__ import annotations

import argparse

from .client import ParamClient
from .errors import ParamsError

__all__ = ["add_params_commands"]


def _client(args: argparse.Namespace) -> ParamClient:
    key = None
    if args.signing_key_file is not None:
        from ..sitl.client import read_key_file

        try:
            key = read_key_file(args.signing_key_file)
        except ValueError as exc:
            raise ParamsError(str(exc)) from None
    return ParamClient(args.connect, timeout_s=args.timeout, secret_key=key)


def _fmt_range(spec) -> str:
    return "" if spec is None else f"[{spec.min}, {spec.max}]"


def cmd_list(args: argparse.Namespace) -> int:
    from .table import param_specs

    with _client(args) as c:
        values = c.list()
    try:
        specs = param_specs()
    except ParamsError:
        specs = {}
    w = max(len(n) for n in values) if values else 4
    for name, v in values.items():
        s = specs.get(name)
        print(f"{name:<{w}}  {v:>11}  {'' if s is None else s.unit:<10}  {_fmt_range(s)}".rstrip())
    print(f"{len(values)} parameters")
    return 0


def cmd_get(args: argparse.Namespace) -> int:
    with _client(args) as c:
        print(c.get(args.name))
    return 0


def _int_arg(text: str) -> int:
    try:
        return int(text, 0)
    except ValueError:
        raise ParamsError(f"VALUE must be an integer in the unit the parameter's name carries, "
                          f"got {text!r}") from None


def cmd_set(args: argparse.Namespace) -> int:
    value = _int_arg(args.value)
    with _client(args) as c:
        old = c.get(args.name)
        new = c.set(args.name, value)
    print(f"{args.name} = {new} (was {old})")
    return 0


def cmd_save(args: argparse.Namespace) -> int:
    from .files import save

    with _client(args) as c:
        values = save(c, args.file)
    print(f"wrote {len(values)} parameters to {args.file}")
    return 0


def cmd_load(args: argparse.Namespace) -> int:
    from .files import load, read_file

    read_file(args.file)  # a file that does not parse fails before any connection
    with _client(args) as c:
        res = load(c, args.file)
    for name, (old, new) in res.changed.items():
        print(f"{name} = {new} (was {old})")
    print(f"set {len(res.changed)} parameters, {res.unchanged} already equal")
    return 0


def cmd_diff(args: argparse.Namespace) -> int:
    from .files import diff, read_file

    entries = read_file(args.file)
    with _client(args) as c:
        robot = c.list()
    d = diff(entries, robot)
    for x in d:
        print(x.line())
    print(f"{len(d)} difference{'' if len(d) == 1 else 's'} between {args.file} and the robot")
    return 1 if d else 0


def add_params_commands(subparsers) -> argparse.ArgumentParser:
    """Adds ``params`` and its actions to the top-level sub-parsers of mecanum.cli."""
    p = subparsers.add_parser("params", help="list, get, set, save, load and diff the robot's parameters")
    sub = p.add_subparsers(dest="params_command", metavar="ACTION")
    sub.required = True

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("--connect", required=True, metavar="ADDRESS",
                       help="pymavlink address of the robot, e.g. tcp:127.0.0.1:5760")
        q.add_argument("--timeout", type=float, default=1.0, metavar="S",
                       help="seconds to wait for each answer (default 1)")
        q.add_argument("--signing-key-file", metavar="FILE",
                       help="MAVLink 2 signing key of a keyed robot: a file of 64 hex digits")

    name = ("name", "NAME", "parameter name, e.g. WDG_TIMEOUT_MS")
    saved = ("file", "FILE", "YAML file (as save writes it)")
    # (action, help, positional arguments as (dest, metavar, help), handler); the positionals
    # come before the connection options in each usage line.
    actions = (
        ("list", "every parameter: name, value, unit, range", (), cmd_list),
        ("get", "print one parameter's value", (name,), cmd_get),
        ("set", "set one parameter, read it back",
         (name, ("value", "VALUE", "integer in the unit the name carries")), cmd_set),
        ("save", "write every parameter to a YAML file", (("file", "FILE", "YAML file to write"),), cmd_save),
        ("load", "set the parameters of a YAML file that differ (all checked first)", (saved,), cmd_load),
        ("diff", "differences between a YAML file and the robot (exit 1 if any)", (saved,), cmd_diff),
    )
    for action, action_help, positionals, handler in actions:
        q = sub.add_parser(action, help=action_help)
        for dest, metavar, arg_help in positionals:
            q.add_argument(dest, metavar=metavar, help=arg_help)
        common(q)
        q.set_defaults(func=handler)
    return p
