"""The run directory writer.

A run directory holds, for one run of a trajectory on a robot:

- ``run.tlog``: every MAVLink frame sent and received, in pymavlink's telemetry log format (each
  frame preceded by its host time as a big-endian uint64 in microseconds since the Unix epoch,
  as ``mavutil.mavlogfile`` writes it), so MAVProxy, mavlogdump.py and ``mavutil`` read it;
- ``csv/<MESSAGE>.csv``: the decoded frames of each message type received, one table per type,
  the first columns ``host_time_s`` (since the run opened) and ``traj_time_s`` (the robot's
  trajectory time of the last MEC_TRAJ_PROGRESS, empty before the first), then the message's
  fields as ``name [unit]`` with the units of mecanum.xml;
- ``trajectory.json`` (the trajectory file run), ``params.json`` (the parameters read from the
  robot), ``summary.json`` and ``plots/*.png`` (mecanum.run.report).

Files are flushed to the operating system at least every ``flush_interval_s`` (1 s by default)
and at close, so a killed process loses at most the last interval. ``summary.json`` is
rewritten at every flush with ``"complete": false`` and finally with ``"complete": true``.
"""

from __future__ import annotations

import csv
import json
import math
import os
import struct
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Callable

from ..link import definitions
from .stats import RunStats

__all__ = ["RunWriter", "RunWriterError", "message_units"]


class RunWriterError(ValueError):
    """A run directory cannot be written; the message names the parameter or file."""


_UNITS: dict[str, dict[str, str]] | None = None


def message_units() -> dict[str, dict[str, str]]:
    """Message name -> field name -> unit, as declared in mecanum.xml (fields without a unit
    are absent)."""
    global _UNITS
    if _UNITS is None:
        root = ET.parse(definitions.xml_path()).getroot()
        _UNITS = {m.get("name"): {f.get("name"): f.get("units") for f in m.iter("field") if f.get("units")}
                  for m in root.iter("message")}
    return _UNITS


class RunWriter:
    """Writes one run directory incrementally.

    Args:
        out_dir: the directory (created; files of an earlier run in it are replaced).
        flush_interval_s: longest time between flushes, in (0, 1].
        clock: host time in seconds since the epoch (default time.time), injectable for tests.

    ``frame(raw, direction)`` logs one raw frame; ``message(name, fields)`` adds one decoded
    received message to its table and to the statistics; ``close(...)`` writes the summary and
    closes the files. Not thread-safe.
    """

    def __init__(self, out_dir: str | os.PathLike, flush_interval_s: float = 1.0,
                 clock: Callable[[], float] = time.time) -> None:
        if not (isinstance(flush_interval_s, (int, float)) and 0 < flush_interval_s <= 1.0):
            raise RunWriterError(f"flush_interval_s must be in (0, 1] s, got {flush_interval_s!r}")
        self.out_dir = Path(out_dir)
        try:
            (self.out_dir / "csv").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunWriterError(f"out_dir {self.out_dir} cannot be created: {exc.strerror}") from None
        self.flush_interval_s = float(flush_interval_s)
        self._clock = clock
        self.t0 = clock()
        self._last_flush = self.t0
        self.tlog_path = self.out_dir / "run.tlog"
        self._tlog = open(self.tlog_path, "wb")
        self._tables: dict[str, tuple[Any, Any, list[str]]] = {}
        self.stats = RunStats()
        self.meta: dict[str, Any] = {}
        self.closed = False
        self.frames = 0

    # ---- raw and decoded traffic ----
    def frame(self, raw: bytes) -> None:
        """Logs one raw MAVLink frame (either direction) with the current host time."""
        if not isinstance(raw, (bytes, bytearray)) or not raw:
            raise RunWriterError("raw must be the non-empty bytes of one MAVLink frame")
        t_us = int(self._clock() * 1e6)
        self._tlog.write(struct.pack(">Q", t_us) + bytes(raw))
        self.frames += 1
        self._maybe_flush()

    def message(self, name: str, fields: dict[str, Any]) -> None:
        """Adds one received decoded message: a row of csv/<name>.csv, and the statistics."""
        if not isinstance(name, str) or not name.isidentifier():
            raise RunWriterError(f"name must be a message name, got {name!r}")
        host_t = self._clock() - self.t0
        self.stats.add(name, fields)
        table = self._tables.get(name)
        if table is None:
            units = message_units().get(name, {})
            cols = [k for k in fields if k not in ("mavpackettype",)]
            fh = open(self.out_dir / "csv" / f"{name}.csv", "w", newline="")
            w = csv.writer(fh)
            w.writerow(["host_time_s", "traj_time_s"]
                       + [f"{c} [{units[c]}]" if c in units else c for c in cols])
            table = self._tables[name] = (fh, w, cols)
        fh, w, cols = table
        tt = self.stats.traj_time_s
        w.writerow([f"{host_t:.6f}", "" if tt is None else f"{tt:.3f}"]
                   + [_cell(fields.get(c)) for c in cols])
        self._maybe_flush()

    # ---- side files ----
    def write_json(self, name: str, doc: Any) -> Path:
        """Writes out_dir/name as JSON at once (trajectory, parameters)."""
        path = self.out_dir / name
        path.write_text(json.dumps(doc, indent=1) + "\n")
        return path

    def copy_file(self, src: str | os.PathLike, name: str) -> Path:
        path = self.out_dir / name
        path.write_bytes(Path(src).read_bytes())
        return path

    # ---- flushing and closing ----
    def _maybe_flush(self) -> None:
        if self._clock() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def flush(self, complete: bool = False) -> None:
        """Pushes every open file to the operating system and rewrites summary.json."""
        self._tlog.flush()
        for fh, _, _ in self._tables.values():
            fh.flush()
        self.write_summary(complete)
        self._last_flush = self._clock()

    def summary(self, complete: bool = False) -> dict[str, Any]:
        s = self.stats.summary()
        s.update(self.meta)
        s["complete"] = bool(complete)
        s["frames_logged"] = self.frames
        return s

    def write_summary(self, complete: bool = False) -> Path:
        path = self.out_dir / "summary.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.summary(complete), indent=1, default=_json_default) + "\n")
        os.replace(tmp, path)  # a reader never sees half a summary
        return path

    def close(self) -> Path:
        """Final flush with ``complete: true``; closes every file. Returns summary.json's path.
        A second close does nothing."""
        path = self.out_dir / "summary.json"
        if self.closed:
            return path
        self.flush(complete=True)
        self._tlog.close()
        for fh, _, _ in self._tables.values():
            fh.close()
        self.closed = True
        return path

    def csv_path(self, name: str) -> Path:
        return self.out_dir / "csv" / f"{name}.csv"

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    if isinstance(v, (bytes, bytearray)):
        return bytes(v).hex()
    if isinstance(v, (list, tuple)):
        return " ".join(_cell(x) for x in v)
    return str(v)


def _json_default(o: Any) -> Any:
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON")
