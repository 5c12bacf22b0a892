"""One run on a robot: identity check, parameter snapshot, arm, upload, start, follow, stop.

``execute_run`` drives a robot (SITL or real) reached at a pymavlink address, or on a CAN bus
(address ``can:SPEC``, SPEC the keyword arguments of ``can.Bus`` as ``key=value,...`` plus
``node=N``, the robot's node id, default 1; ``can:`` alone uses python-can's own configuration:
``~/.canrc``, ``CAN_INTERFACE``, ``CAN_CHANNEL``), and writes the run directory
(mecanum.run.writer) as it goes. Over CAN the raw frames go to ``run.asc`` (python-can's ASC
writer) instead of ``run.tlog``. Every frame either way passes through ``LoggedLink``,
so the telemetry log holds the whole conversation. Failures raise ``RunError`` (a ValueError)
with one sentence; Ctrl-C (KeyboardInterrupt) during the run tells the robot to stop, closes
the log and re-raises.
"""

from __future__ import annotations

import collections
import select
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..link.mavlink import dialect_enum
from .writer import RunWriter

__all__ = ["RunError", "RunResult", "LoggedLink", "CanLoggedLink", "execute_run", "status_line",
           "check_start_pose", "start_pose_error"]


class RunError(ValueError):
    """A run could not be made; the message is one sentence saying why."""


class LoggedLink:
    """A MavClient whose every frame, sent or received, goes to a RunWriter.

    Has the interface ``mecanum.sitl.upload`` needs (send, recv, target); ``recv`` reads every
    message (and logs and tabulates it) but returns only those of the requested types.
    """

    def __init__(self, client: Any, writer: RunWriter) -> None:
        self.client = client
        self.writer = writer
        self.target = client.target
        self.on_message: Callable[[str, dict], None] | None = None
        self._queue: collections.deque = collections.deque()

    def send(self, name: str, fields: dict[str, Any] | None = None) -> None:
        from ..link.mavlink import message_fields

        f = dict(fields or {})
        for k in ("target_system", "target_component"):
            if k in {n for n, _, _ in message_fields(name)} and k not in f:
                f[k] = self.target[k]
        raw = self.client.codec.encode(name, f)
        self.writer.frame(raw)
        self.client.conn.write(raw)

    def send_mavlink(self, msg: Any) -> None:
        """Sends a pymavlink message object (the standard messages: PARAM_*)."""
        mav = self.client.conn.mav
        raw = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        self.writer.frame(raw)
        self.client.conn.write(raw)

    def _read(self, timeout_s: float) -> None:
        """Parses whatever the link holds into the queue, waiting at most timeout_s for it.

        Reading the socket in blocks and parsing them with parse_buffer is several times faster
        than pymavlink's recv_match (one select and one small read per message): at full
        telemetry rate that is the difference between keeping up and pacing the robot
        (mecanum.run.bench). A link without a file descriptor uses recv_match."""
        conn = self.client.conn
        fd = getattr(conn, "fd", None)
        if fd is None:
            m = conn.recv_match(blocking=True, timeout=max(timeout_s, 0.0))
            if m is not None:
                self._queue.append(m)
            return
        ready, _, _ = select.select([fd], [], [], max(timeout_s, 0.0))
        if not ready:
            return
        data = conn.recv(65536)
        if data:
            msgs = conn.mav.parse_buffer(data)
            if msgs:
                self._queue.extend(msgs)

    def recv(self, types: str | list[str] | None = None, timeout_s: float = 1.0) -> tuple[str, dict] | None:
        want = None if types is None else ({types} if isinstance(types, str) else set(types))
        deadline = time.monotonic() + timeout_s
        queue = self._queue
        while True:
            if not queue:
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._read(min(left, 0.2))
                continue
            m = queue.popleft()
            name = m.get_type()
            if name == "BAD_DATA":
                continue
            self.writer.frame(m.get_msgbuf())
            d = m.to_dict()
            d.pop("mavpackettype", None)
            self.writer.message(name, d)
            if self.on_message is not None:
                self.on_message(name, d)
            if want is None or name in want:
                return name, d

    def command(self, cmd: int, traj_id: int = 0, timeout_s: float = 2.0) -> dict:
        from ..sitl.client import command_ack

        ack = command_ack(self, cmd, traj_id, timeout_s)
        if ack is None:
            raise RunError(f"the robot did not acknowledge command {cmd} within {timeout_s:g} s")
        return ack


