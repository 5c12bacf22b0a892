"""The targets of the HIL scenarios behind one interface.

    sitl                          the firmware as a Linux process (build/sitl/mecanum-sitl),
                                  --lockstep: trajectories unpaced, everything else real time
    qemu                          the STM32F405 image in qemu-system-arm, closed over its USART
                                  by the host-side plant in lockstep (mecanum.hil.qemu)
    serial:DEVICE[,BAUD]          a robot on a serial port (default 921600 baud, the robot's)
    can:INTERFACE:CHANNEL         a robot on a CAN bus through python-can

``parse_target(spec)`` makes one (not started; HilError for a malformed spec); ``start()``
raises TargetUnavailable when the machine lacks what the target needs, with a sentence saying
what. Every started target gives ``address``, a pymavlink connection string for
mecanum.sitl.MavClient.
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

__all__ = ["Target", "SitlTarget", "QemuTarget", "SerialTarget", "CanTarget", "parse_target", "TARGET_HELP"]

TARGET_HELP = ("where the HIL scenarios run: sitl (default), qemu, serial:DEVICE[,BAUD] "
               "(e.g. serial:/dev/ttyACM0,921600) or can:INTERFACE:CHANNEL (e.g. can:socketcan:can0)")


class Target:
    """A robot the scenarios drive. Context manager: start() ... stop()."""

    name = "target"
    #: a plant closes the loop on the host and its per-tick record is available after stop()
    has_plant = False
    #: simulated time: the robot's clock is its tick count, a run is deterministic
    simulated = False

    @property
    def address(self) -> str:
        raise NotImplementedError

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
    """A robot on a CAN bus. The image's CAN adapter carries the trajectory upload and the
    identity only; commands, teleop and telemetry are MAVLink's, so the scenarios cannot run
    over CAN: start() says which part is missing (the interface, or the scenario transport)."""

    name = "can"

    def __init__(self, interface: str, channel: str) -> None:
        if not interface or not channel:
            raise HilError("can target: give an interface and a channel, e.g. can:socketcan:can0")
        self.interface = interface
        self.channel = channel

    def start(self) -> CanTarget:
        try:
            import can

            bus = can.Bus(interface=self.interface, channel=self.channel)
        except Exception as exc:  # python-can raises per backend: name the cause
            raise TargetUnavailable(f"cannot open CAN interface {self.interface} channel {self.channel}: "
                                    f"{type(exc).__name__}: {exc}") from None
        bus.shutdown()
        raise TargetUnavailable(f"CAN {self.interface}:{self.channel} is there, but the HIL scenarios need "
                                "commands, teleop and telemetry, which the firmware serves on MAVLink only "
                                "(its CAN adapter carries upload and identity): run them on serial")

    @property
    def address(self) -> str:
        raise HilError("the CAN target has no MAVLink address")


def parse_target(spec: str) -> Target:
    """A target from its command-line form (TARGET_HELP). HilError for a malformed spec."""
    if not isinstance(spec, str) or not spec:
        raise HilError(f"target must be one of: {TARGET_HELP}; got {spec!r}")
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
    if kind == "can" and rest:
        interface, sep, channel = rest.partition(":")
        if not sep:
            raise HilError(f"target {spec!r}: give can:INTERFACE:CHANNEL")
        return CanTarget(interface, channel)
    raise HilError(f"target must be one of: {TARGET_HELP}; got {spec!r}")
