"""The identity check: the host refuses a robot whose protocol hash differs from its own."""

from __future__ import annotations

import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import definitions
from .errors import DecodeError, ProtocolMismatchError

__all__ = ["check_identity", "checkout_build_hash", "PROTOCOL_HASH_ERROR"]

PROTOCOL_HASH_ERROR = 708  # MEC_ERROR_PROTO_HASH


def check_identity(identity: Mapping[str, Any], host_hash32: int | None = None) -> str:
    """Checks the fields of a decoded MEC_IDENTITY. Returns the firmware version "a.b.c".

    Raises ProtocolMismatchError (code MEC_ERROR_PROTO_HASH) when the robot's protocol hash is
    not the host's, with the sentence of that error code and both hashes, and DecodeError when
    a field is missing.
    """
    try:
        robot = int(identity["protocol_hash"])
        version = f"{int(identity['version_major'])}.{int(identity['version_minor'])}.{int(identity['version_patch'])}"
    except KeyError as exc:
        raise DecodeError(f"MEC_IDENTITY misses field {exc.args[0]}") from None
    host = definitions.protocol_hash32() if host_hash32 is None else host_hash32
    if robot != host:
        raise ProtocolMismatchError(
            f"robot firmware {version} speaks protocol {robot:08x}, this host speaks {host:08x}: "
            + definitions.describe_error(PROTOCOL_HASH_ERROR),
            code=PROTOCOL_HASH_ERROR,
        )
    return version


def checkout_build_hash(root: str | Path) -> int | None:
    """The build hash that firmware built from the git checkout at ``root`` carries
    (MEC_BUILD_ID.build_hash, the image header's build_hash): the first 64 bits of its HEAD
    commit. None when ``root`` is not a git checkout or git is not installed (such a build
    carries 0)."""
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return int(out[:16], 16)
