"""The standard MAVLink parameter protocol against a robot (SITL or real), as MAVProxy speaks it.

``ParamClient(address)`` connects (pymavlink address: ``tcp:HOST:PORT``, ``udpout:HOST:PORT``,
a serial device), checks the robot's protocol hash (MEC_IDENTITY) and then offers:

- ``list()``: PARAM_REQUEST_LIST; every PARAM_VALUE by index, with PARAM_REQUEST_READ by
  index for any the stream lost, until ``param_count`` are in;
- ``get(name)``: PARAM_REQUEST_READ by name;
- ``set(name, value)``: PARAM_SET, the answering PARAM_VALUE, then a PARAM_REQUEST_READ that
  must read the new value back. A refusal raises ParamRefused with the robot's reason, the
  sentence of the MEC_ERROR code of its MEC_EVENT (REFUSED).

Values are int32 carried as the nearest float in ``param_value`` (MAV_PARAM_TYPE_INT32 the
"C-cast" way, as MAVProxy and ArduPilot do), so a value travels exactly when its magnitude is
at most 2^24 or it is a multiple of the float's spacing there; any other is refused before it
is sent. Every failure is a ParamsError (a ValueError) with one sentence.
"""

from __future__ import annotations

import struct
import time
from typing import Any

from ..link.mavlink import dialect
from .errors import ParamRefused, ParamsError

__all__ = ["ParamClient", "float_carries", "NAME_MAX"]

NAME_MAX = 16          # MAVLink param_id
# from the dialect (shared/protocol/mecanum.xml), never typed in
_D = dialect()
_REFUSED = _D.MEC_EVENT_KIND_REFUSED
_SIGNATURE = _D.MEC_ERROR_PROTO_SIGNATURE
_PARAM_NAME = _D.MEC_ERROR_PARAM_NAME
_INT32 = _D.MAV_PARAM_TYPE_INT32


def float_carries(value: int) -> bool:
    """True when the int32 value survives the float field of PARAM_SET/PARAM_VALUE exactly."""
    return struct.unpack("<f", struct.pack("<f", float(value)))[0] == value


def _check_name(name: Any) -> str:
    if not isinstance(name, str) or not 1 <= len(name) <= NAME_MAX or not name.isascii() \
            or not name.replace("_", "").isalnum():
        raise ParamsError(f"name must be a parameter name of 1 .. {NAME_MAX} letters, digits and "
                          f"underscores, got {name!r}")
    return name


