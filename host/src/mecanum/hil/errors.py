"""Errors of the hardware-in-the-loop tools."""

from __future__ import annotations

__all__ = ["HilError", "TargetUnavailable"]


class HilError(ValueError):
    """A HIL tool was given a bad value or could not do its work; the message says why."""


class TargetUnavailable(HilError):
    """The target needs something this machine does not have (a serial port, a CAN interface,
    QEMU); the message says what is missing."""