class CanLoggedLink:
    """LoggedLink's interface on a CAN bus (mecanum.link.canbus.CanLink): every frame either way
    goes to the CanLink's log, every message of the robot to the RunWriter's tables."""

    def __init__(self, client: Any, writer: RunWriter) -> None:
        self.client = client
        self.writer = writer
        self.target: dict[str, int] = {}  # CAN addresses the robot by its node id
        self.on_message: Callable[[str, dict], None] | None = None

    def send(self, name: str, fields: dict[str, Any] | None = None) -> None:
        self.client.send(name, fields)

    def recv(self, types: str | list[str] | None = None, timeout_s: float = 1.0) -> tuple[str, dict] | None:
        want = None if types is None else ({types} if isinstance(types, str) else set(types))
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            r = self.client.recv(None, left)
            if r is None:
                return None
            name, d = r
            self.writer.message(name, d)
            if self.on_message is not None:
                self.on_message(name, d)
            if want is None or name in want:
                return name, d
        return None

    command = LoggedLink.command


def _can_client(address: str) -> Any:
    from ..link.canbus import CanLink, parse_can_spec
    from ..link.errors import LinkError

    try:
        kwargs = parse_can_spec(address[len("can:"):])
        node = kwargs.pop("node", 1)
        return CanLink(node, **kwargs)
    except LinkError as exc:
        raise RunError(f"--connect {address!r}: {exc}") from None


def _can_params(link: CanLoggedLink, timeout_s: float = 0.5) -> dict[str, float]:
    """Every parameter of the host's table (mecanum.params.param_specs) the robot answers by
    index with MEC_PARAM_GET, by name."""
    from ..params import param_specs

    params: dict[str, float] = {}
    for name, spec in param_specs().items():
        link.send("MEC_PARAM_GET", {"index": spec.index})
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            r = link.recv("MEC_PARAM_VALUE", left)
            if r is not None and r[1]["index"] == spec.index:
                if r[1]["error"] == 0:
                    params[name] = float(r[1]["value"])
                break
    return dict(sorted(params.items()))


def _can_set_param(link: CanLoggedLink, name: str, value: int) -> None:
    from ..params import param_specs

    index = param_specs()[name].index
    link.send("MEC_PARAM_SET", {"index": index, "value": value})
    deadline = time.monotonic() + 2.0
    while (left := deadline - time.monotonic()) > 0:
        r = link.recv("MEC_PARAM_VALUE", left)
        if r is not None and r[1]["index"] == index:
            if r[1]["error"] != 0 or r[1]["value"] != value:
                raise RunError(f"the robot refused {name} = {value} (it keeps {r[1]['value']}: "
                               f"{_sentence(r[1]['error'])})")
            return
    raise RunError(f"the robot did not answer the setting of {name}")


@dataclass
class RunResult:
    out_dir: Path
    summary: dict
    interrupted: bool = False


def status_line(stats: Any, duration_s: float) -> str:
    """One line: progress, tracking error, voltages, faults."""
    t = stats.traj_time_s or 0.0
    pct = 100.0 * min(t / duration_s, 1.0) if duration_s > 0 else 0.0
    volts = " ".join(f"{stats.voltage_v.get(w, 0.0):+5.2f}" for w in (1, 2, 3, 4))
    from .stats import fault_names

    faults = ",".join(fault_names(stats.fault_flags)) or "none"
    return (f"t {t:6.2f}/{duration_s:.2f} s ({pct:3.0f} %)  error {stats.err_last_m * 1000:5.1f} mm  "
            f"U [V] {volts}  faults {faults}")


def _check_reachable(address: str, timeout_s: float) -> None:
    from ..sitl.client import unreachable

    why = unreachable(address, timeout_s)
    if why is not None:
        raise RunError(why)


