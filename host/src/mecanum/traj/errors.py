"""Exceptions of the trajectory tools: each a ``ValueError`` whose message names the input."""

from __future__ import annotations

__all__ = ["TrajError", "WaypointError", "ExpressionError", "SegmentError", "TrajFileError"]


class TrajError(ValueError):
    """Base class of every refusal of the trajectory tools."""


class WaypointError(TrajError):
    """A waypoint CSV file that does not parse or does not describe a trajectory."""


class ExpressionError(TrajError):
    """An expression x(t), y(t) or psi(t) that does not parse or uses an unknown name."""


class SegmentError(TrajError):
    """A trajectory that cannot be cut into firmware segments within the tolerance."""


class TrajFileError(TrajError):
    """A trajectory file that does not parse or holds records the firmware would refuse."""
