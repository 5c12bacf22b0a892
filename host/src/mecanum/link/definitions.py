"""The protocol definition files and the hash of their canonical form.

The definitions live once, in the repository's ``shared/protocol/``: ``mecanum.xml`` (MAVLink 2
dialect, includes MAVLink's ``common.xml``) and ``mecanum.dbc`` (CAN database). The directory can
be overridden with ``MECANUM_PROTOCOL_DIR``.

Canonical form (what the protocol hash covers, see docs/protocol.md): one line per fact that
changes what travels on the wire, descriptions and comments excluded, the lines sorted and
joined with ``\\n``, encoded as UTF-8:

* ``mavlink include <file>`` for every ``<include>`` of the dialect;
* ``mavlink enum <ENUM> <ENTRY> <value>`` for every entry of the dialect's enums;
* ``mavlink message <id> <NAME> <type>:<field> ...`` with the fields in declaration order
  (``|`` marks where ``<extensions/>`` begins);
* ``can message <frame_id> <NAME> <length> <std|ext>``;
* ``can signal <MSG> <name> <start> <length> <le|be> <s|u> <scale> <offset> <min> <max> <unit>``;
* ``can choice <MSG> <signal> <value> <name>``.

The protocol hash is the SHA-256 of that text; ``protocol_hash32`` is its first four bytes read
big-endian, the value MEC_IDENTITY carries.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .errors import DefinitionError

__all__ = [
    "protocol_dir", "xml_path", "dbc_path", "canonical_form", "protocol_hash",
    "protocol_hash32", "ErrorCode", "error_codes", "describe_error", "dialect_enums",
]


def protocol_dir() -> Path:
    env = os.environ.get("MECANUM_PROTOCOL_DIR")
    if env:
        return Path(env)
    # host/src/mecanum/link/definitions.py -> repository root / shared / protocol
    return Path(__file__).resolve().parents[4] / "shared" / "protocol"


def xml_path() -> Path:
    return _existing(protocol_dir() / "mecanum.xml")


def dbc_path() -> Path:
    return _existing(protocol_dir() / "mecanum.dbc")


def _existing(path: Path) -> Path:
    if not path.is_file():
        raise DefinitionError(f"protocol definition file {path} not found (set MECANUM_PROTOCOL_DIR)")
    return path


def _xml_lines(path: Path) -> list[str]:
    root = ET.parse(path).getroot()
    lines = [f"mavlink include {inc.text.strip()}" for inc in root.findall("include")]
    for enum in root.iter("enum"):
        for entry in enum.iter("entry"):
            lines.append(f"mavlink enum {enum.get('name')} {entry.get('name')} {int(entry.get('value'), 0)}")
    for msg in root.iter("message"):
        parts = []
        for child in msg:
            if child.tag == "extensions":
                parts.append("|")
            elif child.tag == "field":
                parts.append(f"{child.get('type')}:{child.get('name')}")
        lines.append(f"mavlink message {int(msg.get('id'))} {msg.get('name')} " + " ".join(parts))
    return lines


def _dbc_lines(path: Path) -> list[str]:
    import cantools  # imported here so that the XML half works without cantools

    db = cantools.database.load_file(str(path), strict=True)
    lines = []
    for m in db.messages:
        lines.append(f"can message {m.frame_id} {m.name} {m.length} {'ext' if m.is_extended_frame else 'std'}")
        for s in m.signals:
            order = "le" if s.byte_order == "little_endian" else "be"
            lines.append(
                f"can signal {m.name} {s.name} {s.start} {s.length} {order} {'s' if s.is_signed else 'u'} "
                f"{s.scale!r} {s.offset!r} {s.minimum!r} {s.maximum!r} {s.unit or ''}"
            )
            for value, name in sorted((s.choices or {}).items()):
                lines.append(f"can choice {m.name} {s.name} {value} {name}")
    return lines


def canonical_form(xml: Path | None = None, dbc: Path | None = None) -> str:
    lines = _xml_lines(xml or xml_path()) + _dbc_lines(dbc or dbc_path())
    return "\n".join(sorted(lines)) + "\n"


@lru_cache(maxsize=8)
def _hash_for(xml: str, dbc: str, _content: bytes) -> str:
    return hashlib.sha256(canonical_form(Path(xml), Path(dbc)).encode("utf-8")).hexdigest()


def protocol_hash(xml: Path | None = None, dbc: Path | None = None) -> str:
    """SHA-256 (hex) of the canonical form of the two definition files."""
    x, d = Path(xml or xml_path()), Path(dbc or dbc_path())
    # The cache key includes a digest of the raw files, so an edited file is hashed again.
    content = hashlib.sha256(x.read_bytes() + b"\0" + d.read_bytes()).digest()
    return _hash_for(str(x), str(d), content)


def protocol_hash32(xml: Path | None = None, dbc: Path | None = None) -> int:
    """First 32 bits of :func:`protocol_hash`, the value MEC_IDENTITY.protocol_hash carries."""
    return int(protocol_hash(xml, dbc)[:8], 16)


@dataclass(frozen=True)
class ErrorCode:
    name: str          # MEC_ERROR_<WHAT>
    magnitude: int     # the wire value; the firmware status is -magnitude
    sentence: str      # what the host prints


@lru_cache(maxsize=4)
def _dialect_enums(xml: str) -> dict[str, dict[str, tuple[int, str]]]:
    root = ET.parse(xml).getroot()
    out: dict[str, dict[str, tuple[int, str]]] = {}
    for enum in root.iter("enum"):
        entries = {}
        for entry in enum.iter("entry"):
            desc = entry.find("description")
            entries[entry.get("name")] = (int(entry.get("value"), 0), (desc.text or "").strip() if desc is not None else "")
        out[enum.get("name")] = entries
    return out


def dialect_enums() -> dict[str, dict[str, tuple[int, str]]]:
    """Every enum of the dialect: {enum: {entry: (value, description)}}."""
    return _dialect_enums(str(xml_path()))


def error_codes() -> dict[int, ErrorCode]:
    """The MEC_ERROR table keyed by magnitude."""
    return {v: ErrorCode(n, v, d) for n, (v, d) in dialect_enums()["MEC_ERROR"].items()}


def describe_error(code: int) -> str:
    """The sentence for an error code; accepts the magnitude or the negative firmware status."""
    if isinstance(code, bool) or not isinstance(code, int):
        raise DefinitionError(f"error code must be an int, got {code!r}")
    table = error_codes()
    entry = table.get(abs(code))
    if entry is None:
        return f"unknown error code {code} (the robot's protocol is newer than this host's)"
    return f"{entry.name}: {entry.sentence}"


def _c_header(path: Path) -> None:
    full = protocol_hash()
    text = (
        "/* Generated from shared/protocol/mecanum.xml and mecanum.dbc by mecanum.link.definitions."
        " Do not edit. */\n"
        "#ifndef MEC_PROTOCOL_HASH_H\n#define MEC_PROTOCOL_HASH_H\n"
        "/* First 32 bits of the SHA-256 of the canonical form (docs/protocol.md). */\n"
        f"#define MEC_PROTOCOL_HASH32 0x{full[:8]}u\n"
        f'#define MEC_PROTOCOL_SHA256 "{full}"\n'
        "#endif\n"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mecanum.link.definitions",
                                 description="Print or export the protocol hash.")
    ap.add_argument("--c-header", type=Path, help="write a C header defining MEC_PROTOCOL_HASH32")
    ap.add_argument("--canonical", action="store_true", help="print the canonical form")
    args = ap.parse_args(argv)
    if args.canonical:
        print(canonical_form(), end="")
    elif args.c_header:
        _c_header(args.c_header)
    else:
        print(protocol_hash())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
