"""Helpers of the fault tests: the dialect's enums, parameters and waiting on telemetry."""

from __future__ import annotations

import time

from mecanum.hil.scenario import enum
from mecanum.model.reference import line
from mecanum.sitl import MavClient, trajectory_records
from mecanum.sitl.client import recv_matching

MODE = enum("MEC_MODE")
CMD = enum("MEC_CMD")
FAULT = enum("MEC_FAULT")
KIND = enum("MEC_EVENT_KIND")
ERR = enum("MEC_ERROR")


def read_param(c: MavClient, name: str, timeout_s: float = 2.0) -> float:
    return c.param_read(name, timeout_s)


def set_param(c: MavClient, name: str, value: int, timeout_s: float = 2.0) -> float:
    return c.param_set_answer(name, value, timeout_s)


def status(c: MavClient, timeout_s: float = 2.0) -> dict:
    r = c.recv("MEC_STATUS", timeout_s)
    if r is None:
        raise TimeoutError("no MEC_STATUS")
    return r[1]


def wait_mode(c: MavClient, mode: int, timeout_s: float) -> dict | None:
    """The first MEC_STATUS reporting ``mode`` within timeout_s seconds, or None."""
    r = recv_matching(c, "MEC_STATUS", lambda f: f["mode"] == mode, timeout_s)
    return None if r is None else r[1]


def collect(c: MavClient, types: list[str], seconds: float, until=None) -> list[tuple[str, dict]]:
    """Every message of the given types for `seconds` (or until until(name, fields) is true)."""
    out = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        r = c.recv(types, deadline - time.monotonic())
        if r is None:
            continue
        out.append(r)
        if until is not None and until(*r):
            break
    return out


def run_records(duration_s: float = 3.0) -> list[dict[str, int]]:
    """A rest-to-rest move of (0.6 m, 0.2 m, 0.5 rad) from the origin in duration_s, as upload
    records (0.1 s segments)."""
    return trajectory_records(line((0.0, 0.0, 0.0), (0.6, 0.2, 0.5), duration_s), 0.1)
