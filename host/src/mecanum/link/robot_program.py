"""The robot program: the core's upload session and parameter service behind the C transport
adapters, built as a Linux process (``build/transport/gcc/mec_link_robot``, ``make proto-robot``).

It reads one command line at a time on stdin (``M <hex>`` a MAVLink frame, ``C <id> <hex>`` a
CAN frame, ``T <ms>`` the time, ``Q <id>`` a stored trajectory's status and CRC, ...) and
answers with zero or more lines followed by a line holding only ``.``. Its optional argument is
a MAVLink 2 signing key in hex. ``RobotProgram`` runs one such process for the protocol tests
and the upload benchmark (mecanum.link.bench).
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Sequence

__all__ = ["PROGRAM", "RobotProgram", "RobotProgramError"]

#: where ``make proto-robot`` builds the program
PROGRAM = Path(__file__).resolve().parents[4] / "build" / "transport" / "gcc" / "mec_link_robot"


class RobotProgramError(RuntimeError):
    """The robot program is missing, or ended before it finished an answer."""


class RobotProgram:
    """One robot program process, talked to line by line; a context manager that closes it.

    Not thread-safe: one caller sends at a time. The process lives until ``close``.
    """

    def __init__(self, path: Path = PROGRAM, args: Sequence[str] = ()) -> None:
        """Starts ``path`` with ``args``; RobotProgramError "<path> is missing: build it with
        `make proto-robot`" when there is no such file."""
        if not path.is_file():
            raise RobotProgramError(f"{path} is missing: build it with `make proto-robot`")
        self.path = path
        self.p = subprocess.Popen([str(path), *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  text=True)

    def send(self, line: str) -> list[str]:
        """Sends one command line and returns the answer's lines, without the closing ``.``.

        RobotProgramError naming the exit status when the program ends before the ``.``,
        instead of waiting for an answer that cannot come.
        """
        assert self.p.stdin and self.p.stdout
        try:
            self.p.stdin.write(line + "\n")
            self.p.stdin.flush()
        except BrokenPipeError:
            raise self._ended(line) from None
        out = []
        while True:
            raw = self.p.stdout.readline()
            if not raw:
                raise self._ended(line)
            text = raw.rstrip("\n")
            if text == ".":
                return out
            out.append(text)

    def _ended(self, line: str) -> RobotProgramError:
        status = self.p.wait(timeout=10)
        return RobotProgramError(f"{self.path} ended with exit status {status} before it answered {line[:40]!r}")

    def close(self) -> int:
        """Closes the program's input, waits (10 s at most) for it to end and returns its exit
        status (0: it ended cleanly); subprocess.TimeoutExpired if it does not end."""
        assert self.p.stdin
        try:
            self.p.stdin.close()
        except BrokenPipeError:     # it had already ended: its status says how
            pass
        return self.p.wait(timeout=10)

    def __enter__(self) -> RobotProgram:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