def execute_run(address: str, traj_path: str | Path, out_dir: str | Path, *, traj_id: int = 1,
                telemetry_hz: int = 50, print_fn: Callable[[str], None] = print,
                status_interval_s: float = 0.5, stall_timeout_s: float = 5.0,
                identity_timeout_s: float = 2.0, host_hash32: int | None = None,
                secret_key: bytes | None = None) -> RunResult:
    """Runs the trajectory file at traj_path on the robot at address; writes out_dir.

    telemetry_hz sets TLM_POSE_HZ, TLM_WHEEL_HZ and TLM_TRAJ_HZ for the run. print_fn receives
    the progress and status lines (a line starting with "\\r" overwrites the previous one).
    Raises RunError with one sentence on failure, after closing the run directory.
    """
    from .. import traj as T
    from ..link.errors import LinkError, ProtocolMismatchError
    from ..link.identity import check_identity
    from ..link.upload import HostUpload
    from ..sitl.client import MavClient
    from .report import write_report

    if isinstance(telemetry_hz, bool) or not isinstance(telemetry_hz, int) or not 1 <= telemetry_hz <= 1000:
        raise RunError(f"telemetry_hz must be an int in [1, 1000], got {telemetry_hz!r}")
    tf = T.read(traj_path)  # TrajFileError (a ValueError) names the file
    seg = tf.segmented
    duration_s = seg.duration_s
    on_can = isinstance(address, str) and address.startswith("can:")
    if not on_can:
        _check_reachable(address, identity_timeout_s)
    cmd = dialect_enum("MEC_CMD")
    mode = dialect_enum("MEC_MODE")
    try:
        if on_can and secret_key is not None:
            raise RunError("a signing key applies to MAVLink only: CAN has no message signing")
        client = _can_client(address) if on_can else MavClient(address, secret_key=secret_key)
    except OSError as exc:
        raise RunError(f"no robot answers at {address}: {exc.strerror or exc}") from None
    writer = RunWriter(out_dir)
    writer.meta.update({"address": address, "trajectory": seg.name, "trajectory_duration_s": duration_s,
                        "time_scale": tf.time_scale, "profile": tf.profile, "traj_id": traj_id})
    writer.copy_file(traj_path, "trajectory.json")
    if on_can:
        client.log_to(writer.out_dir / "run.asc")
    link = CanLoggedLink(client, writer) if on_can else LoggedLink(client, writer)
    interrupted = False
    started = False
    try:
        # ---- identity ----
        link.send("MEC_COMMAND", {"command": cmd["MEC_CMD_IDENTIFY"], "traj_id": 0})
        ident = link.recv("MEC_IDENTITY", identity_timeout_s)
        if ident is None:
            raise RunError(f"no robot answers at {address}: it accepts connections but sends no "
                           f"MEC_IDENTITY within {identity_timeout_s:g} s")
        try:
            version = check_identity(ident[1], host_hash32)
        except ProtocolMismatchError as exc:
            raise RunError(str(exc).split(": MEC_ERROR_PROTO_HASH")[0]
                           + ": upgrade the side with the older protocol (the robot's firmware or "
                             "this host package) so both speak the same one") from None
        writer.meta["firmware_version"] = version
        writer.meta["telemetry_hz"] = telemetry_hz
        print_fn(f"robot at {address}: firmware {version}, protocol matches")

        # ---- parameters ----
        params = _can_params(link) if on_can else _read_params(link)
        writer.write_json("params.json", params)
        for name in ("TLM_POSE_HZ", "TLM_WHEEL_HZ", "TLM_TRAJ_HZ"):
            (_can_set_param if on_can else _set_param)(link, name, telemetry_hz)

        # ---- start pose ----
        check_start_pose(link, seg.record_dicts()[0], params, timeout_s=max(2.0, 3.0 / telemetry_hz))

        # ---- arm and upload ----
        ack = link.command(cmd["MEC_CMD_ARM"])
        if ack["error"] != 0:
            raise RunError(f"the robot refused to arm: {_sentence(ack['error'])}")
        up = HostUpload(traj_id, seg.record_dicts(), **link.target)
        n = seg.count + 1
        for m in up.start():
            link.send(*m)
        last_print = 0.0
        while not up.done:
            r = link.recv(["MEC_TRAJ_ACK", "MEC_TRAJ_RESULT"], 0.3)
            for m in (up.on_timeout() if r is None else up.on_message(*r)):
                link.send(*m)
            if time.monotonic() - last_print > 0.2 or up.done:
                last_print = time.monotonic()
                print_fn(f"\rupload: {min(up.records_sent, n)}/{n} records sent")
        try:
            up.raise_for_outcome()
        except LinkError as exc:
            raise RunError(f"upload failed: {exc}") from None
        print_fn(f"upload: {n} records accepted (CRC {up.crc32:08x})")

        # ---- start and follow ----
        ack = link.command(cmd["MEC_CMD_START"], traj_id)
        if ack["error"] != 0:
            raise RunError(f"the robot refused to start trajectory {traj_id}: {_sentence(ack['error'])}")
        started = True
        t_status = 0.0
        last_msg = time.monotonic()
        while True:
            r = link.recv(["MEC_STATUS", "MEC_TRAJ_PROGRESS", "MEC_TRACKING_ERROR", "MEC_WHEEL_STATE",
                           "MEC_EVENT", "MEC_POSE"], 0.5)
            now = time.monotonic()
            if r is None:
                if now - last_msg > stall_timeout_s:
                    raise RunError(f"the robot at {address} went silent for {stall_timeout_s:g} s during the run")
                continue
            last_msg = now
            if now - t_status >= status_interval_s:
                t_status = now
                print_fn("\r" + status_line(writer.stats, duration_s))
            name, f = r
            if name == "MEC_STATUS" and writer.stats.traj_time_s is not None:
                if f["mode"] == mode["MEC_MODE_IDLE"]:
                    break
                if f["mode"] in (mode["MEC_MODE_FAULT"], mode["MEC_MODE_ESTOP"], mode["MEC_MODE_DISARMED"]):
                    from .stats import fault_names

                    writer.meta["outcome"] = "fault"
                    raise RunError("the run stopped on a fault: "
                                   + (", ".join(fault_names(f["fault_flags"])) or "mode "
                                      + str(f["mode"])))
        print_fn("\r" + status_line(writer.stats, duration_s))
        writer.meta["outcome"] = "completed"
    except KeyboardInterrupt:
        interrupted = True
        writer.meta["outcome"] = "interrupted"
        if started:
            try:
                link.command(cmd["MEC_CMD_STOP"], timeout_s=1.0)
            except (RunError, OSError):
                pass
        print_fn("interrupted: the robot was told to stop")
    except RunError:
        writer.meta.setdefault("outcome", "failed")
        if started:  # a robot the host lost track of must not keep moving on its own
            try:
                link.command(cmd["MEC_CMD_STOP"], timeout_s=1.0)
            except (RunError, OSError):
                pass
        raise
    finally:
        try:
            writer.close()
            write_report(writer.out_dir, seg.trajectory())
        finally:
            client.close()
    if interrupted:
        raise KeyboardInterrupt
    return RunResult(writer.out_dir, writer.summary(True), interrupted)


