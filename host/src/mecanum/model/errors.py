"""Exceptions of the reference model.

Every refusal is a ``ValueError`` subclass whose message names the parameter
that is wrong and why, so a caller can show it to a person unchanged.
"""

from __future__ import annotations

__all__ = ["ModelError", "GeometryError", "MotorError", "InputError"]


class ModelError(ValueError):
    """Base class of every error the reference model raises for bad input."""


class GeometryError(ModelError):
    """The robot's geometry or inertial parameters make the model singular or meaningless."""


class MotorError(ModelError):
    """The motor's datasheet values are inconsistent or out of range."""


class InputError(ModelError):
    """An argument (state, wheel choice, time grid, ...) is malformed."""
