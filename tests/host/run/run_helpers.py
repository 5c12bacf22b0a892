"""Helpers of the run tests (a uniquely named module: the test folders are not packages)."""

from __future__ import annotations

import argparse

import pytest

from mecanum.link.mavlink import dialect
from mecanum.sitl import binary_path


def needs_sitl():
    if not binary_path().is_file():  # make test builds it first (PY_TEST_PREREQS has sitl-bin)
        pytest.skip(f"{binary_path()} not built: run make sitl-bin")


def run_parser() -> argparse.ArgumentParser:
    from mecanum.cli_run import add_run_commands

    parser = argparse.ArgumentParser(prog="mecanum")
    add_run_commands(parser.add_subparsers(dest="command"))
    return parser


def read_tlog(path):
    """(timestamp_s, type, fields) of every message pymavlink's own reader finds in the file."""
    from pymavlink import mavutil

    c = mavutil.mavlink_connection(str(path))
    c.mav = dialect().MAVLink(c)
    c.mav.robust_parsing = True
    c.first_byte = False  # keep the dialect's parser (see mecanum.sitl.client)
    out = []
    while True:
        m = c.recv_match()
        if m is None:
            break
        if m.get_type() == "BAD_DATA":
            out.append((m._timestamp, "BAD_DATA", {}))
            continue
        d = m.to_dict()
        d.pop("mavpackettype")
        out.append((m._timestamp, m.get_type(), d))
    c.close()
    return out
