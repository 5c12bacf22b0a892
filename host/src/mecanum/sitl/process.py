"""Start, watch and stop a SITL process, configured from a robot profile.

``python -m mecanum.sitl.process --profile kit-100mm [options of mecanum-sitl]`` is the
``mecanum-sitl`` command for a profile: the profile's robot becomes the simulated robot (the
plant) and the firmware's parameters (when its emulated flash holds none), so that SITL is the
robot the host tools believe they drive. docs/sitl.md lists the options.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import time
from pathlib import Path

__all__ = ["SitlError", "SitlProcess", "binary_path", "find_free_port", "wait_listening", "profile_params",
           "profile_args", "main"]


class SitlError(ValueError):
    """A SITL process could not be started or did not come up; the message says why."""


def binary_path() -> Path:
    """``$MECANUM_SITL_BIN``, else the repository's ``build/sitl/mecanum-sitl``."""
    env = os.environ.get("MECANUM_SITL_BIN")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[4] / "build" / "sitl" / "mecanum-sitl"


def profile_params(profile: str | os.PathLike) -> dict[str, int]:
    """The firmware's robot parameters (table name -> value in its integer unit) of a robot
    profile (name or path), through the parameter table of the core's host build
    (``build/host/libmeccore.so``, ``make fw-lib``). Fields the profile does not determine
    (gains, counter width, odometry mode) take the table's defaults.

    Raises SitlError (profile missing or malformed, a value outside its parameter's range, or
    no core library)."""
    from mecanum.fw.core import CoreLibraryMissing, load
    from mecanum.fw.params import params_by_name, robot_to_params
    from mecanum.profiles import load_robot

    try:
        robot = load_robot(profile)
    except (ValueError, OSError) as exc:
        raise SitlError(f"profile {profile}: {exc}") from None
    try:
        core = load()
    except CoreLibraryMissing as exc:
        raise SitlError(f"profile {profile}: {exc}") from None
    except Exception as exc:  # the binding parses the headers: name the cause, not a traceback
        raise SitlError(f"profile {profile}: the core's binding cannot be loaded "
                        f"({type(exc).__name__}: {str(exc).splitlines()[0]})") from None
    try:
        return params_by_name(core, robot_to_params(core, robot))
    except ValueError as exc:
        raise SitlError(f"profile {profile}: {exc}") from None


def profile_args(profile: str | os.PathLike | None = None, params: dict[str, int] | None = None) -> list[str]:
    """``--param NAME=VALUE`` options for the profile's parameters, then for ``params`` (robot
    or application parameters by name, which override the profile's)."""
    values: dict[str, int] = dict(profile_params(profile)) if profile is not None else {}
    for name, value in (params or {}).items():
        if not isinstance(name, str) or not 1 <= len(name) <= 16:
            raise SitlError(f"params: parameter name must have 1 .. 16 characters, got {name!r}")
        if isinstance(value, bool) or not isinstance(value, int) or not -2**31 <= value < 2**31:
            raise SitlError(f"params: {name} must be an int32, got {value!r}")
        values[name] = value
    out: list[str] = []
    for name, value in values.items():
        out += ["--param", f"{name}={value}"]
    return out


