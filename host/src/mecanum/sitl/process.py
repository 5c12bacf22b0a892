"""Start, watch and stop a SITL process."""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import time
from pathlib import Path

__all__ = ["SitlError", "SitlProcess", "binary_path", "find_free_port", "wait_listening"]


class SitlError(ValueError):
    """A SITL process could not be started or did not come up; the message says why."""


def binary_path() -> Path:
    """``$MECANUM_SITL_BIN``, else the repository's ``build/sitl/mecanum-sitl``."""
    env = os.environ.get("MECANUM_SITL_BIN")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[4] / "build" / "sitl" / "mecanum-sitl"


def find_free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on now (the kernel's choice; another process may take it
    before it is used, which ``SitlProcess.start`` reports as a start failure)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _check_port(name: str, port: int) -> int:
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise SitlError(f"{name} must be an int in [1, 65535], got {port!r}")
    return port


def wait_listening(port: int, timeout_s: float = 5.0, host: str = "127.0.0.1",
                   proc: subprocess.Popen | None = None) -> None:
    """Returns once something accepts TCP connections on host:port; raises SitlError after
    timeout_s, or at once when proc has exited. The probe connection is closed immediately
    (SITL serves one client and the next connection replaces it)."""
    _check_port("port", port)
    if not timeout_s > 0:
        raise SitlError(f"timeout_s must be > 0, got {timeout_s!r}")
    deadline = time.monotonic() + timeout_s
    while True:
        if proc is not None and proc.poll() is not None:
            raise SitlError(f"the SITL process exited with status {proc.returncode} before listening on {port}")
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise SitlError(f"nothing listens on {host}:{port} after {timeout_s} s") from None
            time.sleep(0.02)


class SitlProcess:
    """One SITL process. Use as a context manager, or call start() and stop().

    Args:
        tcp_port: TCP port to listen on (default: a free one).
        udp_port: UDP port (default: none).
        speedup: simulated seconds per wall second (1: real time); ``lockstep=True`` runs as fast
            as possible instead.
        duration_s: exit after this much simulated time (None: run until stopped).
        extra_args: further command-line options (docs/sitl.md).
        binary: the program (default: binary_path()).
    """

    def __init__(self, tcp_port: int | None = None, udp_port: int | None = None, *, speedup: float = 1.0,
                 lockstep: bool = False, duration_s: float | None = None, extra_args: list[str] | None = None,
                 binary: Path | None = None) -> None:
        self.tcp_port = _check_port("tcp_port", tcp_port) if tcp_port is not None else find_free_port()
        self.udp_port = _check_port("udp_port", udp_port) if udp_port is not None else None
        if isinstance(speedup, bool) or not isinstance(speedup, (int, float)) or not 0 < speedup <= 1e6:
            raise SitlError(f"speedup must be a number in (0, 1e6], got {speedup!r}")
        if duration_s is not None and not (isinstance(duration_s, (int, float)) and duration_s > 0):
            raise SitlError(f"duration_s must be > 0 or None, got {duration_s!r}")
        self.binary = Path(binary) if binary is not None else binary_path()
        args = [str(self.binary), "--tcp", str(self.tcp_port)]
        if self.udp_port is not None:
            args += ["--udp", str(self.udp_port)]
        args += ["--lockstep"] if lockstep else ["--speedup", repr(float(speedup))]
        if duration_s is not None:
            args += ["--duration", repr(float(duration_s))]
        self.args = args + list(extra_args or [])
        self.proc: subprocess.Popen | None = None
        self.output = ""

    @property
    def address(self) -> str:
        """The pymavlink connection string of the TCP link."""
        return f"tcp:127.0.0.1:{self.tcp_port}"

    def start(self, timeout_s: float = 5.0) -> SitlProcess:
        if not self.binary.is_file():
            raise SitlError(f"no SITL program at {self.binary}: build it with 'make sitl-bin'")
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        # The banner comes only after the sockets are bound: a port taken by another process
        # must not pass for this one listening.
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        banner = self.proc.stdout.readline() if ready else ""
        if not banner.startswith("sitl: tcp"):
            self.output = banner
            self.stop()
            raise SitlError(f"SITL did not start ({' '.join(self.args)}): {self.output.strip()}")
        self.output = banner
        try:
            wait_listening(self.tcp_port, timeout_s, proc=self.proc)
        except SitlError:
            self.stop()
            raise SitlError(f"SITL did not start ({' '.join(self.args)}): {self.output.strip()}") from None
        return self

    def stop(self, timeout_s: float = 5.0) -> int:
        """Stops the process (SIGTERM, then SIGKILL after timeout_s); returns its exit status."""
        if self.proc is None:
            return 0
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        out, _ = self.proc.communicate()
        self.output += out or ""
        return int(self.proc.returncode)

    def __enter__(self) -> SitlProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
