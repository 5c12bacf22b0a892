"""The QEMU image in the foreground: ``mecanum qemu``.

Two ways to run ``build/stm32f4/qemu/mec_qemu.elf`` in ``qemu-system-arm -M netduinoplus2``,
both reached like SITL, with MAVLink on ``tcp:127.0.0.1:PORT``:

- with the plant (the default): mecanum.hil.qemu.LockstepServer closes the loop over USART1
  with the host-side plant, tick by tick (docs/hil.md); needs ``build/hil/libmecqemuplant.so``.
- without (``plant=False``): USART1 is QEMU's own TCP server
  (``-serial tcp:127.0.0.1:PORT,server=on,wait=off``); the image runs on its tick timer with
  the encoders at 0, which is enough for identity, parameters and commands
  (``mecanum firmware confirm``, tests).

``QemuProcess`` is the second as an API (start, address, stop); ``run_foreground`` is the
command. Errors are QemuError (a ValueError) with one sentence naming what is missing and the
``make`` target that builds it.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

__all__ = ["QemuError", "QemuProcess", "check_qemu_image", "default_image", "qemu_command", "run_foreground"]

QEMU_BOARD_ID = 2


class QemuError(ValueError):
    """The QEMU image cannot run here: no qemu-system-arm, no image, an image for another board,
    a port in use, or QEMU did not start. The message says which and what to do."""


def default_image() -> Path:
    """``$MECANUM_QEMU_ELF``, else the repository's ``build/stm32f4/qemu/mec_qemu.elf``."""
    from .hil.qemu import elf_path

    return elf_path()


def qemu_binary() -> str:
    """The path of qemu-system-arm, or QemuError saying which package provides it."""
    q = shutil.which("qemu-system-arm")
    if q is None:
        raise QemuError("qemu-system-arm is not installed (Debian package qemu-system-arm; make setup installs it)")
    return q


def check_qemu_image(image: str | os.PathLike | None) -> Path:
    """The image to run: an ELF whose header (CRC checked) says the QEMU board (id 2). QemuError
    when it is missing (naming `make firmware`), not an ELF, or built for another board."""
    from .image import ImageError, read_header

    p = Path(image) if image is not None else default_image()
    if not p.is_file():
        raise QemuError(f"no QEMU image at {p}: build it with 'make firmware'")
    if p.read_bytes()[:4] != b"\x7fELF":
        raise QemuError(f"{p}: QEMU loads the ELF image (mec_qemu.elf), not a .hex or .bin")
    try:
        hdr = read_header(p)
    except ImageError as exc:
        raise QemuError(str(exc)) from None
    if hdr["board_id"] != QEMU_BOARD_ID:
        raise QemuError(f"{p}: board {hdr['board']!r} (id {hdr['board_id']}) is not the QEMU image "
                        f"(qemu-netduinoplus2, id {QEMU_BOARD_ID}): the robot's image waits for clocks and "
                        "peripherals QEMU does not model; run build/stm32f4/qemu/mec_qemu.elf")
    return p


def _shown(p: Path) -> str:
    """p relative to the working directory when it lies below it (as a user typed it)."""
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(p)


def qemu_command(elf: str | os.PathLike, tcp_port: int, qemu: str = "qemu-system-arm") -> list[str]:
    """qemu-system-arm with the image and its USART1 (the machine's first serial port) as a TCP
    server on 127.0.0.1:tcp_port that does not wait for a client before running."""
    return [qemu, "-M", "netduinoplus2", "-display", "none", "-monitor", "none",
            "-serial", f"tcp:127.0.0.1:{tcp_port},server=on,wait=off", "-kernel", str(elf)]


def _port(tcp_port: int) -> int:
    from .sitl import find_free_port

    if isinstance(tcp_port, bool) or not isinstance(tcp_port, int) or not 0 <= tcp_port <= 65535:
        raise QemuError(f"tcp_port must be an int in [0, 65535] (0: a free one), got {tcp_port!r}")
    return find_free_port() if tcp_port == 0 else tcp_port


def _check_free(port: int) -> None:
    import socket

    with socket.socket() as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            raise QemuError(f"TCP port {port} is in use (another QEMU, SITL or ground station?): choose "
                            "another with --tcp PORT, or --tcp 0 for a free one") from None


