"""mecanum.image - the STM32F4 image on the host: header, CRC, sizes and the flash command.

Also ``mecanum firmware info|flash`` on the command line, and ``python -m mecanum.image``.
Used by the build (``patch``: fill the header's CRC after linking; ``size``: flash and RAM use)
and by people and tests (``info``: read and check the header of an ELF, HEX or BIN file;
``flash``: program a robot, or say clearly why not and which command it would run).

The header layout is that of firmware/boards/stm32f4/image_header.h (version 1, 64 bytes at
0x08000200); this module refuses any other version or size with ImageError.

Library use::

    from mecanum.image import read_header, flash_command, flash
    hdr = read_header("build/stm32f4/robot/mec_robot.elf")    # dict, CRC checked
    argv = flash_command("build/.../mec_robot.hex", tool="openocd")
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import struct
import subprocess
import sys
import zlib
from pathlib import Path

FLASH_BASE = 0x08000000
HEADER_ADDR = 0x08000200
HEADER_FMT = "<IHHBBBBIII III24sI"
HEADER_BYTES = struct.calcsize(HEADER_FMT)
MAGIC = 0x4943454D
HEADER_VERSION = 1
BOARD_IDS = {1: "stm32f405-robot", 2: "qemu-netduinoplus2"}
FLASH_END = 0x08100000
RAM_RANGES = ((0x20000000, 0x20020000), (0x10000000, 0x10010000))
TOOLS = ("pyocd", "openocd", "st-flash")

assert HEADER_BYTES == 64


class ImageError(ValueError):
    """A firmware file that is not an image this module understands (or is damaged)."""


class FlashError(RuntimeError):
    """Flashing is not possible: no tool, no probe, or the tool failed. ``command`` holds the
    exact command that was (or would have been) run."""

    def __init__(self, message: str, command: list[str] | None = None):
        super().__init__(message)
        self.command = command


# ---- loading images ---------------------------------------------------------------------------

def _load_elf(path: Path) -> dict[int, bytes]:
    from elftools.elf.elffile import ELFFile
    out: dict[int, bytes] = {}
    with path.open("rb") as f:
        elf = ELFFile(f)
        for seg in elf.iter_segments():
            if seg["p_type"] != "PT_LOAD" or seg["p_filesz"] == 0:
                continue
            out[seg["p_paddr"]] = seg.data()[: seg["p_filesz"]]
    return out


def _load_hex(path: Path) -> dict[int, bytes]:
    mem: dict[int, int] = {}
    upper = 0
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        if not line.startswith(":"):
            raise ImageError(f"{path}: line {lineno} is not an Intel HEX record")
        raw = bytes.fromhex(line[1:])
        if sum(raw) & 0xFF:
            raise ImageError(f"{path}: line {lineno} has a bad record checksum")
        n, addr, kind = raw[0], (raw[1] << 8) | raw[2], raw[3]
        data = raw[4:4 + n]
        if kind == 0:
            for i, b in enumerate(data):
                mem[upper + addr + i] = b
        elif kind == 4:
            upper = ((data[0] << 8) | data[1]) << 16
        elif kind == 2:
            upper = ((data[0] << 8) | data[1]) << 4
    # Gather contiguous runs.
    out: dict[int, bytes] = {}
    start = prev = None
    buf = bytearray()
    for a in sorted(mem):
        if prev is None or a != prev + 1:
            if start is not None:
                out[start] = bytes(buf)
            start, buf = a, bytearray()
        buf.append(mem[a])
        prev = a
    if start is not None:
        out[start] = bytes(buf)
    return out


def load_image(path: str | os.PathLike) -> dict[int, bytes]:
    """Address -> bytes of the flash contents of an ELF, Intel HEX or raw BIN (based at
    0x08000000). Raises ImageError for a missing or unreadable file."""
    p = Path(path)
    if not p.is_file():
        raise ImageError(f"image: no such file: {p}")
    head = p.read_bytes()[:4]
    if head == b"\x7fELF":
        return _coalesce(_load_elf(p))
    if head[:1] == b":":
        return _coalesce(_load_hex(p))
    if p.suffix.lower() != ".bin":
        raise ImageError(f"image: {p} is neither ELF, Intel HEX nor a .bin file")
    return {FLASH_BASE: p.read_bytes()}


def _coalesce(mem: dict[int, bytes]) -> dict[int, bytes]:
    """Joins pieces that touch, so that a range spanning two ELF segments reads as one."""
    out: dict[int, bytes] = {}
    for a in sorted(mem):
        for b in list(out):
            if b + len(out[b]) == a:
                out[b] += mem[a]
                break
        else:
            out[a] = mem[a]
    return out


def _read(mem: dict[int, bytes], addr: int, n: int) -> bytes:
    for base, data in mem.items():
        if base <= addr and addr + n <= base + len(data):
            return data[addr - base: addr - base + n]
    raise ImageError(f"image: bytes 0x{addr:08x}..0x{addr + n:08x} are not in the image")


# ---- the header -------------------------------------------------------------------------------

def parse_header(raw: bytes) -> dict:
    if len(raw) != HEADER_BYTES:
        raise ImageError(f"header: expected {HEADER_BYTES} bytes, got {len(raw)}")
    (magic, version, size, vmaj, vmin, vpat, board, proto, bh_lo, bh_hi,
     vectors, main_start, main_end, name, crc) = struct.unpack(HEADER_FMT, raw)
    if magic != MAGIC:
        raise ImageError(f"header: magic 0x{magic:08x} is not 0x{MAGIC:08x} ('MECI'): not a Mecanum image")
    if version != HEADER_VERSION or size != HEADER_BYTES:
        raise ImageError(f"header: layout version {version} / {size} bytes is not the "
                         f"{HEADER_VERSION} / {HEADER_BYTES} this tool reads: upgrade the host tools")
    return {
        "version": f"{vmaj}.{vmin}.{vpat}",
        "board_id": board,
        "board": name.rstrip(b"\0").decode("ascii", "replace"),
        "protocol_hash32": proto,
        "build_hash": (bh_hi << 32) | bh_lo,
        "vector_table": vectors,
        "main_start": main_start,
        "main_end": main_end,
        "crc32": crc,
    }


def image_crc(mem: dict[int, bytes], hdr: dict) -> int:
    """CRC-32 (zlib) as image_header.h defines it."""
    if not (FLASH_BASE < hdr["main_start"] <= hdr["main_end"] <= FLASH_END):
        raise ImageError(f"header: main region 0x{hdr['main_start']:08x}..0x{hdr['main_end']:08x} "
                         "is outside the flash")
    boot = _read(mem, FLASH_BASE, HEADER_ADDR + HEADER_BYTES - 4 - FLASH_BASE)
    main = _read(mem, hdr["main_start"], hdr["main_end"] - hdr["main_start"])
    return zlib.crc32(main, zlib.crc32(boot)) & 0xFFFFFFFF


def read_header(path: str | os.PathLike, check_crc: bool = True) -> dict:
    """The header of an image file as a dict (see parse_header), with "crc_ok". With
    check_crc, a CRC mismatch raises ImageError."""
    mem = load_image(path)
    hdr = parse_header(_read(mem, HEADER_ADDR, HEADER_BYTES))
    hdr["crc_ok"] = image_crc(mem, hdr) == hdr["crc32"]
    if check_crc and not hdr["crc_ok"]:
        raise ImageError(f"{path}: image CRC 0x{image_crc(mem, hdr):08x} differs from the header's "
                         f"0x{hdr['crc32']:08x}: the file is damaged or was not finished by the build")
    return hdr


def patch_elf(src: str | os.PathLike, dst: str | os.PathLike) -> int:
    """Writes dst = src with the header's crc32 filled in; returns the CRC."""
    from elftools.elf.elffile import ELFFile
    data = bytearray(Path(src).read_bytes())
    mem = load_image(src)
    hdr = parse_header(_read(mem, HEADER_ADDR, HEADER_BYTES))
    crc = image_crc(mem, hdr)
    with Path(src).open("rb") as f:
        elf = ELFFile(f)
        for seg in elf.iter_segments():
            lo, n = seg["p_paddr"], seg["p_filesz"]
            if seg["p_type"] == "PT_LOAD" and lo <= HEADER_ADDR and HEADER_ADDR + HEADER_BYTES <= lo + n:
                off = seg["p_offset"] + HEADER_ADDR + HEADER_BYTES - 4 - lo
                break
        else:
            raise ImageError(f"{src}: no loadable segment holds the header at 0x{HEADER_ADDR:08x}")
    struct.pack_into("<I", data, off, crc)
    Path(dst).write_bytes(bytes(data))
    return crc


