"""cffi binding of the firmware core's host build (``build/host/libmeccore.so``).

The library is opened in cffi's ABI mode (``dlopen``). Its declarations are
generated at import time from the public headers (see :mod:`mecanum.fw._cdef`),
so the binding cannot drift from the C side: a header change is picked up by
the next import, and a mismatch shows up as a cffi error, not a silent wrong
layout.

Use::

    from mecanum.fw.core import load
    core = load()                 # CoreLibraryMissing if `make fw-lib` was not run
    core.ffi, core.lib            # the cffi objects
    core.macros["SOME_MACRO"]     # integer macros of the public headers

The library path can be overridden with the environment variable
``MECANUM_CORE_LIB`` (the ARM replay and other builds use the same headers).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cffi

from mecanum.fw._cdef import INCLUDE_DIR, header_cdef, header_macros

__all__ = ["Core", "CoreLibraryMissing", "LIB_PATH", "load"]

_ROOT = Path(__file__).resolve().parents[4]
LIB_PATH = _ROOT / "build" / "host" / "libmeccore.so"


class CoreLibraryMissing(FileNotFoundError):
    """The host build of the firmware core is not there: run ``make fw-lib``."""


@dataclass(frozen=True)
class Core:
    """The loaded core: cffi ``ffi`` and ``lib``, plus the headers' integer macros."""

    ffi: cffi.FFI
    lib: Any
    macros: dict[str, int] = field(default_factory=dict)
    path: Path = LIB_PATH

    def const(self, name: str) -> int:
        """Integer value of an enum constant or object-like macro of the public headers."""
        if name in self.macros:
            return self.macros[name]
        try:
            value = getattr(self.lib, name)
        except AttributeError:
            raise KeyError(f"{name} is neither a macro nor an enum constant of the core") from None
        if not isinstance(value, int):
            raise KeyError(f"{name} is not an integer constant of the core")
        return value


def library_path() -> Path:
    env = os.environ.get("MECANUM_CORE_LIB")
    return Path(env) if env else LIB_PATH


@functools.lru_cache(maxsize=4)
def _load(path: str, include_dir: str) -> Core:
    lib_path = Path(path)
    if not lib_path.is_file():
        raise CoreLibraryMissing(
            f"firmware core library not found at {lib_path}: run `make fw-lib` first"
        )
    ffi = cffi.FFI()
    ffi.cdef(header_cdef(Path(include_dir)))
    lib = ffi.dlopen(str(lib_path))
    return Core(ffi=ffi, lib=lib, macros=header_macros(Path(include_dir)), path=lib_path)


def load(path: Path | None = None, include_dir: Path = INCLUDE_DIR) -> Core:
    """Open the core's host build once per process (cached)."""
    return _load(str(path or library_path()), str(include_dir))
