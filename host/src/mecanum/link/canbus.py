"""The robot over a CAN bus, through any python-can interface, configured the python-can way.

``CanLink(node_id=1, **bus_kwargs)`` opens ``can.Bus(**bus_kwargs)``: whatever python-can takes
(``interface``, ``channel``, ``bitrate`` and the interface's own options), and what is not given
comes from python-can's own configuration (``~/.canrc``, ``CAN_INTERFACE``, ``CAN_CHANNEL``,
``CAN_BITRATE``, ``CAN_CONFIG``; ``can.util.load_config``). No code of ours sits between the bus and
the frames: SITL's slcan adapter (``interface="slcan", channel="socket://127.0.0.1:PORT"``), a
SocketCAN interface or a vendor adapter are used alike.

``parse_can_spec("interface=slcan,channel=socket://127.0.0.1:5770,bitrate=500000")`` turns the
command line's form into those keyword arguments.

Frames are encoded and decoded with ``CanCodec`` (mecanum.dbc, node id in the identifier); the
upload session is ``HostUpload``, the same as on MAVLink.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from .can import CanCodec
from .errors import DecodeError, LinkError
from .upload import HostUpload, UploadOutcome

__all__ = ["CanLink", "CanLinkError", "parse_can_spec"]

# Message fields of the MAVLink form that CAN carries in the identifier's node id instead.
_ADDRESS_FIELDS = ("target_system", "target_component")


class CanLinkError(LinkError):
    """The CAN bus could not be opened, or the robot did not answer."""


def _value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def parse_can_spec(spec: str) -> dict[str, Any]:
    """``"key=value,key=value"`` -> keyword arguments of ``can.Bus`` (integers, floats and
    true/false converted). An empty spec gives ``{}``: python-can's configuration alone.
    ValueError (CanLinkError) naming ``spec`` for an item without ``=`` or a repeated key."""
    if not isinstance(spec, str):
        raise CanLinkError(f"spec must be a string of key=value items, got {spec!r}")
    out: dict[str, Any] = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        key, eq, val = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise CanLinkError(f"spec: {item!r} is not key=value (for instance interface=slcan)")
        if key in out:
            raise CanLinkError(f"spec: {key!r} given twice")
        out[key] = _value(val.strip())
    return out


class CanLink:
    """The robot of node id ``node_id`` on a python-can bus (module docstring)."""

    def __init__(self, node_id: int = 1, **bus_kwargs: Any) -> None:
        import can

        self.codec = CanCodec(node_id)
        self.node_id = node_id
        if bus_kwargs.get("interface") == "slcan":
            # pyserial's socket:// needs no settling time; a real adapter keeps python-can's.
            if str(bus_kwargs.get("channel", "")).startswith("socket://"):
                bus_kwargs.setdefault("sleep_after_open", 0)
        try:
            self.bus = can.Bus(**bus_kwargs)
        except (can.CanError, OSError, ValueError, NotImplementedError) as exc:
            raise CanLinkError(f"cannot open the CAN bus {bus_kwargs or '(python-can configuration)'}: {exc}") from exc
        self.bus_kwargs = dict(bus_kwargs)
        self._log: Any = None

    def log_to(self, path: str | Any) -> None:
        """Logs every frame sent and received from now on to ``path`` with python-can's own
        writer for its suffix (``.asc``, ``.blf``, ``.csv``, ...; ``can.LogReader`` reads it
        back). Stopped by close()."""
        import can

        self._log = can.Logger(str(path))

    # ---- frames ---------------------------------------------------------------------------
    def send(self, name: str, fields: Mapping[str, Any] | None = None) -> None:
        """One message by its DBC name (MAVLink's addressing fields are dropped);
        MEC_TRAJ_SEGMENT goes as its six frames."""
        import can

        f = {k: v for k, v in (fields or {}).items() if k not in _ADDRESS_FIELDS}
        if name == "MEC_TRAJ_SEGMENT":
            frames = self.codec.segment_frames(f.pop("traj_id"), f.pop("seq"), f)
        else:
            frames = [self.codec.encode(name, f)]
        for fid, data in frames:
            msg = can.Message(arbitration_id=fid, data=data, is_extended_id=True, is_rx=False,
                              timestamp=time.time())
            self.bus.send(msg)
            if self._log is not None:
                self._log(msg)

    def recv(self, names: str | Iterable[str] | None = None, timeout_s: float = 1.0) -> tuple[str, dict[str, int]] | None:
        """The next message of this robot (and of one of ``names``, if given), or None after
        ``timeout_s``. Frames of other nodes, standard identifiers and unknown identifiers are
        skipped."""
        want = {names} if isinstance(names, str) else (set(names) if names is not None else None)
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.bus.recv(left)
            if msg is None:
                return None
            if self._log is not None:
                self._log(msg)
            if not msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
                continue
            try:
                name, node, fields = self.codec.decode(msg.arbitration_id, bytes(msg.data))
            except DecodeError:
                continue
            if node == self.node_id and (want is None or name in want):
                return name, fields

    def request(self, name: str, fields: Mapping[str, Any], answer: str, timeout_s: float = 1.0,
                match: Mapping[str, Any] | None = None) -> dict[str, int]:
        """Sends one message and returns the fields of the first ``answer`` whose fields equal
        ``match``; CanLinkError when none comes within ``timeout_s``."""
        self.send(name, fields)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            r = self.recv(answer, left)
            if r is not None and all(r[1].get(k) == v for k, v in (match or {}).items()):
                return r[1]
        raise CanLinkError(f"no {answer} from node {self.node_id} within {timeout_s} s after {name}")

    # ---- the application --------------------------------------------------------------------
    def command(self, cmd: int, traj_id: int = 0, timeout_s: float = 1.0) -> dict[str, int]:
        """MEC_COMMAND -> the MEC_COMMAND_ACK fields (error 0 when done)."""
        return self.request("MEC_COMMAND", {"command": cmd, "traj_id": traj_id}, "MEC_COMMAND_ACK",
                            timeout_s, match={"command": cmd})

    def identify(self, timeout_s: float = 1.0) -> dict[str, int]:
        return self.request("MEC_COMMAND", {"command": 9, "traj_id": 0}, "MEC_IDENTITY", timeout_s)

    def param_get(self, index: int, timeout_s: float = 1.0) -> dict[str, int]:
        """MEC_PARAM_GET -> MEC_PARAM_VALUE fields (value, index, error)."""
        return self.request("MEC_PARAM_GET", {"index": index}, "MEC_PARAM_VALUE", timeout_s, match={"index": index})

    def param_set(self, index: int, value: int, timeout_s: float = 1.0) -> dict[str, int]:
        """MEC_PARAM_SET -> MEC_PARAM_VALUE fields: the value after the request, error 0 or why
        it was refused."""
        return self.request("MEC_PARAM_SET", {"index": index, "value": value}, "MEC_PARAM_VALUE", timeout_s,
                            match={"index": index})

    def teleop(self, vx_mm_s: int, vy_mm_s: int, omega_mrad_s: int) -> None:
        self.send("MEC_TELEOP", {"vx_mm_s": vx_mm_s, "vy_mm_s": vy_mm_s, "omega_mrad_s": omega_mrad_s})

    def upload(self, traj_id: int, recs: Sequence[Mapping[str, Any]], reply_timeout_s: float = 0.3,
               window: int = 64) -> UploadOutcome:
        """Uploads recs with the host's upload session; returns its UploadOutcome, raises
        UploadError when the robot rejects it or stops answering."""
        up = HostUpload(traj_id, recs, window=window)
        for name, fields in up.start():
            self.send(name, fields)
        while not up.done:
            r = self.recv(("MEC_TRAJ_ACK", "MEC_TRAJ_RESULT"), reply_timeout_s)
            for name, fields in (up.on_timeout() if r is None else up.on_message(*r)):
                self.send(name, fields)
        return up.raise_for_outcome()

    def close(self) -> None:
        try:
            if self._log is not None:
                self._log.stop()
                self._log = None
        finally:
            self.bus.shutdown()

    def __enter__(self) -> CanLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