# ---- sizes ------------------------------------------------------------------------------------

def sizes(elf_path: str | os.PathLike) -> dict:
    """Flash bytes (everything loaded into flash) and RAM bytes (everything allocated in RAM,
    stack included) of an ELF."""
    from elftools.elf.elffile import ELFFile
    flash = ram = 0
    with Path(elf_path).open("rb") as f:
        elf = ELFFile(f)
        for seg in elf.iter_segments():
            if seg["p_type"] != "PT_LOAD":
                continue
            if FLASH_BASE <= seg["p_paddr"] < FLASH_END:
                flash += seg["p_filesz"]
        for sec in elf.iter_sections():
            if not sec["sh_flags"] & 2:  # SHF_ALLOC
                continue
            a = sec["sh_addr"]
            if any(lo <= a < hi for lo, hi in RAM_RANGES):
                ram += sec["sh_size"]
    return {"flash_bytes": flash, "ram_bytes": ram}


# ---- flashing ---------------------------------------------------------------------------------

def flash_command(image: str | os.PathLike, tool: str = "pyocd") -> list[str]:
    """The exact command that programs image (ELF or HEX: the parameter sectors are not part
    of either, so they survive) with tool, then verifies and resets."""
    img = str(image)
    if tool == "pyocd":
        return ["pyocd", "flash", "--target", "stm32f405rg", img]
    if tool == "openocd":
        return ["openocd", "-f", "interface/stlink.cfg", "-f", "target/stm32f4x.cfg",
                "-c", f"program {img} verify reset exit"]
    if tool == "st-flash":
        if not img.endswith(".hex"):
            raise ValueError(f"tool: st-flash is given the .hex image (a .bin would erase the "
                             f"parameter sectors), not {img}")
        return ["st-flash", "--reset", "--format", "ihex", "write", img]
    raise ValueError(f"tool: {tool!r} is not one of {', '.join(TOOLS)}")


