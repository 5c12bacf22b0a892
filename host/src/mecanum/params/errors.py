"""Exceptions of the parameter tools: every one a ValueError with one sentence."""

from __future__ import annotations

__all__ = ["ParamsError", "ParamRefused", "ParamFileError"]


class ParamsError(ValueError):
    """A parameter request could not be made or answered; the message says why."""


class ParamRefused(ParamsError):
    """The robot refused a PARAM_SET; ``code`` is the MEC_ERROR magnitude it gave (None when it
    gave none), ``kept`` the value it kept."""

    def __init__(self, message: str, code: int | None = None, kept: int | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.kept = kept


class ParamFileError(ParamsError):
    """A parameter file does not parse or holds a bad entry; the message names the file and
    the entry."""
