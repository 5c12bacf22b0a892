"""CAN encode/decode of the application messages with cantools on shared/protocol/mecanum.dbc.

Identifiers are 29-bit extended: the DBC defines each message with node id 0, and a frame on
the bus carries ``frame_id | node_id`` with the robot's node id (1 .. 127) in the low seven
bits, so several robots share one bus. Host-to-robot frames carry the addressed robot's id,
robot-to-host frames the sender's.

MEC_TRAJ_SEGMENT travels as six frames (MEC_TRAJ_SEG_HEAD, P1 .. P5), sent back to back; the
head's ``check`` (records.segment_check16) covers the trajectory id, seq and the whole record,
so a record assembled from frames of different records or uploads is detected.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from . import records
from .errors import DecodeError, EncodeError
from .limits import dbc

__all__ = ["NODE_BITS", "NODE_MASK", "CanCodec", "SEGMENT_PARTS"]

NODE_BITS = 7
NODE_MASK = (1 << NODE_BITS) - 1
SEGMENT_PARTS = ("MEC_TRAJ_SEG_HEAD", "MEC_TRAJ_SEG_P1", "MEC_TRAJ_SEG_P2", "MEC_TRAJ_SEG_P3",
                 "MEC_TRAJ_SEG_P4", "MEC_TRAJ_SEG_P5")


class CanCodec:
    """Frames for the robot with node id ``node_id`` (1 .. 127)."""

    def __init__(self, node_id: int) -> None:
        if isinstance(node_id, bool) or not isinstance(node_id, int) or not 1 <= node_id <= NODE_MASK:
            raise EncodeError(f"node_id must be an int in [1, {NODE_MASK}], got {node_id!r}")
        self.node_id = node_id
        self._db = dbc()
        self._by_id = {m.frame_id: m for m in self._db.messages}

    def message_names(self) -> list[str]:
        return [m.name for m in self._db.messages]

    def encode(self, name: str, fields: Mapping[str, Any]) -> tuple[int, bytes]:
        """(arbitration id, data) of one frame. EncodeError for an unknown message, a missing
        or unknown field, a non-integer, or a value outside the DBC signal's [min, max]."""
        try:
            msg = self._db.get_message_by_name(name)
        except KeyError:
            raise EncodeError(f"unknown CAN message {name!r} (not in mecanum.dbc)") from None
        names = {s.name for s in msg.signals}
        if set(fields) != names:
            raise EncodeError(f"{name}: missing fields {sorted(names - set(fields))}, "
                              f"unknown fields {sorted(set(fields) - names)}")
        values = {}
        for s in msg.signals:
            v = fields[s.name]
            if isinstance(v, bool) or not hasattr(v, "__index__"):
                raise EncodeError(f"{name}.{s.name} must be an integer, got {v!r}")
            v = int(v.__index__())
            if not s.minimum <= v <= s.maximum:
                raise EncodeError(f"{name}.{s.name} = {v} outside [{int(s.minimum)}, {int(s.maximum)}]")
            values[s.name] = v
        data = msg.encode(values, scaling=False, strict=True)
        return msg.frame_id | self.node_id, bytes(data)

    def decode(self, arbitration_id: int, data: bytes) -> tuple[str, int, dict[str, int]]:
        """(message name, node id, fields). DecodeError for an unknown identifier or a frame of
        the wrong length."""
        base = arbitration_id & ~NODE_MASK
        node = arbitration_id & NODE_MASK
        msg = self._by_id.get(base)
        if msg is None:
            raise DecodeError(f"unknown CAN identifier 0x{arbitration_id:x}")
        if len(data) != msg.length:
            raise DecodeError(f"{msg.name}: {len(data)} data bytes, the DBC defines {msg.length}")
        fields = msg.decode(bytes(data), decode_choices=False, scaling=False)
        return msg.name, node, {k: int(v) for k, v in fields.items()}

    def segment_frames(self, traj_id: int, seq: int, record: Mapping[str, Any]) -> list[tuple[int, bytes]]:
        """The six frames of one upload record."""
        records.record_bytes(record)  # refuses a malformed record before anything is framed
        head = {"seq": seq, "duration_us": record["duration_us"],
                "check": records.segment_check16(traj_id, seq, record)}
        out = [self.encode("MEC_TRAJ_SEG_HEAD", head)]
        for part in SEGMENT_PARTS[1:]:
            msg = self._db.get_message_by_name(part)
            out.append(self.encode(part, {s.name: record[s.name] for s in msg.signals}))
        return out

    def segment_join(self, traj_id: int, frames: list[tuple[int, bytes]]) -> tuple[int, dict[str, int]]:
        """(seq, record) from the six frames of one record, in order. DecodeError when a frame
        is missing, out of order, for another robot, or the check does not match."""
        if len(frames) != len(SEGMENT_PARTS):
            raise DecodeError(f"a record needs {len(SEGMENT_PARTS)} frames, got {len(frames)}")
        rec: dict[str, int] = {}
        seq = check = -1
        for want, (fid, data) in zip(SEGMENT_PARTS, frames):
            name, node, fields = self.decode(fid, data)
            if name != want or node != self.node_id:
                raise DecodeError(f"expected {want} for node {self.node_id}, got {name} for node {node}")
            if name == "MEC_TRAJ_SEG_HEAD":
                seq, check = fields.pop("seq"), fields.pop("check")
            rec.update(fields)
        if records.segment_check16(traj_id, seq, rec) != check:
            raise DecodeError(f"MEC_TRAJ_SEG_HEAD.check mismatch for record {seq} of trajectory {traj_id}")
        return seq, rec
