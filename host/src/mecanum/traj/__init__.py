"""Trajectory tools (docs/trajectories.md): generators, waypoints and expressions; cutting into
the firmware's quintic Hermite segments; feasibility against a robot's limits and uniform time
scaling; the trajectory file; a preview picture.

The API the command line (``mecanum traj``) is built on; scripts can use it directly.
"""

from .errors import ExpressionError, SegmentError, TrajError, TrajFileError, WaypointError
from .expr import from_expressions, parse_expression
from .feasibility import FeasibilityReport, Limits, QuantityReport, check, time_scale
from .fileformat import TrajectoryFile, read, write
from .generators import (circle, figure_eight, lemniscate, line, piecewise, ramped, rotation,
                         strafing_polygon)
from .scaling import FitResult, fit, scale_records
from .segments import SegmentedTrajectory, Tolerance, cut, hermite_trajectory
from .waypoints import from_waypoints, parse_waypoints, read_waypoints

__all__ = [
    "TrajError", "WaypointError", "ExpressionError", "SegmentError", "TrajFileError",
    "line", "circle", "figure_eight", "lemniscate", "strafing_polygon", "rotation", "piecewise", "ramped",
    "from_waypoints", "parse_waypoints", "read_waypoints", "from_expressions", "parse_expression",
    "Tolerance", "SegmentedTrajectory", "cut", "hermite_trajectory",
    "Limits", "QuantityReport", "FeasibilityReport", "check", "time_scale",
    "FitResult", "fit", "scale_records", "TrajectoryFile", "read", "write",
]
