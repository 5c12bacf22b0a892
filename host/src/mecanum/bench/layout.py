"""C struct layouts of the 32-bit ARM build, from the host's cffi declarations.

The host build of the core (x86-64 or AArch64, through cffi) and its Cortex-M build share
their headers but not their ABI: pointers and ``long`` are 8 bytes on the host and 4 on ARM,
and arm-none-eabi-gcc uses the AAPCS "variable-size enums" (an enum type is the smallest of
1, 2 or 4 bytes that holds its values). This module lays a cffi type out the way AAPCS does
(natural alignment, 8 for 64-bit integers and doubles, structs aligned to their widest
member and padded to a multiple of it) so that values can be moved between a host cdata
object and emulated ARM memory field by field, and compared as whole structs.

Values are nested Python objects: a struct is a dict by field name, an array a list, an
integer an int (``_Bool`` a bool), a float a float, a plain ``char`` a 1-byte ``bytes`` (it
is unsigned on ARM, signed on x86: the bytes are what both sides share) and a pointer the
integer address it holds on the side it was read from (the caller maps host pointers to ARM
addresses, see ``pointer`` arguments).
"""

from __future__ import annotations

import struct
from typing import Any, Callable

__all__ = ["ArmLayout", "LayoutError", "host_value"]


class LayoutError(ValueError):
    """A type that has no ARM layout here (bit-fields, unions of unknown size, functions)."""


# cffi primitive name -> (size, struct format char) on 32-bit ARM (AAPCS).
_PRIMITIVES: dict[str, tuple[int, str]] = {
    # plain char is unsigned on ARM; cffi gives it as a 1-byte bytes object on both sides
    "char": (1, "c"), "signed char": (1, "b"), "unsigned char": (1, "B"), "_Bool": (1, "?"),
    "int8_t": (1, "b"), "uint8_t": (1, "B"),
    "short": (2, "h"), "unsigned short": (2, "H"), "int16_t": (2, "h"), "uint16_t": (2, "H"),
    "int": (4, "i"), "unsigned int": (4, "I"), "long": (4, "i"), "unsigned long": (4, "I"),
    "int32_t": (4, "i"), "uint32_t": (4, "I"), "size_t": (4, "I"), "ssize_t": (4, "i"),
    "intptr_t": (4, "i"), "uintptr_t": (4, "I"), "ptrdiff_t": (4, "i"),
    "long long": (8, "q"), "unsigned long long": (8, "Q"),
    "int64_t": (8, "q"), "uint64_t": (8, "Q"),
    "float": (4, "f"), "double": (8, "d"),
}


def _enum_format(ctype: Any) -> tuple[int, str]:
    values = list(ctype.elements) or [0]
    lo, hi = min(values), max(values)
    if lo >= 0:
        for size, ch in ((1, "B"), (2, "H"), (4, "I")):
            if hi < 1 << (8 * size):
                return size, ch
    for size, ch in ((1, "b"), (2, "h"), (4, "i")):
        if -(1 << (8 * size - 1)) <= lo and hi < 1 << (8 * size - 1):
            return size, ch
    raise LayoutError(f"enum {ctype.cname}: values do not fit 32 bits")


