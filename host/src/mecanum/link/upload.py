"""The host's side of the trajectory upload session, independent of the transport.

``HostUpload`` is a state machine: it says which messages to send (as (name, fields) pairs of
the dialect; the CAN adapter turns MEC_TRAJ_SEGMENT into its six frames) and is fed the
robot's MEC_TRAJ_ACK / MEC_TRAJ_RESULT and timeouts. It sends records in a window of
``window`` records beyond the robot's acknowledged base without waiting, retransmits only what
a selective ACK shows lost (a record sent before one the robot has acknowledged, which on an
ordered link means it was lost) or what an unchanged ACK or a timeout leaves missing, and
re-solicits the robot's state (BEGIN before the
first ACK, END after it) on a timeout. docs/protocol.md describes the exchange.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from . import definitions, records
from .errors import EncodeError, LinkError

__all__ = ["HostUpload", "UploadOutcome", "UploadError"]

Msg = tuple[str, dict[str, Any]]
ACK_BITS = 32


class UploadError(LinkError):
    """The robot rejected the upload, or it timed out; ``code`` is the MEC_ERROR magnitude."""


@dataclass(frozen=True)
class UploadOutcome:
    accepted: bool
    error: int          # MEC_ERROR magnitude, 0 when accepted
    detail: int         # first refused record, 65535 if none
    sentence: str       # what to tell a person
    records_sent: int   # record transmissions, retransmissions included
    ends_sent: int


class HostUpload:
    def __init__(self, traj_id: int, recs: Sequence[Mapping[str, Any]], *, window: int = 64,
                 target_system: int = 1, target_component: int = 1, max_retries: int = 20,
                 crc_restarts: int = 2) -> None:
        if isinstance(traj_id, bool) or not isinstance(traj_id, int) or not 1 <= traj_id <= 0xFFFF:
            raise EncodeError(f"traj_id must be an int in [1, 65535], got {traj_id!r}")
        if not 2 <= len(recs) <= 0xFFFF:
            raise EncodeError(f"an upload has 2 .. 65535 records (start + segments), got {len(recs)}")
        if recs[0].get("duration_us") != 0:
            raise EncodeError("record 0 is the start state and must have duration_us == 0")
        if isinstance(window, bool) or not isinstance(window, int) or not 1 <= window <= 4096:
            raise EncodeError(f"window must be an int in [1, 4096], got {window!r}")
        self.traj_id = traj_id
        self.records = [dict(r) for r in recs]
        self.crc32 = records.trajectory_crc32(self.records)  # also validates every record
        self.window = window
        self._target = {"target_system": target_system, "target_component": target_component}
        self._n = len(self.records)
        self._crc_restarts = crc_restarts
        self._max_retries = max_retries
        self.records_sent = 0
        self.ends_sent = 0
        self.restarts = 0
        self.outcome: UploadOutcome | None = None
        self._reset()

    def _reset(self) -> None:
        self._acked = [False] * self._n
        self._sent_at = [-1] * self._n      # transmission counter at the last send of each record
        self._last_ack: tuple[int, int] | None = None
        self._base = 0
        self._next_new = 0
        self._started = False
        self._retries_left = self._max_retries

    # ---- messages ---------------------------------------------------------------------------
    def _begin(self) -> Msg:
        return ("MEC_TRAJ_BEGIN", dict(self._target, traj_id=self.traj_id,
                                       segment_count=self._n - 1, crc32=self.crc32))

    def _record(self, seq: int) -> Msg:
        self.records_sent += 1
        self._sent_at[seq] = self.records_sent
        return ("MEC_TRAJ_SEGMENT", dict(self._target, traj_id=self.traj_id, seq=seq,
                                         **self.records[seq]))

    def _end(self) -> Msg:
        self.ends_sent += 1
        return ("MEC_TRAJ_END", dict(self._target, traj_id=self.traj_id))

    def abort(self) -> Msg:
        return ("MEC_TRAJ_ABORT", dict(self._target, traj_id=self.traj_id))

    @property
    def done(self) -> bool:
        return self.outcome is not None

    # ---- events -----------------------------------------------------------------------------
    def start(self) -> list[Msg]:
        return [self._begin()]

    def _fill_window(self) -> list[Msg]:
        out = []
        while self._next_new < self._n and self._next_new < self._base + self.window:
            out.append(self._record(self._next_new))
            self._next_new += 1
            if self._next_new == self._n:
                out.append(self._end())
        return out

    def on_message(self, name: str, fields: Mapping[str, Any]) -> list[Msg]:
        """Feeds one decoded message from the robot; returns what to send next."""
        if self.done or fields.get("traj_id") != self.traj_id:
            return []
        if name == "MEC_TRAJ_ACK":
            return self._on_ack(int(fields["base_seq"]), int(fields["received_mask"]))
        if name == "MEC_TRAJ_RESULT":
            accepted, error = int(fields["result"]) == 1, int(fields["error"])
            if not accepted and error == 702 and self.restarts < self._crc_restarts:
                # The robot's copy differs from ours (a record or the BEGIN damaged on the way in
                # a way the link did not detect): everything is discarded there, so start over.
                self.restarts += 1
                self._reset()
                return self.start()
            self._finish(accepted, error, int(fields["detail"]))
        return []

    def _on_ack(self, base: int, mask: int) -> list[Msg]:
        self._started = True
        base = min(base, self._n)
        progress = base > self._base
        for s in range(self._base, base):
            self._acked[s] = True
        for i in range(ACK_BITS):
            if mask >> i & 1 and base + 1 + i < self._n and not self._acked[base + 1 + i]:
                self._acked[base + 1 + i] = True
                progress = True
        if progress:
            self._retries_left = self._max_retries
        self._base = max(self._base, base)
        repeated = self._last_ack == (base, mask)
        self._last_ack = (base, mask)
        # Judge by this ACK alone: an earlier, damaged ACK must not hide a missing record.
        hi = min(self._n, base + 1 + ACK_BITS, self._next_new)
        has = [s for s in range(base + 1, hi) if mask >> (s - base - 1) & 1]
        if base > 0:
            has.append(base - 1)
        newest = max((self._sent_at[s] for s in has), default=-1)
        missing = [s for s in range(base, hi) if s not in has]
        # Sent before something the robot has: lost on an ordered link. An unchanged ACK
        # answers an END (or a BEGIN): what it lacks is lost too.
        lost = missing if repeated else [s for s in missing if self._sent_at[s] < newest]
        out = [self._record(s) for s in lost]
        out += self._fill_window()
        if lost and self._next_new == self._n and not any(m[0] == "MEC_TRAJ_END" for m in out):
            out.append(self._end())
        return out

    def on_timeout(self) -> list[Msg]:
        """No reply for the reply timeout: ask again (BEGIN before the first ACK, else END)."""
        if self.done:
            return []
        self._retries_left -= 1
        if self._retries_left < 0:
            self._finish(False, 703, 0xFFFF,
                         f"no progress after {self._max_retries} timeouts: the robot does not answer "
                         "(link down, wrong target or node id, or a signing key mismatch)")
            return [self.abort()]
        if not self._started:
            return [self._begin()]
        hi = min(self._n, self._base + 1 + ACK_BITS)
        out = [self._record(s) for s in range(self._base, min(hi, self._next_new)) if not self._acked[s]]
        out += self._fill_window()
        if not any(m[0] == "MEC_TRAJ_END" for m in out):
            out.append(self._end())  # also a poll: the robot answers with an ACK of its state
        return out

    def _finish(self, accepted: bool, error: int, detail: int, sentence: str | None = None) -> None:
        if sentence is None:
            sentence = "accepted" if accepted else definitions.describe_error(error)
        self.outcome = UploadOutcome(accepted, error, detail, sentence, self.records_sent, self.ends_sent)

    def raise_for_outcome(self) -> UploadOutcome:
        if self.outcome is None:
            raise UploadError("upload not finished")
        if not self.outcome.accepted:
            raise UploadError(f"trajectory {self.traj_id} rejected: {self.outcome.sentence}"
                              + ("" if self.outcome.detail == 0xFFFF else f" (record {self.outcome.detail})"),
                              code=self.outcome.error)
        return self.outcome
