"""The trajectory record of the upload session and the checksums over it.

A record is the core's ``mec_traj_segment_t`` (firmware/core/include/mecanum/mec_traj.h): 40
bytes, little-endian, ``duration_us`` (uint32) then nine int32 values of the end state. Record
0 of an upload is the start state with ``duration_us == 0``; records 1 .. N are the segments.
"""

from __future__ import annotations

import binascii
import struct
import zlib
from collections.abc import Iterable, Mapping

from .errors import EncodeError

__all__ = ["RECORD_FIELDS", "RECORD_BYTES", "record_bytes", "record_from_bytes",
           "trajectory_crc32", "segment_check16"]

RECORD_FIELDS = ("duration_us", "x_um", "y_um", "psi_urad", "vx_um_s", "vy_um_s",
                 "omega_urad_s", "ax_um_s2", "ay_um_s2", "alpha_urad_s2")
_STRUCT = struct.Struct("<I9i")
RECORD_BYTES = _STRUCT.size


def _int(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool):
        raise EncodeError(f"record field {name} must be an integer, got {value!r}")
    try:
        v = int(value.__index__())  # type: ignore[attr-defined]
    except (AttributeError, TypeError):
        raise EncodeError(f"record field {name} must be an integer, got {value!r}") from None
    if not lo <= v <= hi:
        raise EncodeError(f"record field {name} = {v} outside [{lo}, {hi}]")
    return v


def record_bytes(record: Mapping[str, object]) -> bytes:
    """The 40-byte wire form of one record (a mapping with the ten RECORD_FIELDS)."""
    missing = [f for f in RECORD_FIELDS if f not in record]
    if missing:
        raise EncodeError(f"record misses field(s) {', '.join(missing)}")
    values = [_int("duration_us", record["duration_us"], 0, 0xFFFFFFFF)]
    values += [_int(f, record[f], -(1 << 31), (1 << 31) - 1) for f in RECORD_FIELDS[1:]]
    return _STRUCT.pack(*values)


def record_from_bytes(data: bytes) -> dict[str, int]:
    if len(data) != RECORD_BYTES:
        raise EncodeError(f"record data must be {RECORD_BYTES} bytes, got {len(data)}")
    return dict(zip(RECORD_FIELDS, _STRUCT.unpack(data)))


def trajectory_crc32(records: Iterable[Mapping[str, object]]) -> int:
    """CRC-32 (IEEE 802.3, zlib's) over the wire forms of records 0 .. N in order."""
    crc = 0
    for r in records:
        crc = zlib.crc32(record_bytes(r), crc)
    return crc


def segment_check16(traj_id: int, seq: int, record: Mapping[str, object]) -> int:
    """CRC-16/CCITT-FALSE over traj_id, seq (uint16 little-endian) and the record: the check
    signal of the CAN frame MEC_TRAJ_SEG_HEAD."""
    head = struct.pack("<HH", _int("traj_id", traj_id, 0, 0xFFFF), _int("seq", seq, 0, 0xFFFF))
    return binascii.crc_hqx(head + record_bytes(record), 0xFFFF)