def find_free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on now (the kernel's choice; another process may take it
    before it is used: ``SitlProcess.start`` then chooses another, up to
    ``SitlProcess.PORT_ATTEMPTS`` times, for a port it chose itself)."""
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
        tcp_port: TCP port to listen on (default: a free one, chosen again at start if another
            process took it meanwhile; a port given here that is taken is a start failure).
        udp_port: UDP port (default: none).
        speedup: simulated seconds per wall second (1: real time); ``lockstep=True`` runs as fast
            as possible instead.
        duration_s: exit after this much simulated time (None: run until stopped).
        extra_args: further command-line options (docs/sitl.md).
        binary: the program (default: binary_path()).
        profile: robot profile (name or path) the simulated robot and the firmware's parameters
            come from (None: the parameter table's defaults).
        params: parameters by name (robot or application) set over the profile's.
        flash: the emulated flash file; parameters saved there survive a restart with the same
            file (None: flash in RAM, lost at exit).
        faults: plant fault schedule, ``--fault`` specifications (docs/sitl.md).
        inject: accept MAV_CMD_INJECT_FAILURE (``--inject``).
    """

    def __init__(self, tcp_port: int | None = None, udp_port: int | None = None, *, speedup: float = 1.0,
                 lockstep: bool = False, duration_s: float | None = None, extra_args: list[str] | None = None,
                 binary: Path | None = None, profile: str | os.PathLike | None = None,
                 params: dict[str, int] | None = None, flash: str | os.PathLike | None = None,
                 faults: list[str] | None = None, inject: bool = False) -> None:
        self.tcp_port = _check_port("tcp_port", tcp_port) if tcp_port is not None else find_free_port()
        # A port of our own choosing can be taken by another process before SITL binds it;
        # start() then tries another one.
        self._port_chosen = tcp_port is None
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
        args += profile_args(profile, params)
        self.profile = profile
        self.flash = Path(flash) if flash is not None else None
        if self.flash is not None:
            args += ["--flash", str(self.flash)]
        for spec in faults or []:
            if not isinstance(spec, str) or not spec:
                raise SitlError(f"faults: each fault is a --fault specification string, got {spec!r}")
            args += ["--fault", spec]
        if inject:
            args += ["--inject"]
        self.args = args + list(extra_args or [])
        self.proc: subprocess.Popen | None = None
        self.output = ""

    @property
    def storage(self) -> str:
        """What the firmware found in its flash at start: ``ok``, ``blank``, ``corrupt``,
        ``refused`` (a stored robot the firmware refuses) or ``none`` (no flash file)."""
        parts = self.output.split()
        return parts[parts.index("storage") + 1] if "storage" in parts else "none"

    @property
    def address(self) -> str:
        """The pymavlink connection string of the TCP link."""
        return f"tcp:127.0.0.1:{self.tcp_port}"

    #: starts tried with a freshly chosen port when the chosen one was taken meanwhile
    PORT_ATTEMPTS = 3

    def start(self, timeout_s: float = 5.0) -> SitlProcess:
        """Starts the process and returns once it listens; SitlError saying why otherwise."""
        if not self.binary.is_file():
            raise SitlError(f"no SITL program at {self.binary}: build it with 'make sitl-bin'")
        for attempt in range(1, self.PORT_ATTEMPTS + 1):
            try:
                return self._start_once(timeout_s)
            except SitlError:
                taken = "cannot listen on tcp:" in self.output
                if not (self._port_chosen and taken) or attempt == self.PORT_ATTEMPTS:
                    raise
                self.tcp_port = find_free_port()
                self.args[self.args.index("--tcp") + 1] = str(self.tcp_port)
        raise AssertionError("unreachable")

    def _start_once(self, timeout_s: float) -> SitlProcess:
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

    def kill(self) -> int:
        """Ends the process at once (SIGKILL: a reset or a power cut, nothing saved on the way
        out); returns its exit status."""
        if self.proc is None:
            return 0
        if self.proc.poll() is None:
            self.proc.kill()
        return self._collect()

    def _collect(self) -> int:
        """Waits for the exited process and adds what it printed to output (once)."""
        if self.proc.stdout is not None and not self.proc.stdout.closed:
            out, _ = self.proc.communicate()
            self.output += out or ""
        else:
            self.proc.wait()
        return int(self.proc.returncode)

    def wait(self, timeout_s: float) -> int:
        """Waits for the process to exit by itself (``--duration``, a power cut); returns its
        status. Raises SitlError when it still runs after timeout_s."""
        if self.proc is None:
            raise SitlError("the SITL process was not started")
        try:
            self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise SitlError(f"the SITL process still runs after {timeout_s} s") from None
        return self._collect()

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
        return self._collect()

    def __enter__(self) -> SitlProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def main(argv: list[str] | None = None) -> int:
    """``mecanum-sitl --profile NAME|PATH [--set NAME=VALUE]... [options of the program]``: runs
    the SITL program for a robot profile in the foreground; returns its exit status."""
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="mecanum-sitl", description=__doc__.splitlines()[0],
                                 epilog="Every other option goes to build/sitl/mecanum-sitl (docs/sitl.md).")
    ap.add_argument("--profile", help="robot profile name (shared/profiles/) or YAML path")
    ap.add_argument("--binary", type=Path, default=None, help="the SITL program (default: build/sitl/mecanum-sitl)")
    args, rest = ap.parse_known_args(argv)
    binary = args.binary or binary_path()
    try:
        if not binary.is_file():
            raise SitlError(f"no SITL program at {binary}: build it with 'make sitl-bin'")
        cmd = [str(binary)] + (profile_args(args.profile) if args.profile else []) + rest
    except SitlError as exc:
        print(f"mecanum-sitl: {exc}", file=sys.stderr)
        return 2
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