class QemuProcess:
    """The QEMU image with its USART1 on TCP, no plant. ``start()`` returns once QEMU listens;
    ``address`` is the pymavlink address; ``stop()`` ends QEMU. Context manager."""

    def __init__(self, image: str | os.PathLike | None = None, tcp_port: int = 0) -> None:
        self.qemu = qemu_binary()
        self.elf = check_qemu_image(image)
        self.port = _port(tcp_port)
        self.proc: subprocess.Popen | None = None
        self._err = None

    @property
    def argv(self) -> list[str]:
        return qemu_command(self.elf, self.port, self.qemu)

    @property
    def address(self) -> str:
        return f"tcp:127.0.0.1:{self.port}"

    def start(self, timeout_s: float = 5.0, stdio=subprocess.DEVNULL) -> QemuProcess:
        from .sitl.process import SitlError, wait_listening

        import tempfile

        _check_free(self.port)
        # QEMU's complaints go to a file, not a pipe that nobody drains while it runs.
        self._err = tempfile.TemporaryFile() if stdio is subprocess.DEVNULL else None
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=stdio, stderr=self._err)
        try:
            wait_listening(self.port, timeout_s, proc=self.proc)
        except SitlError:
            rc = self.proc.poll()
            err = ""
            if rc is not None and self._err is not None:
                self._err.seek(0)
                err = self._err.read().decode(errors="replace").strip()
            self.stop()
            how = (f"exited with status {rc} before listening on {self.address}" if rc is not None else
                   f"did not listen on {self.address} within {timeout_s:g} s")
            raise QemuError(f"QEMU {how} ({' '.join(self.argv)}){': ' + err if err else ''}") from None
        return self

    def stop(self) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._err is not None:
            self._err.close()
            self._err = None
        rc = self.proc.returncode
        self.proc = None
        return rc

    def __enter__(self) -> QemuProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def run_foreground(image: str | os.PathLike | None = None, tcp_port: int = 5760, plant: bool = True,
                   out: Callable[[str], None] = print) -> int:
    """``mecanum qemu``: runs the image until Ctrl-C (SIGINT) or SIGTERM, printing the address
    to connect to first and a closing line at the end. Returns 0 when stopped so, 2 when QEMU
    ended by itself. QemuError (before anything runs) for what is missing."""
    qemu = qemu_binary()
    elf = check_qemu_image(image)
    if plant:
        from .hil.plant import library_path

        if not library_path().is_file():
            raise QemuError(f"no plant library at {library_path()}: build it with 'make hil-plant' "
                            "(or run without the plant: --no-plant)")
    port = _port(tcp_port)
    _check_free(port)
    if plant:
        return _run_lockstep(elf, port, qemu, out)
    q = QemuProcess(elf, port)
    # QEMU's own messages go to this terminal; nothing waits in a pipe when Ctrl-C ends the tool.
    q.start(stdio=None)
    shown = qemu_command(_shown(elf), port, Path(q.qemu).name)
    out(f"QEMU ({' '.join(shown)}) listening: connect with --connect {q.address}; Ctrl-C stops it")
    stopped = {"by_user": False}

    def on_term(*_: object) -> None:
        stopped["by_user"] = True
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        assert q.proc is not None
        q.proc.wait()
    except KeyboardInterrupt:
        stopped["by_user"] = True
    finally:
        signal.signal(signal.SIGTERM, old)
        rc = q.stop()
    if stopped["by_user"]:
        out("QEMU stopped")
        return 0
    print(f"mecanum qemu: QEMU exited by itself (status {rc})", file=sys.stderr)
    return 2


def _run_lockstep(elf: Path, port: int, qemu: str, out: Callable[[str], None]) -> int:
    from .hil import HilError
    from .hil.qemu import LockstepServer

    try:
        srv = LockstepServer(port, elf, qemu=qemu)
    except HilError as exc:
        raise QemuError(str(exc)) from None
    by_user = {"stop": False}

    def stop(*_: object) -> None:
        by_user["stop"] = True
        srv.stop()

    old_int = signal.signal(signal.SIGINT, stop)
    old_term = signal.signal(signal.SIGTERM, stop)
    out(f"QEMU ({_shown(elf)}) with the host-side plant in lockstep listening: connect with --connect "
        f"tcp:127.0.0.1:{port}; Ctrl-C stops it")
    t0 = time.monotonic()
    try:
        srv.serve()
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        srv.close()
    wall = time.monotonic() - t0
    sim = srv.tick * srv.plant.period_us * 1e-6
    out(f"QEMU stopped: {srv.tick} plant ticks, {sim:.3f} s simulated in {wall:.3f} s")
    if by_user["stop"]:
        return 0
    print("mecanum qemu: QEMU exited by itself", file=sys.stderr)
    return 2