def _check_value(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ParamsError(f"value of {name} must be an integer (every parameter is an int32 in "
                          f"the unit its name carries), got {value!r}")
    if not -(2**31) <= value < 2**31:
        raise ParamsError(f"value of {name} = {value} does not fit an int32")
    if not float_carries(value):
        near = int(struct.unpack("<f", struct.pack("<f", float(value)))[0])
        raise ParamsError(f"value of {name} = {value} cannot travel exactly in the float field of "
                          f"PARAM_SET (above 2^24 in magnitude; the nearest that can is {near})")
    return value


def _reachable(address: str, timeout_s: float) -> None:
    from ..sitl.client import unreachable

    why = unreachable(address, timeout_s)
    if why is not None:
        raise ParamsError(why)


def _name(v: Any) -> str:
    return v if isinstance(v, str) else bytes(v).split(b"\0", 1)[0].decode(errors="replace")


class ParamClient:
    """A parameter connection to one robot.

    Args:
        address: pymavlink connection string.
        timeout_s: how long to wait for each answer (default 1 s).
        retries: times a request is repeated when no answer comes (default 3).
        host_hash32: the protocol hash to require (default: this host's definitions).
        identify: check the robot's identity first (default True).
        client: an open mecanum.sitl.MavClient to use instead of connecting (not closed here).
        secret_key: 32-byte MAVLink 2 signing key of a keyed robot (docs/protocol.md, "Message
            signing"); without it a keyed robot refuses every set.

    Raises ParamsError when nothing answers, or when the robot speaks another protocol.
    Not thread-safe; use as a context manager or call close().
    """

    def __init__(self, address: str, *, timeout_s: float = 1.0, retries: int = 3,
                 host_hash32: int | None = None, identify: bool = True, client: Any = None,
                 secret_key: bytes | None = None) -> None:
        if not isinstance(address, str) or not address:
            raise ParamsError(f"address must be a pymavlink connection string, got {address!r}")
        if not (isinstance(timeout_s, (int, float)) and 0 < timeout_s <= 60):
            raise ParamsError(f"timeout_s must be in (0, 60] s, got {timeout_s!r}")
        if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= 20:
            raise ParamsError(f"retries must be an int in [0, 20], got {retries!r}")
        self.address = address
        self.timeout_s = float(timeout_s)
        self.retries = retries
        self.firmware_version: str | None = None
        self._own = client is None
        if client is None:
            _reachable(address, max(self.timeout_s, 1.0))
            from ..sitl.client import MavClient

            try:
                client = MavClient(address, secret_key=secret_key)
            except OSError as exc:
                raise ParamsError(f"no robot answers at {address}: {exc.strerror or exc}") from None
        self.client = client
        try:
            if identify:
                self._identify(host_hash32)
        except BaseException:
            self.close()
            raise

    # ---- connection ----
    def _identify(self, host_hash32: int | None) -> None:
        from ..link.errors import ProtocolMismatchError
        from ..link.identity import check_identity
        from ..link.mavlink import dialect

        cmd = dialect().MEC_CMD_IDENTIFY
        # The first request may go out before the robot has taken the new connection (SITL
        # serves one client and polls for the next): it is repeated soon, then at timeout_s.
        t0 = time.monotonic()
        for k in range(self.retries + 2):
            self.client.send("MEC_COMMAND", {"command": cmd, "traj_id": 0})
            r = self.client.recv("MEC_IDENTITY", min(0.2, self.timeout_s) if k == 0 else self.timeout_s)
            if r is not None:
                break
        else:
            how = "it accepts connections but sends" if self.address.startswith("tcp:") else "it sends"
            raise ParamsError(f"no robot answers at {self.address}: {how} no MEC_IDENTITY within "
                              f"{time.monotonic() - t0:.1f} s ({self.retries + 2} requests)")
        try:
            self.firmware_version = check_identity(r[1], host_hash32)
        except ProtocolMismatchError as exc:
            raise ParamsError(str(exc).split(": MEC_ERROR_PROTO_HASH")[0]
                              + ": upgrade the side with the older protocol (the robot's firmware "
                                "or this host package) so both speak the same one") from None

    def close(self) -> None:
        if self._own and self.client is not None:
            self.client.close()
        self.client = None

    def __enter__(self) -> ParamClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- protocol ----
    @property
    def _mav(self):
        return self.client.conn.mav

    def _tgt(self) -> tuple[int, int]:
        t = self.client.target
        return t["target_system"], t["target_component"]

    def _wait(self, name: str | None, index: int | None, timeout_s: float) -> tuple[dict | None, dict | None]:
        """The next PARAM_VALUE for name (or index), and any MEC_EVENT REFUSED seen meanwhile."""
        deadline = time.monotonic() + timeout_s
        refused = None
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None, refused
            r = self.client.recv(["PARAM_VALUE", "MEC_EVENT"], left)
            if r is None:
                return None, refused
            kind, f = r
            if kind == "MEC_EVENT":
                if f["kind"] == _REFUSED:
                    refused = f
                    if (name is not None and f["error"] == _PARAM_NAME) or f["error"] == _SIGNATURE:
                        return None, refused
                continue
            if (name is not None and _name(f["param_id"]) == name) or \
                    (index is not None and f["param_index"] == index):
                return f, refused

    @staticmethod
    def _int(f: dict) -> int:
        v = f["param_value"]
        if v != v or abs(v) >= 2**31 + 1 or v != int(v):
            raise ParamsError(f"the robot sent {_name(f['param_id'])} = {v!r}, which is no int32")
        return int(v)

    def _unknown(self, name: str) -> ParamsError:
        import difflib

        from ..link.definitions import describe_error
        from .table import param_specs

        try:
            near = difflib.get_close_matches(name, list(param_specs()), n=3)
        except ParamsError:
            near = []
        hint = f" (did you mean {', '.join(near)}?)" if near else ""
        return ParamsError(f"unknown parameter {name}: the robot answers "
                           f"{describe_error(_PARAM_NAME)}{hint}")

    def get(self, name: str) -> int:
        """The robot's value of parameter name. Raises ParamsError (unknown name, no answer)."""
        name = _check_name(name)
        for _ in range(self.retries + 1):
            self._mav.param_request_read_send(*self._tgt(), name.encode(), -1)
            f, refused = self._wait(name, None, self.timeout_s)
            if f is not None:
                return self._int(f)
            if refused is not None and refused["error"] == _PARAM_NAME:
                raise self._unknown(name)
        raise ParamsError(f"the robot at {self.address} did not answer PARAM_REQUEST_READ {name} "
                          f"within {self.retries + 1} x {self.timeout_s:g} s")

    def list(self) -> dict[str, int]:
        """Every parameter, by name in index order. Raises ParamsError when the robot's list
        stays incomplete after reading the missing indices one by one."""
        self._mav.param_request_list_send(*self._tgt())
        by_index: dict[int, tuple[str, int]] = {}
        count: int | None = None
        while count is None or len(by_index) < count:
            r = self.client.recv("PARAM_VALUE", self.timeout_s)
            if r is None:
                break
            f = r[1]
            count = int(f["param_count"])
            by_index[int(f["param_index"])] = (_name(f["param_id"]), self._int(f))
        if count is None:
            raise ParamsError(f"the robot at {self.address} did not answer PARAM_REQUEST_LIST within "
                              f"{self.timeout_s:g} s")
        for i in range(count):
            if i in by_index:
                continue
            for _ in range(self.retries + 1):
                self._mav.param_request_read_send(*self._tgt(), b"", i)
                f, _ = self._wait(None, i, self.timeout_s)
                if f is not None:
                    by_index[i] = (_name(f["param_id"]), self._int(f))
                    break
            else:
                raise ParamsError(f"the robot at {self.address} lists {count} parameters but index {i} "
                                  f"does not answer PARAM_REQUEST_READ")
        return {n: v for _, (n, v) in sorted(by_index.items())}

    def set(self, name: str, value: int) -> int:
        """Sets name to value, reads it back and returns it.

        Raises ParamRefused with the robot's reason (the value is unchanged on the robot),
        ParamsError for an unknown name, a value that cannot travel exactly, no answer, or a
        read-back that differs.
        """
        name = _check_name(name)
        value = _check_value(name, value)
        f = refused = None
        for _ in range(self.retries + 1):
            self._mav.param_set_send(*self._tgt(), name.encode(), float(value), _INT32)
            f, refused = self._wait(name, None, self.timeout_s)
            if f is not None or (refused is not None and refused["error"] in (_PARAM_NAME, _SIGNATURE)):
                break
        if f is None:
            if refused is not None and refused["error"] == _PARAM_NAME:
                raise self._unknown(name)
            if refused is not None and refused["error"] == _SIGNATURE:
                raise ParamRefused(f"the robot at {self.address} refused PARAM_SET {name}: it has a MAVLink "
                                   "signing key and takes changes only signed with it (pass the key with "
                                   "--signing-key-file, or secret_key=)", code=_SIGNATURE, kept=None)
            raise ParamsError(f"the robot at {self.address} did not answer PARAM_SET {name} within "
                              f"{self.retries + 1} x {self.timeout_s:g} s")
        got = self._int(f)
        if got != value:
            if refused is None:  # the reason follows its PARAM_VALUE
                deadline = time.monotonic() + self.timeout_s
                while refused is None and time.monotonic() < deadline:
                    r = self.client.recv("MEC_EVENT", deadline - time.monotonic())
                    if r is not None and r[1]["kind"] == _REFUSED:
                        refused = r[1]
            from ..link.definitions import describe_error

            code = None if refused is None else int(refused["error"])
            reason = "it gave no reason" if code is None else describe_error(code)
            raise ParamRefused(f"the robot refused {name} = {value} and keeps {got}: {reason}",
                               code=code, kept=got)
        back = self.get(name)
        if back != value:
            raise ParamsError(f"{name} was acknowledged as {value} but reads back as {back}")
        return back
