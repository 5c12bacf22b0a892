"""The targets of the HIL scenarios behind one interface.

    sitl                          the firmware as a Linux process (build/sitl/mecanum-sitl),
                                  --lockstep: trajectories unpaced, everything else real time
    qemu                          the STM32F405 image in qemu-system-arm, closed over its USART
                                  by the host-side plant in lockstep (mecanum.hil.qemu)
    sitl-can                      the same SITL, reached on CAN only: its slcan adapter on a free
                                  port (--can-slcan), python-can's slcan interface on
                                  socket://127.0.0.1:PORT
    serial:DEVICE[,BAUD]          a robot on a serial port (default 921600 baud, the robot's)
    can:SPEC                      a robot on a CAN bus through python-can: SPEC the keyword
                                  arguments of can.Bus as key=value,... plus node=N (the robot's
                                  node id, default 1), as mecanum.link.canbus.parse_can_spec and
                                  ``mecanum run --connect can:SPEC`` take it; ``can:`` alone is
                                  python-can's own configuration (~/.canrc, CAN_INTERFACE, ...)
    can:INTERFACE:CHANNEL         the short form of can:interface=INTERFACE,channel=CHANNEL

``parse_target(spec)`` makes one (not started; HilError for a malformed spec); ``start()``
raises TargetUnavailable when the machine lacks what the target needs, with a sentence saying
what. ``connect()`` on a started target gives the client the scenarios drive: a
mecanum.sitl.MavClient on ``address`` (a pymavlink connection string) for the MAVLink targets, a
mecanum.link.canclient.CanClient for the CAN ones (``transport`` says which), which have no
``address``.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from .errors import HilError, TargetUnavailable

__all__ = ["Target", "SitlTarget", "SitlCanTarget", "QemuTarget", "SerialTarget", "CanTarget", "parse_target",
           "TARGET_HELP", "TARGET_FORMS", "CAN_WHEEL_HZ"]

#: every form parse_target takes
TARGET_FORMS = ("sitl (default), sitl-can, qemu, serial:DEVICE[,BAUD] (e.g. serial:/dev/ttyACM0,921600), "
                "can:SPEC (e.g. can:interface=socketcan,channel=can0,node=1; can: alone is python-can's "
                "configuration) or can:INTERFACE:CHANNEL (e.g. can:socketcan:can0)")
#: the help text of a --target option (mecanum hil, pytest --target)
TARGET_HELP = "where the HIL scenarios run: " + TARGET_FORMS

#: Wheel telemetry rate of the trajectory scenarios on CAN targets. Four MEC_WHEEL_STATE and four
#: MEC_WHEEL_COUNT frames per sample: at 1 kHz, with the tracking stream's two frames per tick,
#: 10,000 frames/s, beyond any classic CAN bus (about 7,000 extended 8-byte frames/s at 1 Mbit/s).
#: At 100 Hz the run takes 2,800 frames/s, about 76 % of a 500 kbit/s bus with stuff bits.
CAN_WHEEL_HZ = 100


class Target:
    """A robot the scenarios drive. Context manager: start() ... stop()."""

    name = "target"
    #: a plant closes the loop on the host and its per-tick record is available after stop()
    has_plant = False
    #: simulated time: the robot's clock is its tick count, a run is deterministic
    simulated = False
    #: "mavlink" or "can": what connect() speaks
    transport = "mavlink"
    #: the wheel telemetry rate (TLM_WHEEL_HZ) a trajectory scenario may ask for on this target
    wheel_hz = 1000

    @property
    def address(self) -> str:
        raise NotImplementedError

    def connect(self):
        """A client on the started target: mecanum.sitl.MavClient on ``address``."""
        from mecanum.sitl import MavClient

        return MavClient(self.address)

    def start(self) -> Target:
        return self

    def stop(self) -> None:
        return None

    def __enter__(self) -> Target:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class SitlTarget(Target):
    """mecanum-sitl --lockstep on a free port. With ``--trailer L`` among extra_args, after
    stop() ``trailer_final`` holds the plant's final trailer state as SITL printed it on exit
    (theta_rad, hitch_rad, x_m, y_m), else None."""

    name = "sitl"
    simulated = True

    def __init__(self, extra_args: list[str] | None = None) -> None:
        self.extra_args = list(extra_args or [])
        self.proc = None
        self.trailer_final: dict[str, float] | None = None

    def start(self) -> SitlTarget:
        from mecanum.sitl import SitlError, SitlProcess, binary_path

        if not binary_path().is_file():
            raise TargetUnavailable(f"no SITL program at {binary_path()}: build it with 'make sitl-bin'")
        try:
            self.proc = SitlProcess(lockstep=True, extra_args=self.extra_args).start()
        except SitlError as exc:
            raise HilError(str(exc)) from None
        return self

    @property
    def address(self) -> str:
        if self.proc is None:
            raise HilError("the SITL target is not started")
        return self.proc.address

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.stop()
            for line in self.proc.output.splitlines():
                words = line.split()
                if words[:2] == ["sitl:", "trailer"] and len(words) == 10:
                    self.trailer_final = {k: float(v) for k, v in zip(words[2::2], words[3::2])}
            self.proc = None


class SitlCanTarget(SitlTarget):
    """mecanum-sitl --lockstep with its CAN bus as an slcan adapter on a free TCP port
    (``--can-slcan``); connect() gives a CanClient through python-can's ``slcan`` interface on
    ``socket://127.0.0.1:PORT``. SITL's MAVLink port still listens (SitlProcess waits on it) but
    nothing here connects to it: every scenario step goes over CAN."""

    name = "sitl-can"
    transport = "can"
    wheel_hz = CAN_WHEEL_HZ

    def __init__(self, extra_args: list[str] | None = None) -> None:
        super().__init__(extra_args)
        self.can_port = 0

    def start(self) -> SitlCanTarget:
        from mecanum.sitl import find_free_port

        self.can_port = find_free_port()
        base = self.extra_args
        self.extra_args = base + ["--can-slcan", str(self.can_port)]
        try:
            super().start()
        finally:
            self.extra_args = base
        return self

    @property
    def bus_kwargs(self) -> dict:
        """The python-can arguments of the SITL bus (slcan over TCP; the bit rate is a setting the
        adapter takes, not a limit of the TCP link)."""
        if self.proc is None:
            raise HilError("the sitl-can target is not started")
        return {"interface": "slcan", "channel": f"socket://127.0.0.1:{self.can_port}", "bitrate": 500000}

    @property
    def address(self) -> str:
        raise HilError("the sitl-can target is reached on CAN (connect()), not on a MAVLink address")

    def connect(self):
        from mecanum.link.canbus import CanLinkError
        from mecanum.link.canclient import CanClient

        try:
            return CanClient(1, **self.bus_kwargs)
        except CanLinkError as exc:
            raise HilError(f"SITL's slcan adapter on port {self.can_port} cannot be opened: {exc}") from None


class QemuTarget(Target):
    """The QEMU image with the host-side plant (python -m mecanum.hil.qemu) on a free port;
    after stop(), ``record`` holds the per-tick plant record (dict of numpy arrays).
    ``trailer_length_m`` (and ``hitch_m``): the plant pulls its passive trailer, recorded too."""

    name = "qemu"
    has_plant = True
    simulated = True

    def __init__(self, elf: Path | None = None, trailer_length_m: float | None = None,
                 hitch_m: tuple[float, float] = (0.0, 0.0)) -> None:
        self.elf = elf
        self.trailer_length_m = trailer_length_m
        self.hitch_m = hitch_m
        self.proc: subprocess.Popen | None = None
        self.port = 0
        self.record: dict | None = None
        self.summary = ""
        self._dir: tempfile.TemporaryDirectory | None = None

    def start(self, timeout_s: float = 10.0) -> QemuTarget:
        import shutil

        from mecanum.sitl import find_free_port, wait_listening
        from mecanum.sitl.process import SitlError

        from .plant import library_path
        from .qemu import elf_path

        if shutil.which("qemu-system-arm") is None:
            raise TargetUnavailable("qemu-system-arm is not installed (Debian package qemu-system-arm)")
        elf = Path(self.elf) if self.elf is not None else elf_path()
        if not elf.is_file():
            raise TargetUnavailable(f"no QEMU image at {elf}: build it with 'make firmware'")
        if not library_path().is_file():
            raise TargetUnavailable(f"no plant library at {library_path()}: build it with 'make hil-plant'")
        self._dir = tempfile.TemporaryDirectory(prefix="mecanum-hil-")
        self._rec = Path(self._dir.name) / "record.npz"
        self.port = find_free_port()
        args = [sys.executable, "-m", "mecanum.hil.qemu", "--tcp", str(self.port), "--elf", str(elf),
                "--record", str(self._rec)]
        if self.trailer_length_m is not None:
            args += ["--trailer-length", repr(float(self.trailer_length_m)),
                     "--hitch", repr(float(self.hitch_m[0])), repr(float(self.hitch_m[1]))]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        banner = self.proc.stdout.readline() if ready else ""
        if not banner.startswith("hil-qemu: tcp"):
            self.stop()
            raise HilError(f"the QEMU lockstep server did not start ({' '.join(args)}): {banner.strip()} "
                           f"{self.summary}")
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        linked = self.proc.stdout.readline() if ready else ""
        if not linked.startswith("hil-qemu: linked"):
            self.stop()
            raise HilError(f"the QEMU image did not answer the plant link within {timeout_s} s "
                           f"({elf}): {linked.strip()} {self.summary}")
        try:
            wait_listening(self.port, timeout_s, proc=self.proc)
        except SitlError as exc:
            self.stop()
            raise HilError(f"the QEMU lockstep server does not listen: {exc}") from None
        return self

    @property
    def address(self) -> str:
        if self.proc is None:
            raise HilError("the QEMU target is not started")
        return f"tcp:127.0.0.1:{self.port}"

    def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        out, _ = self.proc.communicate()
        self.summary = (out or "").strip()
        self.proc = None
        if self._dir is not None:
            if self._rec.is_file():
                import numpy as np

                with np.load(self._rec) as z:
                    self.record = {k: z[k] for k in z.files}
            self._dir.cleanup()
            self._dir = None


class SerialTarget(Target):
    """A robot on a serial port (MAVLink over its USART)."""

    name = "serial"

    def __init__(self, device: str, baud: int = 921600) -> None:
        if not device:
            raise HilError("serial target: give a device, e.g. serial:/dev/ttyACM0,921600")
        if isinstance(baud, bool) or not isinstance(baud, int) or not 1200 <= baud <= 12_000_000:
            raise HilError(f"serial target: baud must be an int in [1200, 12000000], got {baud!r}")
        self.device = device
        self.baud = baud

    def start(self) -> SerialTarget:
        if not os.path.exists(self.device):
            raise TargetUnavailable(f"no serial port {self.device} on this machine: connect the robot's "
                                    f"controller or name its port (--target serial:DEVICE,BAUD)")
        return self

    @property
    def address(self) -> str:
        return f"{self.device},{self.baud}"


class CanTarget(Target):
    """A robot on a CAN bus through python-can: ``bus_kwargs`` go to can.Bus (what is not given
    comes from python-can's configuration), ``node_id`` addresses the robot (1 .. 127).
    start() opens the bus and asks for the robot's identity (MEC_COMMAND IDENTIFY): no bus, or
    no robot of that node answering, is TargetUnavailable with a sentence; a robot of another
    protocol is HilError."""

    name = "can"
    transport = "can"
    wheel_hz = CAN_WHEEL_HZ

    def __init__(self, bus_kwargs: dict | None = None, node_id: int = 1, identity_timeout_s: float = 2.0) -> None:
        from mecanum.link.can import NODE_MASK

        if bus_kwargs is not None and not isinstance(bus_kwargs, dict):
            raise HilError(f"can target: bus_kwargs must be a dict of can.Bus arguments, got {bus_kwargs!r}")
        if isinstance(node_id, bool) or not isinstance(node_id, int) or not 1 <= node_id <= NODE_MASK:
            raise HilError(f"can target: node must be an int in [1, {NODE_MASK}], got {node_id!r}")
        self.bus_kwargs = dict(bus_kwargs or {})
        self.node_id = node_id
        self.identity_timeout_s = identity_timeout_s
        self.identity: dict | None = None

    def _where(self) -> str:
        return ",".join(f"{k}={v}" for k, v in self.bus_kwargs.items()) or "(python-can's configuration)"

    def start(self) -> CanTarget:
        from mecanum.link.canbus import CanLinkError
        from mecanum.link.errors import ProtocolMismatchError
        from mecanum.link.identity import check_identity

        client = self.connect()
        try:
            try:
                ident = client.link.identify(self.identity_timeout_s)
            except CanLinkError:
                raise TargetUnavailable(f"the CAN bus {self._where()} opens, but no robot of node {self.node_id} "
                                        f"answers MEC_COMMAND(IDENTIFY) within {self.identity_timeout_s:g} s: "
                                        "power the robot, check its node id (node=N) and the bit rate") from None
        finally:
            client.close()
        try:
            check_identity(ident)
        except ProtocolMismatchError as exc:
            raise HilError(f"the robot on CAN node {self.node_id} speaks another protocol: {exc}") from None
        self.identity = ident
        return self

    @property
    def address(self) -> str:
        raise HilError("the CAN target is reached on CAN (connect()), not on a MAVLink address")

    def connect(self):
        from mecanum.link.canbus import CanLinkError
        from mecanum.link.canclient import CanClient

        try:
            return CanClient(self.node_id, **self.bus_kwargs)
        except CanLinkError as exc:
            raise TargetUnavailable(f"cannot open the CAN bus {self._where()}: {exc}") from None
        except Exception as exc:  # python-can raises per backend: name the cause
            raise TargetUnavailable(f"cannot open the CAN bus {self._where()}: {type(exc).__name__}: {exc}") from None


def _can_target(spec: str, rest: str) -> CanTarget:
    from mecanum.link.canbus import CanLinkError, parse_can_spec

    if "=" not in rest and rest:
        interface, sep, channel = rest.partition(":")
        if not sep or not interface or not channel:
            raise HilError(f"target {spec!r}: give can:SPEC (key=value,...) or can:INTERFACE:CHANNEL")
        return CanTarget({"interface": interface, "channel": channel})
    try:
        kwargs = parse_can_spec(rest)
    except CanLinkError as exc:
        raise HilError(f"target {spec!r}: {exc}") from None
    node = kwargs.pop("node", 1)
    return CanTarget(kwargs, node)


def parse_target(spec: str) -> Target:
    """A target from its command-line form (TARGET_FORMS). HilError for a malformed spec."""
    if not isinstance(spec, str) or not spec:
        raise HilError(f"target must be one of: {TARGET_FORMS}; got {spec!r}")
    kind, _, rest = spec.partition(":")
    if kind == "sitl" and not rest:
        return SitlTarget()
    if kind == "qemu" and not rest:
        return QemuTarget()
    if kind == "serial" and rest:
        device, _, baud = rest.partition(",")
        if baud and not baud.isdigit():
            raise HilError(f"target {spec!r}: baud must be a whole number, got {baud!r}")
        return SerialTarget(device, int(baud) if baud else 921600)
    if kind == "sitl-can" and not rest:
        return SitlCanTarget()
    if kind == "can" and spec.startswith("can:"):
        return _can_target(spec, rest)
    raise HilError(f"target must be one of: {TARGET_FORMS}; got {spec!r}")
