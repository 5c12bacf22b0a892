"""Conversions between SI doubles and the core's fixed-point formats (mec_fix.h).

The fractional bits of every format are read from the header's ``enum mec_frac_bits``
(``MEC_FRAC_<NAME>``) through cffi's parser, so no number is copied here; the library
itself is not needed. Formats are named by the lower-case suffix: ``FORMATS["vel"]`` is
Q7.24 (``MEC_FRAC_VEL``), ``FORMATS["pos"]`` is the 64-bit Q31.32 position.

Encoding rounds to nearest and refuses values outside the format's range with
:class:`QRangeError` (a ``ValueError`` naming the quantity); decoding is exact.
Binary angles (one turn = 2^32) have their own pair, :func:`rad_to_bangle` and
:func:`bangle_to_rad`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cffi
import numpy as np

from mecanum.fw._cdef import header_cdef

__all__ = ["QFormat", "QRangeError", "formats", "fmt", "to_q", "from_q",
           "rad_to_bangle", "bangle_to_rad", "TURN"]

#: Binary-angle units per turn (mec_bangle_t).
TURN = 2**32

# Storage width per format: mec_fix.h stores positions in int64_t and every other
# quantity in int32_t.
_WIDE = {"pos": 64}


class QRangeError(ValueError):
    """A value does not fit the fixed-point format it must be encoded in."""


@dataclass(frozen=True)
class QFormat:
    """A signed two's-complement fixed-point format: ``value * 2^frac_bits`` in ``bits`` bits."""

    name: str
    frac_bits: int
    bits: int = 32

    @property
    def lo(self) -> int:
        return -(1 << (self.bits - 1))

    @property
    def hi(self) -> int:
        return (1 << (self.bits - 1)) - 1

    @property
    def resolution(self) -> float:
        return 2.0 ** -self.frac_bits

    @property
    def max_value(self) -> float:
        return self.hi * self.resolution

    def encode(self, value, what: str | None = None):
        """Nearest code of ``value`` (scalar -> int, array -> int64 array).

        Raises QRangeError naming ``what`` (or the format) when a value is out of range or
        not finite.
        """
        label = what or f"value in Q{self.bits - 1 - self.frac_bits}.{self.frac_bits} ({self.name})"
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise QRangeError(f"{label} = {value!r} is not finite")
        scaled = np.rint(arr * 2.0**self.frac_bits)
        if np.any(scaled < self.lo) or np.any(scaled > self.hi):
            bad = arr.flat[int(np.argmax(np.abs(arr)))]
            raise QRangeError(
                f"{label} = {bad!r} is outside the format's range "
                f"[{self.lo * self.resolution:g}, {self.max_value:g}]")
        if arr.ndim == 0:
            return int(scaled)
        return scaled.astype(np.int64)

    def decode(self, code):
        """The SI value of a code (int -> float, array -> float array)."""
        if np.ndim(code) == 0:
            return int(code) * self.resolution
        return np.asarray(code, dtype=np.int64) * self.resolution


@functools.lru_cache(maxsize=1)
def formats() -> dict[str, QFormat]:
    """Every format of mec_fix.h, keyed by the lower-case ``MEC_FRAC_`` suffix."""
    ffi = cffi.FFI()
    ffi.cdef(header_cdef())
    out: dict[str, QFormat] = {}
    enum = ffi.typeof("enum mec_frac_bits")
    for name, frac in enum.relements.items():
        key = name.removeprefix("MEC_FRAC_").lower()
        out[key] = QFormat(key, int(frac), _WIDE.get(key, 32))
    return out


def fmt(name: str) -> QFormat:
    """The format called ``name`` (``"vel"``, ``"rate"``, ``"volt"``, ...)."""
    try:
        return formats()[name]
    except KeyError:
        raise QRangeError(f"unknown fixed-point format {name!r}; known: {sorted(formats())}") from None


def to_q(value, name: str, what: str | None = None):
    """Encode ``value`` in the format ``name`` (see :meth:`QFormat.encode`)."""
    return fmt(name).encode(value, what)


def from_q(code, name: str):
    """Decode ``code`` from the format ``name``."""
    return fmt(name).decode(code)


def rad_to_bangle(rad):
    """Binary angle (uint32, 2^32 per turn) nearest to ``rad``; any finite angle wraps."""
    arr = np.asarray(rad, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise QRangeError(f"angle {rad!r} rad is not finite")
    # Reduce first so the product stays exact in a double for any input.
    turns = np.mod(arr / (2.0 * math.pi), 1.0)
    code = np.mod(np.rint(turns * TURN), TURN).astype(np.uint64)
    return int(code) if arr.ndim == 0 else code.astype(np.uint32)


def bangle_to_rad(angle):
    """Radians in [-pi, pi) of a binary angle (uint32)."""
    a = np.asarray(angle, dtype=np.int64) & (TURN - 1)
    signed = np.where(a >= TURN // 2, a - TURN, a)
    out = signed * (2.0 * math.pi / TURN)
    return float(out) if np.ndim(angle) == 0 else out