def _probe_command(tool: str) -> list[str]:
    return {"pyocd": ["pyocd", "list"], "openocd": ["openocd", "-f", "interface/stlink.cfg", "-c",
            "init; exit"], "st-flash": ["st-info", "--probe"]}[tool]


def _probe_found(tool: str, out: str, rc: int) -> bool:
    if tool == "pyocd":
        return rc == 0 and "No available debug probes" not in out and "0 =>" in out
    if tool == "st-flash":
        return rc == 0 and "Found 0 stlink" not in out
    return rc == 0


def flash(image: str | os.PathLike, tool: str | None = None, which=shutil.which, run=subprocess.run) -> list[str]:
    """Programs a robot. Checks the image first (ImageError for a damaged or foreign one),
    picks the first installed tool of TOOLS (or the one given), checks that a probe is attached,
    then runs flash_command. Raises FlashError, carrying the command, when no tool is installed,
    no probe answers, or the tool fails. Returns the command run."""
    hdr = read_header(image)
    if hdr["board_id"] != 1:
        raise ImageError(f"{image}: board {hdr['board']!r} (id {hdr['board_id']}) is not the robot's "
                         "controller; the QEMU image is not for flashing")
    if str(image).endswith(".bin"):
        raise ImageError(f"{image}: flash the .elf or .hex image; the .bin spans and erases the parameter sectors")
    candidates = [tool] if tool else list(TOOLS)
    for t in candidates:
        if t not in TOOLS:
            raise ValueError(f"tool: {t!r} is not one of {', '.join(TOOLS)}")
    present = [t for t in candidates if which(t)]
    if not present:
        cmds = "\n  ".join(" ".join(flash_command(image, t)) for t in candidates
                           if not (t == "st-flash" and not str(image).endswith(".hex")))
        missing = ", ".join(candidates)
        raise FlashError(f"no flashing tool installed ({missing} not found; pyocd is not in "
                         f"host/requirements.lock). With one installed, the command would be:\n  {cmds}",
                         flash_command(image, candidates[0]) if candidates[0] != "st-flash" else None)
    t = present[0]
    cmd = flash_command(image, t)
    probe = _probe_command(t)
    try:
        r = run(probe, capture_output=True, text=True, timeout=20)
        found = _probe_found(t, r.stdout + r.stderr, r.returncode)
    except (OSError, subprocess.TimeoutExpired):
        found = False
    if not found:
        raise FlashError(f"no debug probe attached (checked with: {' '.join(probe)}). "
                         f"Connect an ST-LINK or CMSIS-DAP probe; the command would be:\n  {' '.join(cmd)}", cmd)
    r = run(cmd, capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        raise FlashError(f"{t} failed (exit {r.returncode}): {(r.stderr or r.stdout).strip()[-400:]}\n"
                         f"command: {' '.join(cmd)}", cmd)
    return cmd


# ---- command line -----------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mecanum.image", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("patch", help="fill the header CRC of a linked ELF")
    p.add_argument("src")
    p.add_argument("dst")
    p = sub.add_parser("info", help="print and check the header of an ELF/HEX/BIN")
    p.add_argument("image")
    p = sub.add_parser("size", help="flash and RAM use of an ELF")
    p.add_argument("elf")
    p.add_argument("--flash-limit", type=int, default=0)
    p.add_argument("--ram-limit", type=int, default=0)
    p = sub.add_parser("flash", help="program the robot")
    p.add_argument("image")
    p.add_argument("--tool", choices=TOOLS)
    a = ap.parse_args(argv)
    try:
        if a.cmd == "patch":
            print(f"mecanum.image: CRC 0x{patch_elf(a.src, a.dst):08x} -> {a.dst}")
        elif a.cmd == "info":
            print(json.dumps(read_header(a.image), indent=1))
        elif a.cmd == "size":
            s = sizes(a.elf)
            line = f"{Path(a.elf).name}: flash {s['flash_bytes']} B, RAM {s['ram_bytes']} B (stack included)"
            over = []
            if a.flash_limit and s["flash_bytes"] > a.flash_limit:
                over.append(f"flash above {a.flash_limit} B")
            if a.ram_limit and s["ram_bytes"] > a.ram_limit:
                over.append(f"RAM above {a.ram_limit} B")
            print(line + (f"  OVER: {', '.join(over)}" if over else
                          f"  (limits {a.flash_limit} / {a.ram_limit} B)"))
            return 1 if over else 0
        else:
            print("ran: " + " ".join(flash(a.image, a.tool)))
    except (ImageError, FlashError, ValueError) as e:
        print(f"mecanum.image {a.cmd}: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
