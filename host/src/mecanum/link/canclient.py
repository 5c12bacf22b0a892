"""The robot on a CAN bus behind the interface of ``mecanum.sitl.MavClient``.

``CanClient(node_id=1, **bus_kwargs)`` wraps ``mecanum.link.canbus.CanLink`` (python-can's own
configuration, any interface) so that code written against the MAVLink client (the HIL
scenarios, ``mecanum.sitl.upload``) drives a robot on CAN unchanged where CAN has the same
message:

    send(name, fields)                 the DBC message of that name (MAVLink's names and fields;
                                       the addressing fields are dropped: the node id addresses)
    recv(types, timeout_s)             (name, fields) of the next message of one of types, or None
    command(cmd, traj_id, timeout_s)   MEC_COMMAND -> MEC_COMMAND_ACK fields; TimeoutError if none
    param_set(name, value)             MEC_PARAM_SET by the index of ``name`` (no wait)
    param_set_answer(name, value, t)   the same, then the value the robot answers with
    param_read(name, timeout_s)        MEC_PARAM_GET by index -> the value
    upload(traj_id, recs)              the host's upload session (HostUpload)
    target                             {} (``mecanum.sitl.upload`` reads it: nothing to add)
    close()

Parameters go by index on CAN; names map to indices through the host's one parameter table,
``mecanum.params.param_specs`` (read from the firmware's sources). MAVLink's common-dialect
messages have no CAN counterpart (HEARTBEAT, PARAM_VALUE, PARAM_SET, COMMAND_LONG, ...):
asking ``recv`` for one raises CanClientError naming it, instead of waiting for what never
comes. A robot parameter set while the robot moves is answered unchanged (MEC_ERROR_STATE), as
MAVLink's PARAM_SET answers a refusal with the unchanged value; ``param_set_answer`` returns
that value either way, and ``last_param_error`` keeps the robot's reason.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from .canbus import CanLink, CanLinkError
from .limits import dbc
from .upload import UploadOutcome

__all__ = ["CanClient", "CanClientError", "can_message_names"]


class CanClientError(CanLinkError):
    """A message or parameter the CAN transport does not carry, or a bad argument; the message
    names it."""


def can_message_names() -> frozenset[str]:
    """Every message name a CanClient can receive (the DBC's, and MEC_TRAJ_SEGMENT's parts)."""
    return frozenset(m.name for m in dbc().messages)


class CanClient:
    """A MavClient-shaped client on a python-can bus (module docstring). Opening raises
    CanLinkError (a ValueError) when the bus cannot be opened."""

    def __init__(self, node_id: int = 1, **bus_kwargs: Any) -> None:
        self.link = CanLink(node_id, **bus_kwargs)
        self.node_id = node_id
        self.target: dict[str, int] = {}
        self.last_param_error = 0
        self._names = can_message_names()

    # ---- messages ---------------------------------------------------------------------------
    def send(self, name: str, fields: Mapping[str, Any] | None = None) -> None:
        """One message by name; EncodeError (a ValueError) for a name or field CAN lacks."""
        self.link.send(name, fields)

    def _want(self, types: str | Iterable[str] | None) -> list[str] | None:
        if types is None:
            return None
        want = [types] if isinstance(types, str) else list(types)
        missing = [t for t in want if t not in self._names]
        if missing:
            raise CanClientError(f"types: {', '.join(missing)} has no CAN counterpart (the robot sends "
                                 f"the DBC's messages only: {', '.join(sorted(self._names))})")
        return want

    def recv(self, types: str | Iterable[str] | None = None, timeout_s: float = 1.0) -> tuple[str, dict] | None:
        return self.link.recv(self._want(types), timeout_s)

    def command(self, cmd: int, traj_id: int = 0, timeout_s: float = 2.0) -> dict[str, int]:
        """MEC_COMMAND -> its MEC_COMMAND_ACK's fields; TimeoutError when none comes (as
        MavClient.command)."""
        self.link.send("MEC_COMMAND", {"command": cmd, "traj_id": traj_id})
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            r = self.link.recv("MEC_COMMAND_ACK", left)
            if r is not None and r[1]["command"] == cmd:
                return r[1]
        raise TimeoutError(f"no MEC_COMMAND_ACK for command {cmd} from CAN node {self.node_id} within {timeout_s} s")

    # ---- parameters by name, carried by index -------------------------------------------------
    @staticmethod
    def param_index(name: str) -> int:
        """The index of parameter ``name`` in the robot's table (mecanum.params.param_specs);
        CanClientError naming it when the table has no such parameter."""
        from mecanum.params import param_specs

        specs = param_specs()
        if not isinstance(name, str) or name not in specs:
            raise CanClientError(f"name: {name!r} is not a parameter of the robot's table "
                                 f"(mecanum.params.param_specs: {len(specs)} parameters)")
        return specs[name].index

    def _check_value(self, name: str, value: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not -2**31 <= value < 2**31:
            raise CanClientError(f"value of {name} must be an int32, got {value!r}")
        return value

    def param_set(self, name: str, value: int) -> None:
        """MEC_PARAM_SET of parameter ``name`` (by its index); the answer is not waited for."""
        index = self.param_index(name)
        self.link.send("MEC_PARAM_SET", {"index": index, "value": self._check_value(name, value)})

    def _param_answer(self, name: str, index: int, timeout_s: float) -> int:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            r = self.link.recv("MEC_PARAM_VALUE", left)
            if r is not None and r[1]["index"] == index:
                self.last_param_error = r[1]["error"]
                return r[1]["value"]
        raise TimeoutError(f"no MEC_PARAM_VALUE for {name} (index {index}) within {timeout_s:g} s")

    def param_set_answer(self, name: str, value: int, timeout_s: float = 2.0) -> int:
        """MEC_PARAM_SET, then the value of the robot's MEC_PARAM_VALUE: the new value, or the
        unchanged one when it refused (the reason in ``last_param_error``). TimeoutError when
        none comes."""
        self.param_set(name, value)
        return self._param_answer(name, self.param_index(name), timeout_s)

    def param_read(self, name: str, timeout_s: float = 2.0) -> int:
        """The robot's value of ``name`` (MEC_PARAM_GET by index). TimeoutError when none comes;
        CanClientError when the robot does not know the index."""
        index = self.param_index(name)
        self.link.send("MEC_PARAM_GET", {"index": index})
        value = self._param_answer(name, index, timeout_s)
        if self.last_param_error != 0:
            raise CanClientError(f"the robot refused to read {name} (index {index}): error {self.last_param_error}")
        return value

    # ---- upload and the rest ------------------------------------------------------------------
    def upload(self, traj_id: int, recs: Sequence[Mapping[str, Any]], reply_timeout_s: float = 0.3,
               window: int = 64) -> UploadOutcome:
        """The host's upload session over CAN (CanLink.upload)."""
        return self.link.upload(traj_id, recs, reply_timeout_s, window)

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> CanClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
