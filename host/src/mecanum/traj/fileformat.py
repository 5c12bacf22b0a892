"""The trajectory file: JSON holding the firmware's records, with units.

    {
      "format": "mecanum-trajectory",
      "version": 1,
      "name": "figure-eight 2 x 1 m, period 20 s, tangent heading",
      "profile": "kit-100mm",                      # profile it was made for (or null)
      "fields": ["duration_us", "x_um", ..., "alpha_urad_s2"],   # link.records.RECORD_FIELDS
      "units": {"duration_us": "us", "x_um": "um", ...},
      "duration_s": 20.0,
      "time_scale": 1.0,                           # k applied by time scaling (1 = as made)
      "tolerance": {"position_m": 5e-06, ...},     # reconstruction tolerance it was cut with
      "max_error": {"position_m": ..., ...},       # largest error found against the source
      "start": [0, x_um, ...],                     # record 0: the start state, duration 0
      "segments": [[duration_us, x_um, ...], ...]  # records 1..N: duration and end state
    }

Each record is a list of ten integers in ``fields`` order; they are the values the upload
sends (``mecanum.link.records.record_bytes``). Loading checks every record with that encoder
and the durations against the firmware's range [1 ms, 100 s].
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np

from ..link.errors import EncodeError
from ..link.records import RECORD_FIELDS, record_bytes
from ._text import read_text
from .errors import TrajFileError
from .segments import DURATION_MAX_US, DURATION_MIN_US, SegmentedTrajectory, Tolerance

__all__ = ["FORMAT", "VERSION", "UNITS", "TrajectoryFile", "write", "read", "dumps", "loads"]

FORMAT = "mecanum-trajectory"
VERSION = 1
UNITS = {"duration_us": "us", "x_um": "um", "y_um": "um", "psi_urad": "urad",
         "vx_um_s": "um/s", "vy_um_s": "um/s", "omega_urad_s": "urad/s",
         "ax_um_s2": "um/s^2", "ay_um_s2": "um/s^2", "alpha_urad_s2": "urad/s^2"}
_ERR_KEYS = ("position_m", "heading_rad", "speed_m_s", "rate_rad_s", "accel_m_s2", "alpha_rad_s2")


@dataclasses.dataclass
class TrajectoryFile:
    segmented: SegmentedTrajectory
    profile: str | None = None
    time_scale: float = 1.0


def _err_dict(err: np.ndarray) -> dict[str, float]:
    e = np.asarray(err, dtype=float)
    vals = (max(e[0, 0], e[0, 1]), e[0, 2], max(e[1, 0], e[1, 1]), e[1, 2],
            max(e[2, 0], e[2, 1]), e[2, 2])
    return {k: float(v) for k, v in zip(_ERR_KEYS, vals)}


def dumps(tf: TrajectoryFile) -> str:
    s = tf.segmented
    rec = s.records.tolist()
    doc = {"format": FORMAT, "version": VERSION, "name": s.name, "profile": tf.profile,
           "fields": list(RECORD_FIELDS), "units": UNITS, "duration_s": s.duration_s,
           "time_scale": tf.time_scale, "tolerance": dataclasses.asdict(s.tolerance),
           "max_error": _err_dict(s.max_error), "start": rec[0], "segments": rec[1:]}
    head = json.dumps({k: v for k, v in doc.items() if k != "segments"}, indent=1)
    body = ",\n".join("  " + json.dumps(r) for r in rec[1:])
    return head[:-2] + ',\n "segments": [\n' + body + "\n ]\n}\n"


def write(path: str | os.PathLike, tf: TrajectoryFile) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(dumps(tf))


def loads(text: str, source: str = "trajectory") -> TrajectoryFile:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TrajFileError(f"{source}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise TrajFileError(f"{source}: not a {FORMAT} file (field format)")
    if doc.get("version") != VERSION:
        raise TrajFileError(f"{source}: version {doc.get('version')!r} is not supported "
                            f"(this reader knows version {VERSION})")
    if doc.get("fields") != list(RECORD_FIELDS):
        raise TrajFileError(f"{source}: field list differs from {', '.join(RECORD_FIELDS)}")
    start, segs = doc.get("start"), doc.get("segments")
    if not isinstance(segs, list) or not segs:
        raise TrajFileError(f"{source}: field segments must be a non-empty list")
    rows = [start] + segs
    for i, r in enumerate(rows):
        where = "start" if i == 0 else f"segment {i}"
        if not isinstance(r, list) or len(r) != len(RECORD_FIELDS):
            raise TrajFileError(f"{source}: {where} must be a list of {len(RECORD_FIELDS)} integers")
        try:
            record_bytes(dict(zip(RECORD_FIELDS, r)))
        except EncodeError as exc:
            raise TrajFileError(f"{source}: {where}: {exc}") from None
        if i == 0 and r[0] != 0:
            raise TrajFileError(f"{source}: start must have duration_us 0, got {r[0]}")
        if i > 0 and not DURATION_MIN_US <= r[0] <= DURATION_MAX_US:
            raise TrajFileError(f"{source}: {where}: duration_us = {r[0]} outside "
                                f"[{DURATION_MIN_US}, {DURATION_MAX_US}]")
    tol = doc.get("tolerance") or {}
    try:
        tolerance = Tolerance(**tol)
    except TypeError:
        raise TrajFileError(f"{source}: field tolerance has unknown keys {sorted(tol)}") from None
    err = doc.get("max_error") or {}
    e = np.zeros((3, 3))
    for (o, a), key in zip(((0, 0), (0, 2), (1, 0), (1, 2), (2, 0), (2, 2)), _ERR_KEYS):
        e[o, a] = float(err.get(key, 0.0))
        if a == 0:
            e[o, 1] = e[o, 0]
    seg = SegmentedTrajectory(np.array(rows, dtype=np.int64), e, str(doc.get("name", source)), tolerance)
    ts = doc.get("time_scale", 1.0)
    return TrajectoryFile(seg, doc.get("profile"), float(ts) if isinstance(ts, (int, float)) else 1.0)


def read(path: str | os.PathLike) -> TrajectoryFile:
    return loads(read_text(path, "trajectory file", TrajFileError), str(path))