#: Start tolerances of a robot whose firmware has no START_TOL_* parameters (the firmware's
#: defaults, firmware/app/mec_app.c).
DEFAULT_START_TOL_MM = 50
DEFAULT_START_TOL_MRAD = 100


def start_pose_error(start: dict, pose_mm: tuple[float, float], heading_mrad: float) -> tuple[float, float]:
    """(distance [mm], heading difference [mrad], wrapped to (-pi, pi]) between a start record
    (wire units: x_um, y_um, psi_urad) and a pose from MEC_POSE / MEC_HEADING_VEL."""
    import math

    d_mm = math.hypot(start["x_um"] / 1000.0 - pose_mm[0], start["y_um"] / 1000.0 - pose_mm[1])
    dpsi = start["psi_urad"] / 1e6 - heading_mrad / 1000.0
    dpsi = (dpsi + math.pi) % (2.0 * math.pi) - math.pi
    return d_mm, 1000.0 * dpsi


def check_start_pose(link: LoggedLink, start: dict, params: dict, timeout_s: float = 2.0) -> None:
    """Refuses (RunError, before anything is armed or uploaded) a trajectory whose start pose is
    farther from the robot's odometry pose than the robot's START_TOL_MM / START_TOL_MRAD."""
    tol_mm = params.get("START_TOL_MM", DEFAULT_START_TOL_MM)
    tol_mrad = params.get("START_TOL_MRAD", DEFAULT_START_TOL_MRAD)
    pose = heading = None
    deadline = time.monotonic() + timeout_s
    while (pose is None or heading is None) and time.monotonic() < deadline:
        r = link.recv(["MEC_POSE", "MEC_HEADING_VEL"], deadline - time.monotonic())
        if r is None:
            break
        if r[0] == "MEC_POSE":
            pose = (float(r[1]["x_mm"]), float(r[1]["y_mm"]))
        else:
            heading = float(r[1]["psi_mrad"])
    if pose is None or heading is None:
        raise RunError(f"the robot sent no pose (MEC_POSE and MEC_HEADING_VEL) within {timeout_s:g} s, "
                       "so the trajectory's start cannot be checked against it")
    d_mm, dpsi_mrad = start_pose_error(start, pose, heading)
    if d_mm > tol_mm or abs(dpsi_mrad) > tol_mrad:
        raise RunError(
            f"the trajectory starts at x {start['x_um'] / 1e6:.3f} m, y {start['y_um'] / 1e6:.3f} m, "
            f"heading {start['psi_urad'] / 1e6:.3f} rad but the robot is at x {pose[0] / 1000:.3f} m, "
            f"y {pose[1] / 1000:.3f} m, heading {heading / 1000:.3f} rad (odometry), {d_mm:.0f} mm and "
            f"{abs(dpsi_mrad):.0f} mrad away, beyond START_TOL_MM = {tol_mm:g} mm or START_TOL_MRAD = "
            f"{tol_mrad:g} mrad: move the robot there or make the trajectory start at its pose")


