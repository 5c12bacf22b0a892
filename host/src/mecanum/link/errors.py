"""Exceptions of the protocol layer.

Every refusal is a ``ValueError`` subclass whose message names the parameter or message that is
wrong; ``code`` is the stable protocol error code (enum ``MEC_ERROR`` magnitude) when one applies.
"""

from __future__ import annotations

__all__ = ["LinkError", "EncodeError", "DecodeError", "ProtocolMismatchError", "DefinitionError"]


class LinkError(ValueError):
    """Base class of every protocol-layer refusal."""

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(message)
        self.code = code


class DefinitionError(LinkError):
    """The protocol definition files are missing or inconsistent."""


class EncodeError(LinkError):
    """A message could not be encoded: unknown name, missing field or value out of range."""


class DecodeError(LinkError):
    """Bytes or a frame could not be decoded: unknown id, wrong length, bad checksum."""


class ProtocolMismatchError(LinkError):
    """The robot's protocol hash differs from the host's definitions."""
