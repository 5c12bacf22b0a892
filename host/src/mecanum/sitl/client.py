"""A host's MAVLink connection to a robot (SITL or real) through pymavlink and the dialect."""

from __future__ import annotations

import os
import socket
import time
from typing import Any, Callable

from pymavlink import mavutil

from mecanum.link.mavlink import MavlinkCodec, dialect

__all__ = ["MavClient", "command_ack", "read_key_file", "recv_matching", "unreachable"]


def unreachable(address: str, timeout_s: float) -> str | None:
    """Why a tcp: address cannot be reached, as one sentence, or None when something accepts a
    connection there (or the address is not tcp:, which only opening it can tell). Callers fail
    fast with it: pymavlink would retry and then raise its own socket error."""
    if not address.startswith("tcp:"):
        return None
    try:
        host, port = address[4:].rsplit(":", 1)
        port_i = int(port)
    except ValueError:
        return f"--connect {address!r} is not tcp:HOST:PORT"
    try:
        with socket.create_connection((host, port_i), timeout=timeout_s):
            return None
    except OSError:
        return (f"no robot answers at {address}: nothing accepts connections there "
                "(is the robot or SITL running, and is the address right?)")


def read_key_file(path: str | os.PathLike) -> bytes:
    """The 32-byte MAVLink 2 signing key in a file: 64 hex digits (whitespace around them
    allowed), as `mecanum-sitl --signing-key` takes it. ValueError naming the file otherwise."""
    try:
        text = open(path, encoding="ascii", errors="strict").read().strip()
    except OSError as exc:
        raise ValueError(f"signing key file {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ValueError(f"signing key file {str(path)!r} is not text: it must hold 64 hex digits") from None
    if len(text) != 64 or any(ch not in "0123456789abcdefABCDEF" for ch in text):
        raise ValueError(f"signing key file {str(path)!r} must hold exactly 64 hex digits (32 bytes), "
                         f"it holds {len(text)} characters")
    return bytes.fromhex(text)


def recv_matching(link: Any, types: str | list[str], match: Callable[[dict], bool],
                  timeout_s: float) -> tuple[str, dict] | None:
    """The first message of ``types`` whose fields satisfy ``match``, as (name, fields), read
    from ``link`` within timeout_s seconds; None when none comes in time.

    ``link`` is anything with MavClient's ``recv(types, timeout_s)`` (MavClient,
    mecanum.link.canclient.CanClient, mecanum.run.follow.LoggedLink); the messages that do not
    match are read and dropped. Each caller turns None into its own answer or error.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        r = link.recv(types, deadline - time.monotonic())
        if r is not None and match(r[1]):
            return r
    return None


def command_ack(link: Any, cmd: int, traj_id: int, timeout_s: float) -> dict | None:
    """Sends MEC_COMMAND(cmd, traj_id) on ``link`` and returns the fields of the first
    MEC_COMMAND_ACK for ``cmd`` within timeout_s seconds, or None when none comes.

    ``link`` as in recv_matching, with MavClient's ``send(name, fields)`` too;
    acknowledgements of other commands are read and skipped.
    """
    link.send("MEC_COMMAND", {"command": cmd, "traj_id": traj_id})
    r = recv_matching(link, "MEC_COMMAND_ACK", lambda f: f["command"] == cmd, timeout_s)
    return None if r is None else r[1]


class MavClient:
    """pymavlink connection (any of its address forms: ``tcp:HOST:PORT``, ``udpout:HOST:PORT``,
    a serial device) speaking the mecanum dialect, as system 255 / component 190.

    ``send(name, fields)`` encodes with ``MavlinkCodec`` (values checked against the definitions;
    the target ids are filled in); ``recv(types, timeout_s)`` returns the next message of one of
    the given types as (name, fields), or None after timeout_s.

    With ``secret_key`` (32 bytes), MAVLink 2 signing (docs/protocol.md "Message signing"):
    everything sent is signed, the dialect's messages by ``MavlinkCodec`` on link id
    ``SIGN_LINK_CODEC``, pymavlink's standard ones (``param_set``, ``conn.mav.*_send``) on
    ``SIGN_LINK_PYMAVLINK``: two signing clocks, so two streams, each with increasing
    timestamps as the robot's replay check wants. Received messages must carry a valid signature
    (others are dropped, as pymavlink does), so a keyed robot's telemetry cannot be forged.
    """

    SIGN_LINK_CODEC = 1
    SIGN_LINK_PYMAVLINK = 2

    def __init__(self, address: str, target_system: int = 1, target_component: int = 1, *,
                 secret_key: bytes | None = None) -> None:
        if not isinstance(address, str) or not address:
            raise ValueError(f"address must be a pymavlink connection string, got {address!r}")
        if secret_key is not None and (not isinstance(secret_key, bytes) or len(secret_key) != 32):
            raise ValueError(f"secret_key must be 32 bytes or None, got {secret_key!r}")
        self.conn = mavutil.mavlink_connection(address, source_system=255, source_component=190)
        self.conn.mav = dialect().MAVLink(self.conn, srcSystem=255, srcComponent=190)
        self.conn.mav.robust_parsing = True
        # pymavlink would otherwise replace the parser by its default dialect's on the first
        # MAVLink 2 byte it sees.
        self.conn.first_byte = False
        self.secret_key = secret_key
        if secret_key is not None:
            self.conn.setup_signing(secret_key, sign_outgoing=True, link_id=self.SIGN_LINK_PYMAVLINK)
            self.codec = MavlinkCodec(255, 190, secret_key=secret_key, link_id=self.SIGN_LINK_CODEC)
        else:
            self.codec = MavlinkCodec(255, 190)
        self.target = {"target_system": target_system, "target_component": target_component}

    def send(self, name: str, fields: dict[str, Any] | None = None) -> None:
        f = dict(fields or {})
        from mecanum.link.mavlink import message_fields

        for k in ("target_system", "target_component"):
            if k in {n for n, _, _ in message_fields(name)} and k not in f:
                f[k] = self.target[k]
        self.conn.write(self.codec.encode(name, f))

    def param_set(self, name: str, value: int) -> None:
        """Standard PARAM_SET of an int32 parameter (carried as the nearest float, as MAVProxy
        and QGroundControl send it)."""
        if not isinstance(name, str) or not 1 <= len(name) <= 16:
            raise ValueError(f"name must be a parameter name of 1 .. 16 characters, got {name!r}")
        self.conn.mav.param_set_send(self.target["target_system"], self.target["target_component"],
                                     name.encode(), float(value), dialect().MAV_PARAM_TYPE_INT32)

    def _param_value(self, name: str, timeout_s: float, ask=None) -> float:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if ask is not None:
                ask()
            r = self.recv("PARAM_VALUE", min(0.3, max(0.0, deadline - time.monotonic())))
            if r is not None and r[1]["param_id"] == name:
                return r[1]["param_value"]
        raise TimeoutError(f"no PARAM_VALUE for {name} within {timeout_s:g} s")

    def param_read(self, name: str, timeout_s: float = 2.0) -> float:
        """The robot's PARAM_VALUE for name (PARAM_REQUEST_READ by name, repeated every 0.3 s),
        as the float the standard protocol carries. TimeoutError when none comes. The raw
        protocol step; mecanum.params.ParamClient adds the checks and sentences."""
        t = self.target
        return self._param_value(name, timeout_s, lambda: self.conn.mav.param_request_read_send(
            t["target_system"], t["target_component"], name.encode(), -1))

    def param_set_answer(self, name: str, value: int, timeout_s: float = 2.0) -> float:
        """PARAM_SET, then the value of the PARAM_VALUE the robot answers with: the new value,
        or the unchanged one when it refused. TimeoutError when none comes."""
        self.param_set(name, value)
        return self._param_value(name, timeout_s)

    def setup_signing(self, new_key: bytes, initial_timestamp: int | None = None) -> None:
        """Sends SETUP_SIGNING: the robot takes new_key (32 bytes; all zeros clears its key) if it
        has no key yet, or if this client signs with its current key. The message carries the
        key in clear: provision over a link nobody else hears. This client's own key is
        unchanged (make a new MavClient with the new key). initial_timestamp: the robot's
        signing clock, 10 us since 2015-01-01 (default: now)."""
        if not isinstance(new_key, bytes) or len(new_key) != 32:
            raise ValueError(f"new_key must be 32 bytes, got {new_key!r}")
        if initial_timestamp is None:
            initial_timestamp = int((time.time() - 1420070400) * 100_000)
        if isinstance(initial_timestamp, bool) or not isinstance(initial_timestamp, int) or \
                not 0 <= initial_timestamp < 1 << 48:
            raise ValueError(f"initial_timestamp must be an int in [0, 2**48), got {initial_timestamp!r}")
        self.conn.mav.setup_signing_send(self.target["target_system"], self.target["target_component"],
                                         new_key, initial_timestamp)

    def recv(self, types: str | list[str] | None = None, timeout_s: float = 1.0) -> tuple[str, dict] | None:
        want = [types] if isinstance(types, str) else types
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            m = self.conn.recv_match(type=want, blocking=True, timeout=min(left, 0.2))
            if m is None or m.get_type() == "BAD_DATA":
                continue
            d = m.to_dict()
            d.pop("mavpackettype", None)
            return m.get_type(), d

    def command(self, cmd: int, traj_id: int = 0, timeout_s: float = 2.0) -> dict:
        """Sends MEC_COMMAND and returns its MEC_COMMAND_ACK's fields (TimeoutError if none)."""
        ack = command_ack(self, cmd, traj_id, timeout_s)
        if ack is None:
            raise TimeoutError(f"no MEC_COMMAND_ACK for command {cmd} within {timeout_s} s")
        return ack

    def close(self) -> None:
        self.conn.close()


def trajectory_records(trajectory, segment_s: float) -> list[dict[str, int]]:
    """The upload records of a reference trajectory (mecanum.model.reference.Trajectory): the
    start state, then one segment per segment_s whose end state is the trajectory's state there,
    in wire units (the core's quintic segments then match position, velocity and acceleration
    at every joint)."""
    import numpy as np

    if not segment_s > 0:
        raise ValueError(f"segment_s must be > 0, got {segment_s!r}")
    n = max(1, int(round(trajectory.duration_s / segment_s)))
    t = np.linspace(0.0, trajectory.duration_s, n + 1)
    s = trajectory(t)
    dur = [0] + [int(round((t[i + 1] - t[i]) * 1e6)) for i in range(n)]
    out = []
    for i in range(n + 1):
        p, v, a = s.pose[i], s.velocity[i], s.acceleration[i]
        out.append(dict(duration_us=dur[i], x_um=int(round(p[0] * 1e6)), y_um=int(round(p[1] * 1e6)),
                        psi_urad=int(round(p[2] * 1e6)), vx_um_s=int(round(v[0] * 1e6)),
                        vy_um_s=int(round(v[1] * 1e6)), omega_urad_s=int(round(v[2] * 1e6)),
                        ax_um_s2=int(round(a[0] * 1e6)), ay_um_s2=int(round(a[1] * 1e6)),
                        alpha_urad_s2=int(round(a[2] * 1e6))))
    return out


def upload(client: MavClient, traj_id: int, recs: list[dict[str, int]], reply_timeout_s: float = 0.3,
           window: int = 64):
    """Uploads recs with the host upload session (mecanum.link.upload.HostUpload) over client;
    returns its UploadOutcome, raises UploadError when the robot rejects it."""
    from mecanum.link.upload import HostUpload

    up = HostUpload(traj_id, recs, window=window, **client.target)
    for name, fields in up.start():
        client.send(name, fields)
    while not up.done:
        r = client.recv(["MEC_TRAJ_ACK", "MEC_TRAJ_RESULT"], reply_timeout_s)
        msgs = up.on_timeout() if r is None else up.on_message(*r)
        for name, fields in msgs:
            client.send(name, fields)
    return up.raise_for_outcome()