def _sentence(code: int) -> str:
    from ..link import definitions

    try:
        return definitions.describe_error(code)
    except Exception:  # an unknown code from a newer robot still gets a sentence
        return f"error code {code}"


def _read_params(link: LoggedLink, quiet_s: float = 0.5, timeout_s: float = 5.0) -> dict[str, float]:
    """Every parameter the robot lists after PARAM_REQUEST_LIST, by name."""
    mav = link.client.conn.mav
    link.send_mavlink(mav.param_request_list_encode(link.target["target_system"], link.target["target_component"]))
    params: dict[str, float] = {}
    count = None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and (count is None or len(params) < count):
        r = link.recv("PARAM_VALUE", quiet_s)
        if r is None:
            break
        pid = r[1]["param_id"]
        params[pid if isinstance(pid, str) else pid.decode(errors="replace")] = r[1]["param_value"]
        count = r[1]["param_count"]
    # The list may stop at the core's table while further (application) parameters answer by
    # index with a larger param_count: read on by index until an index goes unanswered.
    index = len(params)
    while time.monotonic() < deadline and index < 1024:
        link.send_mavlink(mav.param_request_read_encode(link.target["target_system"],
                                                        link.target["target_component"], b"", index))
        r = link.recv("PARAM_VALUE", quiet_s)
        if r is None or r[1]["param_index"] != index:
            break
        pid = r[1]["param_id"]
        params[pid if isinstance(pid, str) else pid.decode(errors="replace")] = r[1]["param_value"]
        index += 1
        if index >= r[1]["param_count"]:
            break
    return dict(sorted(params.items()))


def _set_param(link: LoggedLink, name: str, value: int) -> None:
    mav = link.client.conn.mav
    link.send_mavlink(mav.param_set_encode(link.target["target_system"], link.target["target_component"],
                                           name.encode(), float(value), 6))
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        r = link.recv("PARAM_VALUE", 0.5)
        if r is not None and r[1]["param_id"] == name:
            if r[1]["param_value"] != float(value):
                raise RunError(f"the robot refused {name} = {value} (it keeps {r[1]['param_value']:g})")
            return
    raise RunError(f"the robot did not answer the setting of {name}")
