"""Helpers of the protocol tests (a module of its own name, so that it never clashes with
another folder's conftest): paths, the C echo program runner and value generators."""

from __future__ import annotations

import os
import random
import subprocess
from pathlib import Path

import pytest

from mecanum.link import definitions, limits
from mecanum.link.mavlink import FIELD_RANGES, message_fields
from mecanum.link.robot_program import RobotProgram, RobotProgramError

ROOT = Path(__file__).resolve().parents[2]


def echo_path() -> Path:
    env = os.environ.get("MECANUM_PROTO_ECHO")
    return Path(env) if env else ROOT / "build" / "transport" / "gcc" / "mec_proto_echo"


def make_echo():
    """Runs the C echo program on a list of command lines and returns its answer lines."""
    path = echo_path()
    if not path.is_file():
        pytest.fail(f"{path} is missing: build it with `make proto-echo`")

    def run(lines: list[str]) -> list[str]:
        proc = subprocess.run([str(path)], input="".join(l + "\n" for l in lines), text=True,
                              capture_output=True, timeout=60, check=False)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout.splitlines()

    return run


def field_range(msg: str, field: str, ftype: str) -> tuple[int, int]:
    lo, hi = FIELD_RANGES[ftype]
    lim = limits.signal_range(msg, field)
    if lim is not None:
        lo, hi = max(lo, lim[0]), min(hi, lim[1])
    return lo, hi


def value_sets(msg: str, n_random: int = 6, seed: int = 1) -> list[dict[str, int]]:
    """Field values for a dialect message: all at their minimum, all at their maximum, all
    zero where allowed, and random ones; enum fields take values of their enum."""
    rng = random.Random(f"{seed}:{msg}")
    enums = definitions.dialect_enums()
    fields = message_fields(msg)

    def pick(kind: str, name: str, ftype: str, enum: str | None) -> int:
        lo, hi = field_range(msg, name, ftype)
        if enum and enum != "MEC_FAULT":
            vals = sorted(v for v, _ in enums[enum].values())
            vals = [v for v in vals if lo <= v <= hi]
            return {"min": vals[0], "max": vals[-1]}.get(kind, rng.choice(vals))
        if kind == "min":
            return lo
        if kind == "max":
            return hi
        if kind == "zero":
            return min(max(0, lo), hi)
        return rng.randint(lo, hi)

    kinds = ["min", "max", "zero"] + ["random"] * n_random
    return [{f: pick(k, f, t, e) for f, t, e in fields} for k in kinds]


class Robot(RobotProgram):
    """The robot program (mecanum.link.robot_program) as the tests use it: a missing program or
    one that ends mid-answer fails the test, an empty answer line is an error, and close
    asserts that the program ended with status 0. ``args``: the program's arguments (a
    signing key in hex)."""

    def __init__(self, *args: str) -> None:
        try:
            super().__init__(args=args)
        except RobotProgramError as exc:
            pytest.fail(str(exc))

    def send(self, line: str) -> list[str]:
        try:
            out = super().send(line)
        except RobotProgramError as exc:
            pytest.fail(str(exc))
        assert all(out), f"robot program answered {line[:40]!r} with an empty line"
        return out

    def close(self) -> int:
        status = super().close()
        assert status == 0
        return status
