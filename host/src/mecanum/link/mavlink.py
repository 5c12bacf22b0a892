"""MAVLink 2 encode/decode of the mecanum dialect with pymavlink.

The Python dialect module is generated with pymavlink's mavgen from ``shared/protocol/
mecanum.xml`` on first use, into ``$MECANUM_GEN_DIR`` (default: the repository's
``build/gen/python/``), named after the protocol hash so that a changed definition is
regenerated and never mixed with an old one. Nothing generated is committed.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path
from types import ModuleType
from typing import Any

from . import definitions, limits
from .errors import DecodeError, DefinitionError, EncodeError

__all__ = ["dialect", "dialect_enum", "dialect_messages", "message_fields", "MavlinkCodec", "FIELD_RANGES"]

_TYPE_RANGES = {
    "uint8_t": (0, 0xFF), "int8_t": (-0x80, 0x7F),
    "uint16_t": (0, 0xFFFF), "int16_t": (-0x8000, 0x7FFF),
    "uint32_t": (0, 0xFFFFFFFF), "int32_t": (-(1 << 31), (1 << 31) - 1),
    "uint64_t": (0, (1 << 64) - 1), "int64_t": (-(1 << 63), (1 << 63) - 1),
}
FIELD_RANGES = _TYPE_RANGES


def _gen_dir() -> Path:
    env = os.environ.get("MECANUM_GEN_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[4] / "build" / "gen" / "python"


def _generate(target: Path) -> None:
    import pymavlink
    from pymavlink.generator import mavgen

    defs = Path(pymavlink.__file__).parent / "dialects" / "v20"
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(defs / name, t / name)
        shutil.copy(definitions.xml_path(), t / "mecanum.xml")
        out = t / "out.py"
        opts = mavgen.Opts(str(out), wire_protocol=mavgen.mavparse.PROTOCOL_2_0, language="Python3",
                           validate=True)
        log = io.StringIO()
        with contextlib.redirect_stdout(log):
            ok = mavgen.mavgen(opts, [str(t / "mecanum.xml")])
        if not ok:
            raise DefinitionError(f"mavgen refused {definitions.xml_path()}:\n{log.getvalue()}")
        target.parent.mkdir(parents=True, exist_ok=True)
        # Atomic: concurrent test workers may generate the same module at the same time.
        fd, part = tempfile.mkstemp(dir=target.parent, suffix=".part")
        os.close(fd)
        shutil.copy(out, part)
        os.replace(part, target)


@lru_cache(maxsize=1)
def dialect() -> ModuleType:
    """The generated pymavlink module of the dialect (common.xml included)."""
    path = _gen_dir() / f"mecanum_{definitions.protocol_hash()[:16]}.py"
    if not path.is_file():
        _generate(path)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    if spec is None or spec.loader is None:
        raise DefinitionError(f"cannot import generated dialect {path}")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@lru_cache(maxsize=1)
def _xml_messages() -> dict[str, tuple[int, list[tuple[str, str, str | None]]]]:
    root = ET.parse(definitions.xml_path()).getroot()
    out = {}
    for m in root.iter("message"):
        out[m.get("name")] = (int(m.get("id")), [(f.get("name"), f.get("type"), f.get("enum"))
                                                 for f in m.iter("field")])
    return out


def message_fields(name: str) -> list[tuple[str, str, str | None]]:
    """(field, C type, enum or None) of a dialect message, in declaration order."""
    spec = _xml_messages().get(name)
    if spec is None:
        raise EncodeError(f"unknown message {name!r} (not in mecanum.xml)")
    return list(spec[1])


def dialect_enum(prefix: str) -> dict[str, int]:
    """Entry name -> value of the dialect enum whose entries start with ``prefix + "_"``
    (``dialect_enum("MEC_MODE")["MEC_MODE_IDLE"]``), without pymavlink's ``<ENUM>_ENUM_END``
    sentinel; empty for a prefix no enum has."""
    return {k: v for k, v in vars(dialect()).items()
            if k.startswith(prefix + "_") and isinstance(v, int) and not k.endswith("_ENUM_END")}


def dialect_messages() -> dict[str, int]:
    """Name -> message id of every message defined by mecanum.xml itself."""
    return {n: v[0] for n, v in _xml_messages().items()}


class MavlinkCodec:
    """Encodes and decodes MAVLink 2 frames of the dialect for one local system/component id.

    ``encode`` checks every value against its wire type, its enum (unless a bitmask) and the
    limits of the DBC's twin signal (shared/protocol/mecanum.dbc), and raises EncodeError
    naming the message and field; nothing is sent for a refused value.
    """

    def __init__(self, system_id: int = 255, component_id: int = 190, *,
                 secret_key: bytes | None = None, link_id: int = 0) -> None:
        """With ``secret_key`` (32 bytes), every frame is signed (MAVLink 2 signing, timestamps
        from the host clock) and ``decode`` refuses unsigned or wrongly signed frames."""
        for name, v in (("system_id", system_id), ("component_id", component_id), ("link_id", link_id)):
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 255:
                raise EncodeError(f"{name} must be an int in [0, 255], got {v!r}")
        if secret_key is not None and (not isinstance(secret_key, bytes) or len(secret_key) != 32):
            raise EncodeError("secret_key must be 32 bytes")
        self._mod = dialect()
        self._tx = self._mod.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._rx = self._mod.MAVLink(None)
        if secret_key is not None:
            # MAVLink's signing clock: units of 10 us since 2015-01-01 00:00 UTC.
            now = int((time.time() - 1420070400) * 100_000)
            self._tx.signing.secret_key = secret_key
            self._tx.signing.sign_outgoing = True
            self._tx.signing.link_id = link_id
            self._tx.signing.timestamp = now
            self._rx.signing.secret_key = secret_key
            self._rx.signing.timestamp = now
        self._enums = definitions.dialect_enums()

    def encode(self, name: str, fields: dict[str, Any], seq: int | None = None) -> bytes:
        spec = _xml_messages().get(name)
        if spec is None:
            raise EncodeError(f"unknown message {name!r} (not in mecanum.xml)")
        expected = {f for f, _, _ in spec[1]}
        missing = sorted(expected - set(fields))
        extra = sorted(set(fields) - expected)
        if missing or extra:
            raise EncodeError(f"{name}: missing fields {missing}, unknown fields {extra}")
        args = []
        for fname, ftype, enum in spec[1]:
            args.append(self._check(name, fname, ftype, enum, fields[fname]))
        msg = getattr(self._mod, f"MAVLink_{name.lower()}_message")(*args)
        if seq is not None:
            if isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq <= 255:
                raise EncodeError(f"seq must be an int in [0, 255], got {seq!r}")
            self._tx.seq = seq
        return bytes(msg.pack(self._tx))

    def _check(self, msg: str, field: str, ftype: str, enum: str | None, value: Any) -> int:
        if isinstance(value, bool) or not hasattr(value, "__index__"):
            raise EncodeError(f"{msg}.{field} must be an integer, got {value!r}")
        v = int(value.__index__())
        lo, hi = _TYPE_RANGES[ftype]
        lim = limits.signal_range(msg, field)
        if lim is not None:
            lo, hi = max(lo, lim[0]), min(hi, lim[1])
        if not lo <= v <= hi:
            raise EncodeError(f"{msg}.{field} = {v} outside [{lo}, {hi}]")
        if enum and enum in self._enums and enum != "MEC_FAULT":
            if v not in {e[0] for e in self._enums[enum].values()}:
                raise EncodeError(f"{msg}.{field} = {v} is not a value of enum {enum}")
        return v

    def decode(self, data: bytes) -> tuple[str, dict[str, Any]]:
        """Decodes exactly one frame; returns (message name, fields). DecodeError when the
        bytes are not one whole, valid MAVLink 2 frame of a known message."""
        try:
            msgs = self._rx.parse_buffer(bytes(data))
        except self._mod.MAVError as exc:
            self._reset_rx()
            raise DecodeError(f"bad MAVLink frame: {exc}") from None
        left = self._rx.buf_len()
        if not msgs or len(msgs) != 1 or left:
            self._reset_rx()
            raise DecodeError(f"expected one MAVLink frame in {len(data)} bytes, got {len(msgs or [])}"
                              + (f" and {left} bytes more" if left else ""))
        m = msgs[0]
        if m.get_type() == "BAD_DATA":
            self._reset_rx()
            raise DecodeError(f"bad MAVLink frame: {getattr(m, 'reason', 'unknown reason')}")
        d = m.to_dict()
        d.pop("mavpackettype", None)
        return m.get_type(), d

    def _reset_rx(self) -> None:
        """A fresh parser after a bad frame: pymavlink's keeps what it has buffered (a damaged
        start byte or length leaves it waiting for bytes that never come), and every good frame
        after it would fail too. The signing state (key, clock, replay streams) is kept."""
        signing = self._rx.signing
        self._rx = self._mod.MAVLink(None)
        self._rx.signing = signing

    def header(self, data: bytes) -> tuple[int, int, int]:
        """(seq, system id, component id) of the frame, after decode."""
        if len(data) < 10 or data[0] != 0xFD:
            raise DecodeError("not a MAVLink 2 frame")
        return data[4], data[5], data[6]