class ArmLayout:
    """Sizes, alignments and (de)serialisation of cffi types for 32-bit ARM."""

    def __init__(self, ffi: Any) -> None:
        self.ffi = ffi
        self._cache: dict[Any, tuple[int, int]] = {}

    def _ctype(self, t: Any) -> Any:
        return self.ffi.typeof(t) if isinstance(t, str) else t

    def size_align(self, t: Any) -> tuple[int, int]:
        ctype = self._ctype(t)
        if ctype in self._cache:
            return self._cache[ctype]
        kind = ctype.kind
        if kind == "primitive":
            if ctype.cname not in _PRIMITIVES:
                raise LayoutError(f"type {ctype.cname}: no ARM size known")
            size = _PRIMITIVES[ctype.cname][0]
            result = (size, size)
        elif kind == "enum":
            size = _enum_format(ctype)[0]
            result = (size, size)
        elif kind in ("pointer", "function"):  # cffi types a function pointer as "function"
            result = (4, 4)
        elif kind == "array":
            if ctype.length is None:
                raise LayoutError(f"type {ctype.cname}: array of unknown length")
            isize, ialign = self.size_align(ctype.item)
            result = (isize * ctype.length, ialign)
        elif kind in ("struct", "union"):
            if ctype.fields is None:
                raise LayoutError(f"type {ctype.cname}: opaque")
            offset, align, size = 0, 1, 0
            for name, fld in ctype.fields:
                if fld.bitsize != -1:
                    raise LayoutError(f"{ctype.cname}.{name}: bit-fields are not supported")
                fsize, falign = self.size_align(fld.type)
                align = max(align, falign)
                if kind == "struct":
                    offset = (offset + falign - 1) // falign * falign + fsize
                else:
                    size = max(size, fsize)
            total = offset if kind == "struct" else size
            result = ((total + align - 1) // align * align, align)
        else:
            raise LayoutError(f"type {ctype.cname}: kind {kind} has no data layout")
        self._cache[ctype] = result
        return result

    def sizeof(self, t: Any) -> int:
        return self.size_align(t)[0]

    def offsets(self, t: Any) -> dict[str, int]:
        """Byte offset of each field of a struct type."""
        ctype = self._ctype(t)
        if ctype.kind != "struct":
            raise LayoutError(f"type {ctype.cname}: not a struct")
        out, offset = {}, 0
        for name, fld in ctype.fields:
            fsize, falign = self.size_align(fld.type)
            offset = (offset + falign - 1) // falign * falign
            out[name] = offset
            offset += fsize
        return out

    # ---- host value -> ARM bytes ----------------------------------------------------------
    def encode(self, t: Any, value: Any,
               pointer: Callable[[Any], int] | None = None) -> bytes:
        """ARM bytes of ``value`` (a cdata of type ``t`` or a nested Python value).

        ``pointer`` maps each pointer field's value (host cdata) to the ARM address to store;
        without it, pointers must already be ints or NULL.
        """
        ctype = self._ctype(t)
        buf = bytearray(self.sizeof(ctype))
        self._encode_into(ctype, value, buf, 0, pointer)
        return bytes(buf)

    def _encode_into(self, ctype: Any, value: Any, buf: bytearray, at: int,
                     pointer: Callable[[Any], int] | None) -> None:
        kind = ctype.kind
        if kind == "primitive":
            size, ch = _PRIMITIVES[ctype.cname]
            if ch == "c":
                v: Any = value if isinstance(value, bytes) else bytes([int(value) & 0xFF])
            elif ch == "?":
                v = bool(value)
            else:
                v = float(value) if ch in "fd" else int(value)
            struct.pack_into("<" + ch, buf, at, v)
        elif kind == "enum":
            _, ch = _enum_format(ctype)
            struct.pack_into("<" + ch, buf, at, int(value))
        elif kind in ("pointer", "function"):
            if pointer is not None and not isinstance(value, int):
                addr = pointer(value)
            elif isinstance(value, int):
                addr = value
            elif value == self.ffi.NULL:
                addr = 0
            else:
                raise LayoutError(f"pointer of type {ctype.cname}: no ARM address given")
            struct.pack_into("<I", buf, at, addr)
        elif kind == "array":
            isize = self.sizeof(ctype.item)
            for i in range(ctype.length):
                self._encode_into(ctype.item, value[i], buf, at + i * isize, pointer)
        elif kind == "struct":
            offs = self.offsets(ctype)
            for name, fld in ctype.fields:
                v = value[name] if isinstance(value, dict) else getattr(value, name)
                self._encode_into(fld.type, v, buf, at + offs[name], pointer)
        else:
            raise LayoutError(f"type {ctype.cname}: cannot encode kind {kind}")

    # ---- ARM bytes -> value ---------------------------------------------------------------
    def decode(self, t: Any, data: bytes) -> Any:
        """Nested Python value of the ARM bytes ``data`` of type ``t``."""
        ctype = self._ctype(t)
        if len(data) < self.sizeof(ctype):
            raise LayoutError(f"type {ctype.cname}: {len(data)} bytes, need {self.sizeof(ctype)}")
        return self._decode_at(ctype, data, 0)

    def _decode_at(self, ctype: Any, data: bytes, at: int) -> Any:
        kind = ctype.kind
        if kind == "primitive":
            _, ch = _PRIMITIVES[ctype.cname]
            return struct.unpack_from("<" + ch, data, at)[0]
        if kind == "enum":
            return struct.unpack_from("<" + _enum_format(ctype)[1], data, at)[0]
        if kind in ("pointer", "function"):
            return struct.unpack_from("<I", data, at)[0]
        if kind == "array":
            isize = self.sizeof(ctype.item)
            return [self._decode_at(ctype.item, data, at + i * isize) for i in range(ctype.length)]
        if kind == "struct":
            offs = self.offsets(ctype)
            return {name: self._decode_at(fld.type, data, at + offs[name])
                    for name, fld in ctype.fields}
        raise LayoutError(f"type {ctype.cname}: cannot decode kind {kind}")


def host_value(ffi: Any, t: Any, cdata: Any, pointer: Callable[[Any], int] | None = None) -> Any:
    """Nested Python value of a host cdata of type ``t`` (pointers through ``pointer``)."""
    ctype = ffi.typeof(t) if isinstance(t, str) else t
    kind = ctype.kind
    if kind in ("primitive", "enum"):
        return cdata if isinstance(cdata, (int, float, bytes)) else int(cdata)
    if kind in ("pointer", "function"):
        if pointer is not None:
            return pointer(cdata)
        return int(ffi.cast("uintptr_t", cdata))
    if kind == "array":
        return [host_value(ffi, ctype.item, cdata[i], pointer) for i in range(ctype.length)]
    if kind == "struct":
        return {name: host_value(ffi, fld.type, getattr(cdata, name), pointer)
                for name, fld in ctype.fields}
    raise LayoutError(f"type {ctype.cname}: cannot read kind {kind}")
