"""Running statistics of a run, updated message by message (the summary's figures).

Times are the robot's trajectory time (MEC_TRAJ_PROGRESS.time_ms), so a lockstep run, which is
much faster than real time, integrates over simulated time, not over the host's clock.
"""

from __future__ import annotations

import math
from typing import Any

from ..link.mavlink import dialect_enum

__all__ = ["RunStats", "fault_names"]


def fault_names(flags: int) -> list[str]:
    """Names of the MEC_FAULT bits set in flags, short form ("SATURATION")."""
    return [k[len("MEC_FAULT_"):] for k, v in sorted(dialect_enum("MEC_FAULT").items(), key=lambda kv: kv[1])
            if v and flags & v]


class RunStats:
    """Accumulates tracking error, energy proxy, events and faults from decoded messages."""

    def __init__(self) -> None:
        self._fault = dialect_enum("MEC_FAULT")
        self._kind = dialect_enum("MEC_EVENT_KIND")
        self.traj_time_s: float | None = None
        self.traj_id = 0
        self.voltage_v: dict[int, float] = {}
        self.err_n = 0
        self.err_sumsq_m2 = 0.0
        self.err_max_m = 0.0
        self.err_last_m = 0.0
        self.heading_err_max_rad = 0.0
        self.sum_u2_dt_v2s = 0.0
        self.peak_voltage_v = 0.0
        self.saturation_events = 0
        self.slip_events = 0
        self.fault_events: list[str] = []
        self.fault_flags = 0
        self.fault_flags_seen = 0
        self.mode: int | None = None
        self.counts: dict[str, int] = {}

    def add(self, name: str, f: dict[str, Any]) -> None:
        self.counts[name] = self.counts.get(name, 0) + 1
        if name == "MEC_TRAJ_PROGRESS":
            if f["traj_id"] == 0:
                return
            t = f["time_ms"] / 1000.0
            if self.traj_time_s is not None and t > self.traj_time_s and len(self.voltage_v) == 4:
                # Rectangle rule on the last voltages seen: telemetry samples them, so this is
                # the energy proxy at the telemetry's resolution, not the tick's.
                self.sum_u2_dt_v2s += sum(u * u for u in self.voltage_v.values()) * (t - self.traj_time_s)
            if self.traj_time_s is None or t >= self.traj_time_s:
                self.traj_time_s = t
            self.traj_id = int(f["traj_id"])
        elif name == "MEC_TRACKING_ERROR":
            if self.traj_time_s is None:
                return  # before the run: the error of holding still is not tracking
            e = math.hypot(f["ex_mm"], f["ey_mm"]) / 1000.0
            self.err_n += 1
            self.err_sumsq_m2 += e * e
            self.err_max_m = max(self.err_max_m, e)
            self.err_last_m = e
            self.heading_err_max_rad = max(self.heading_err_max_rad, abs(f["epsi_mrad"]) / 1000.0)
        elif name == "MEC_WHEEL_STATE":
            u = f["voltage_mv"] / 1000.0
            self.voltage_v[int(f["wheel"])] = u
            self.peak_voltage_v = max(self.peak_voltage_v, abs(u))
        elif name == "MEC_EVENT":
            kind, flag = f["kind"], f["flag"]
            if kind in (self._kind["MEC_EVENT_KIND_FAULT_SET"], self._kind["MEC_EVENT_KIND_LIMIT"]):
                if flag == self._fault["MEC_FAULT_SATURATION"]:
                    self.saturation_events += 1
                elif flag == self._fault["MEC_FAULT_SLIP"]:
                    self.slip_events += 1
            if kind == self._kind["MEC_EVENT_KIND_FAULT_SET"]:
                self.fault_events.extend(fault_names(flag))
        elif name == "MEC_STATUS":
            self.fault_flags = int(f["fault_flags"])
            self.fault_flags_seen |= self.fault_flags
            self.mode = int(f["mode"])

    @property
    def err_rms_m(self) -> float:
        return math.sqrt(self.err_sumsq_m2 / self.err_n) if self.err_n else float("nan")

    def summary(self) -> dict[str, Any]:
        return {
            "duration_s": self.traj_time_s if self.traj_time_s is not None else 0.0,
            "tracking_samples": self.err_n,
            "tracking_error_rms_m": self.err_rms_m if self.err_n else None,
            "tracking_error_max_m": self.err_max_m if self.err_n else None,
            "heading_error_max_rad": self.heading_err_max_rad if self.err_n else None,
            "sum_u2_dt_v2s": self.sum_u2_dt_v2s,
            "peak_voltage_v": self.peak_voltage_v,
            "saturation_events": self.saturation_events,
            "slip_events": self.slip_events,
            "fault_events": list(self.fault_events),
            "faults_latched": fault_names(self.fault_flags_seen),
            "messages": dict(sorted(self.counts.items())),
        }
