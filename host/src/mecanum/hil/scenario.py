"""Scenario steps, the same on every target and transport, and what a run measured.

The client ``c`` is the target's (mecanum.hil.target, Target.connect): mecanum.sitl.MavClient
on MAVLink, mecanum.link.canclient.CanClient on CAN, which carry the same messages by the same
names. Everything here reads the robot's own telemetry (mecanum dialect); times are the robot's
(trajectory time of MEC_TRAJ_PROGRESS, wheel telemetry at a known rate), never the host's
clock, so that simulated targets (SITL, QEMU), which may run faster or slower than real time,
give the same figures.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .errors import HilError

__all__ = ["TELEMETRY", "Run", "enum", "set_param", "wait_mode", "arm", "run_trajectory", "collect"]

#: the telemetry of a run that must be the same on every simulated target
TELEMETRY = ("MEC_WHEEL_STATE", "MEC_WHEEL_COUNT", "MEC_SLIP", "MEC_TRAJ_PROGRESS", "MEC_TRACKING_ERROR",
             "MEC_POSE", "MEC_HEADING_VEL")


def enum(prefix: str) -> dict[str, int]:
    """Values of a dialect enum by entry name (``mecanum.link.mavlink.dialect_enum``)."""
    from mecanum.link.mavlink import dialect_enum

    return dialect_enum(prefix)


def set_param(c, name: str, value: int, timeout_s: float = 5.0) -> float:
    """Sets parameter ``name`` and returns the value the robot answers with (the unchanged one
    when it refused; TimeoutError if none): on MAVLink the standard PARAM_SET / PARAM_VALUE by
    name (MavClient), on CAN MEC_PARAM_SET / MEC_PARAM_VALUE by the name's index
    (mecanum.link.canclient.CanClient)."""
    return c.param_set_answer(name, value, timeout_s)


def wait_mode(c, mode: int, timeout_s: float) -> bool:
    """Whether a MEC_STATUS reporting ``mode`` arrives on client ``c`` within timeout_s seconds
    (reads and drops the other MEC_STATUS messages meanwhile)."""
    from mecanum.sitl.client import recv_matching

    return recv_matching(c, "MEC_STATUS", lambda f: f["mode"] == mode, timeout_s) is not None


def arm(c) -> None:
    ack = c.command(enum("MEC_CMD")["MEC_CMD_ARM"], 0, timeout_s=5.0)
    if ack["error"] != 0:
        raise HilError(f"the robot refused ARM (error {ack['error']}, mode {ack['mode']})")


@dataclass
class Run:
    """A trajectory run: every telemetry message (TELEMETRY) from the START acknowledgement to
    the first progress message after the end, in arrival order."""

    traj_id: int
    wheel_hz: int
    messages: list[tuple[str, dict]] = field(default_factory=list)

    def tracking(self) -> np.ndarray:
        """(trajectory time ms, ex mm, ey mm, epsi mrad) of every tracking sample while running
        (each MEC_TRACKING_ERROR follows its MEC_TRAJ_PROGRESS)."""
        out = []
        t_ms = None
        for name, f in self.messages:
            if name == "MEC_TRAJ_PROGRESS":
                t_ms = f["time_ms"] if f["traj_id"] == self.traj_id else None
            elif name == "MEC_TRACKING_ERROR" and t_ms is not None:
                out.append((t_ms, f["ex_mm"], f["ey_mm"], f["epsi_mrad"]))
        return np.array(out, dtype=float).reshape(-1, 4)

    def wheels(self) -> dict[str, np.ndarray]:
        """Per wheel-telemetry sample: counts (N, 4), voltage_mv (N, 4), rate_mrad_s (N, 4),
        running (N,): the sample fell while the trajectory ran."""
        counts, volts, rates, running = [], [], [], []
        cur_c, cur_v, cur_r = {}, {}, {}
        run = False
        for name, f in self.messages:
            if name == "MEC_TRAJ_PROGRESS":
                run = f["traj_id"] == self.traj_id
            elif name == "MEC_WHEEL_STATE":
                cur_v[f["wheel"]] = f["voltage_mv"]
                cur_r[f["wheel"]] = f["rate_mrad_s"]
            elif name == "MEC_WHEEL_COUNT":
                cur_c[f["wheel"]] = f["count"]
                if f["wheel"] == 4:
                    if len(cur_c) == 4 and len(cur_v) == 4:
                        counts.append([cur_c[i] for i in (1, 2, 3, 4)])
                        volts.append([cur_v[i] for i in (1, 2, 3, 4)])
                        rates.append([cur_r[i] for i in (1, 2, 3, 4)])
                        running.append(run)
                    cur_c, cur_v, cur_r = {}, {}, {}
        return {"counts": np.array(counts, dtype=np.int64).reshape(-1, 4),
                "voltage_mv": np.array(volts, dtype=np.int64).reshape(-1, 4),
                "rate_mrad_s": np.array(rates, dtype=np.int64).reshape(-1, 4),
                "running": np.array(running, dtype=bool)}


def collect(c, run: Run, timeout_s: float) -> None:
    """Appends telemetry to run until the trajectory has ended (a progress message without it
    after one with it); TimeoutError after timeout_s of wall time."""
    deadline = time.monotonic() + timeout_s
    seen = False
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError(f"the trajectory {run.traj_id} did not end within {timeout_s} s of wall time")
        r = c.recv(list(TELEMETRY), min(left, 2.0))
        if r is None:
            continue
        run.messages.append(r)
        name, f = r
        if name == "MEC_TRAJ_PROGRESS":
            if f["traj_id"] == run.traj_id:
                seen = True
            elif seen:
                return


def run_trajectory(c, traj_id: int, recs: list[dict[str, int]], *, wheel_hz: int = 1000, traj_hz: int = 1000,
                   pose_hz: int = 0, timeout_s: float = 120.0) -> Run:
    """Sets the telemetry rates, arms, uploads recs (host upload session), starts the trajectory
    and collects its telemetry (collect). The robot must be at rest, disarmed or idle."""
    from mecanum.sitl import upload

    for name, hz in (("TLM_POSE_HZ", pose_hz), ("TLM_WHEEL_HZ", wheel_hz), ("TLM_TRAJ_HZ", traj_hz)):
        got = set_param(c, name, hz)
        if got != hz:
            raise HilError(f"the robot answered {name} = {got}, not {hz}")
    arm(c)
    out = upload(c, traj_id, recs)
    if not out.accepted:
        raise HilError(f"the robot rejected trajectory {traj_id}")
    ack = c.command(enum("MEC_CMD")["MEC_CMD_START"], traj_id, timeout_s=5.0)
    if ack["error"] != 0:
        raise HilError(f"the robot refused START {traj_id} (error {ack['error']}, mode {ack['mode']})")
    run = Run(traj_id, wheel_hz)
    collect(c, run, timeout_s)
    return run
