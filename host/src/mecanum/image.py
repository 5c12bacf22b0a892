"""mecanum.image - the STM32F4 image on the host: header, CRC, sizes, flashing and confirming.

Also ``mecanum firmware info|flash|confirm`` on the command line, and ``python -m mecanum.image``.
Used by the build (``patch``: fill the header's CRC after linking; ``size``: flash and RAM use)
and by people and tests (``info``: read and check the header of an ELF, HEX or BIN file;
``flash``: program a robot with pyocd, openocd, st-flash or dfu-util, verify what was written and
restart it, or say clearly why not and which commands it would run; ``confirm``: ask the running
robot for its identity and compare it with the image header).

The header layout is that of firmware/boards/stm32f4/image_header.h (version 1, 64 bytes at
0x08000200); this module refuses any other version or size with ImageError.

Library use::

    from mecanum.image import read_header, flash_plan, flash, confirm
    hdr = read_header("build/stm32f4/robot/mec_robot.elf")    # dict, CRC checked
    plan = flash_plan("build/.../mec_robot.hex", tool="dfu-util")   # commands, nothing run
    res = flash("build/.../mec_robot.hex")                     # FlashResult(tool, commands, verified, reset)
    confirm("build/.../mec_robot.hex", "/dev/ttyACM0,921600")  # identity == header, or ConfirmError
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import struct
import subprocess
import sys
import zlib
from dataclasses import dataclass, field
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
TOOLS = ("pyocd", "openocd", "st-flash", "dfu-util")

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

STORAGE_START = 0x08004000   # sectors 1 and 2: the parameter storage, which no flashing writes
STORAGE_END = 0x0800C000
DFU_DEVICE = "0483:df11"     # USB id of the STM32F4 system bootloader in DFU mode (ST AN2606)
PYOCD_TARGET = "stm32f405rg"
ROBOT_BOARD_ID = 1


@dataclass(frozen=True)
class FlashStep:
    """One command of a flash plan. ``readbacks``: the files the command writes, each with the
    address it was read from and the bytes the image holds there, compared after the command.
    ``expect``: text the tool prints only when it succeeded (its own verification)."""

    argv: list[str]
    what: str
    readbacks: tuple[tuple[Path, int, bytes], ...] = ()
    expect: str | None = None


@dataclass
class FlashPlan:
    """What flashing with one tool runs, in order, and what that proves."""

    tool: str
    steps: list[FlashStep]
    verify: str                                    # what is verified, and how
    reset: str                                     # how the controller restarts into the image
    pieces: dict[Path, bytes] = field(default_factory=dict)  # files the steps read, written first


@dataclass
class FlashResult:
    tool: str
    commands: list[list[str]]
    verified: str
    reset: str


def flash_regions(image: str | os.PathLike) -> list[tuple[int, bytes]]:
    """The two areas a flashing writes, as (address, bytes) in address order: sector 0 (vector
    table and header) and sectors 3+ (code, constants, .data), each one contiguous run with
    gaps filled by the erased value 0xFF and trailing 0xFF cut (to a multiple of 4 bytes). The
    parameter sectors 1 and 2 are never part of it.

    Raises ImageError when the image has bytes outside the flash, or anything but erased bytes
    (0xFF, as the .bin's gap) inside the parameter sectors."""
    pieces: list[tuple[int, bytes]] = []
    for base, data in sorted(load_image(image).items()):
        end = base + len(data)
        if base < FLASH_BASE or end > FLASH_END:
            raise ImageError(f"{image}: bytes at 0x{base:08x}..0x{end:08x} are outside the flash "
                             f"0x{FLASH_BASE:08x}..0x{FLASH_END:08x}")
        lo, hi = max(base, STORAGE_START), min(end, STORAGE_END)
        if lo >= hi:
            pieces.append((base, data))
            continue
        if data[lo - base:hi - base].strip(b"\xff"):
            raise ImageError(f"{image}: holds data in the parameter sectors (0x{STORAGE_START:08x}.."
                             f"0x{STORAGE_END:08x}); flashing it would overwrite the saved parameters")
        if base < lo:
            pieces.append((base, data[:lo - base]))
        if hi < end:
            pieces.append((hi, data[hi - base:]))
    out = []
    for lo, hi in ((FLASH_BASE, STORAGE_START), (STORAGE_END, FLASH_END)):
        sel = [(a, d) for a, d in pieces if lo <= a < hi]
        if not sel:
            continue
        start, stop = sel[0][0], max(a + len(d) for a, d in sel)
        buf = bytearray(b"\xff" * (stop - start))
        for a, d in sel:
            buf[a - start:a - start + len(d)] = d
        # Trailing erased bytes are what a sector erase leaves anyway: cut, so that the .bin
        # (sector 0 padded to 16 KiB) gives the same pieces as the ELF and the HEX.
        n = len(buf.rstrip(b"\xff"))
        n += -n % 4
        out.append((start, bytes(buf[:n])))
    if not out or out[0][0] != FLASH_BASE:
        raise ImageError(f"{image}: has no vector table at 0x{FLASH_BASE:08x}")
    return out


def pieces_dir(image: str | os.PathLike) -> Path:
    """Where the raw pieces and read-backs of image go: ``<image dir>/<stem>.flash/``."""
    p = Path(image)
    return p.parent / f"{p.stem}.flash"


def flash_plan(image: str | os.PathLike, tool: str = "pyocd") -> FlashPlan:
    """The exact commands that program image with tool, verify what was written and restart the
    controller, without running anything. Every tool writes sectors 0 and 3+ only, so the saved
    parameters survive:

    - pyocd: ``pyocd flash ... --erase sector`` (erases only the sectors it writes, then
      resets), then
      ``pyocd commander`` reads both areas back (``savemem``) and the host compares them.
    - openocd: ``program IMAGE verify reset exit`` (openocd compares the flash with the image
      and prints ``Verified OK``).
    - st-flash: ``st-flash --reset --format ihex write`` of the .hex (st-flash reads back and
      compares what it wrote, and fails otherwise).
    - dfu-util: through the STM32 system bootloader (DfuSe, 0x08000000): the two areas as raw
      .bin pieces cut from the image, main area first, sector 0 last; both read back with
      ``-U`` and compared by the host; the last read-back carries ``:leave``, which starts the
      new image.

    Raises ValueError for an unknown tool or st-flash given anything but a .hex, ImageError for
    an image that does not load."""
    if tool not in TOOLS:
        raise ValueError(f"tool: {tool!r} is not one of {', '.join(TOOLS)}")
    img = str(image)
    if tool == "openocd":
        return FlashPlan(tool, [FlashStep(["openocd", "-f", "interface/stlink.cfg", "-f", "target/stm32f4x.cfg",
                                           "-c", f"program {img} verify reset exit"],
                                          "program, verify and reset", expect="Verified OK")],
                         "openocd's own verify (program ... verify): it read the flash back and compared it "
                         "with every byte of the image", "openocd reset the controller (program ... reset)")
    if tool == "st-flash":
        if not img.endswith(".hex"):
            raise ValueError(f"tool: st-flash is given the .hex image (a .bin would erase the "
                             f"parameter sectors), not {img}")
        return FlashPlan(tool, [FlashStep(["st-flash", "--reset", "--format", "ihex", "write", img],
                                          "program, verify and reset")],
                         "st-flash's own verify: it read back every page it wrote and compared it with the image",
                         "st-flash reset the controller (--reset)")
    regions = flash_regions(image)
    d = pieces_dir(image)
    stem = Path(image).stem
    pieces = {d / f"{stem}.{a:08x}.bin": data for a, data in regions}
    backs = [(d / f"{stem}.{a:08x}.readback.bin", a, data) for a, data in regions]
    sizes = " and ".join(f"{len(data)} bytes at 0x{a:08x}" for a, data in regions)
    if tool == "pyocd":
        cmd = ["pyocd", "commander", "--target", PYOCD_TARGET]
        for path, a, data in backs:
            cmd += ["-c", f"savemem 0x{a:08x} {len(data)} {path}"]
        # --erase sector: a chip erase would take the parameter sectors with it.
        steps = [FlashStep(["pyocd", "flash", "--target", PYOCD_TARGET, img, "--erase", "sector"],
                           "program and reset")]
        steps.append(FlashStep(cmd, "read back what was written", readbacks=tuple(backs)))
        return FlashPlan(tool, steps, f"read back with pyocd commander (savemem) and compared by the host: {sizes}",
                         "pyocd flash reset the controller", pieces)
    # dfu-util: the bootloader erases each sector a download touches, so the image goes as two
    # pieces and sectors 1-2 are never touched. Sector 0 is written last: until then the old
    # vector table stays; an update cut short is repaired by flashing again (the bootloader is
    # in ROM and always there).
    base = ["dfu-util", "-d", DFU_DEVICE, "-a", "0"]
    by_addr = sorted(zip(pieces, regions), key=lambda pr: -pr[1][0])  # main area first
    steps = [FlashStep(base + ["-s", f"0x{a:08x}", "-D", str(path)], f"download {len(data)} bytes to 0x{a:08x}")
             for path, (a, data) in by_addr]
    for i, (path, a, data) in enumerate(sorted(backs, key=lambda b: -b[1])):
        leave = ":leave" if i == len(backs) - 1 else ""
        steps.append(FlashStep(base + ["-s", f"0x{a:08x}:{len(data)}{leave}", "-U", str(path)],
                               f"read back {len(data)} bytes from 0x{a:08x}" + (" and start the image" if leave else ""),
                               readbacks=((path, a, data),)))
    return FlashPlan(tool, steps, f"uploaded back with dfu-util -U and compared by the host: {sizes}",
                     "the bootloader started the image (:leave)", pieces)


def flash_command(image: str | os.PathLike, tool: str = "pyocd") -> list[str]:
    """The command that programs image with tool (the first of its flash_plan)."""
    return flash_plan(image, tool).steps[0].argv


def _plan_text(plan: FlashPlan) -> str:
    return "\n    then ".join(shlex.join(s.argv) for s in plan.steps)


def _probe_command(tool: str) -> list[str]:
    return {"pyocd": ["pyocd", "list"], "openocd": ["openocd", "-f", "interface/stlink.cfg", "-c", "init; exit"],
            "st-flash": ["st-info", "--probe"], "dfu-util": ["dfu-util", "-l", "-d", DFU_DEVICE]}[tool]


def _probe_found(tool: str, out: str, rc: int) -> bool:
    if tool == "pyocd":
        return rc == 0 and "No available debug probes" not in out and "0 =>" in out
    if tool == "st-flash":
        return rc == 0 and "Found 0 stlink" not in out
    if tool == "dfu-util":
        return rc == 0 and f"Found DFU: [{DFU_DEVICE}]" in out
    return rc == 0


def check_flashable(image: str | os.PathLike, tool: str | None = None, host_hash32: int | None = None) -> dict:
    """The header of image if it may be flashed onto the robot: CRC good, built for the robot's
    controller (board id 1), speaking this host's protocol, and not a .bin unless tool is
    dfu-util (which cuts the parameter sectors out). ImageError otherwise, saying why."""
    hdr = read_header(image)
    if hdr["board_id"] != ROBOT_BOARD_ID:
        raise ImageError(f"{image}: board {hdr['board']!r} (id {hdr['board_id']}) is not the robot's "
                         f"controller ({BOARD_IDS[ROBOT_BOARD_ID]!r}, id {ROBOT_BOARD_ID}); the QEMU image "
                         "is not for flashing")
    if host_hash32 is None:
        from .link import definitions

        host_hash32 = definitions.protocol_hash32()
    if hdr["protocol_hash32"] != host_hash32:
        raise ImageError(f"{image}: speaks protocol {hdr['protocol_hash32']:08x}, these host tools speak "
                         f"{host_hash32:08x}: the host could not talk to it after flashing; rebuild the image "
                         "from the same sources as the host package (make firmware), or install the host "
                         "package of the image's sources")
    if str(image).endswith(".bin") and tool != "dfu-util":
        raise ImageError(f"{image}: {tool} is given the .elf or .hex image; the .bin spans and erases the "
                         "parameter sectors (dfu-util takes it: it writes sectors 0 and 3+ only)")
    return hdr


def flash(image: str | os.PathLike, tool: str | None = None, which=shutil.which, run=subprocess.run,
          host_hash32: int | None = None) -> FlashResult:
    """Programs a robot, verifies what was written and restarts it. Checks the image first
    (check_flashable), picks the first installed tool of TOOLS (or the one given; for a .bin,
    dfu-util), checks that a
    probe (or the DFU bootloader) is attached, then runs flash_plan's steps. Raises FlashError,
    carrying the programming command, when no tool is installed, no probe answers, a step
    fails, or a read-back differs from the image. Returns what ran and what was verified."""
    if tool is not None and tool not in TOOLS:
        raise ValueError(f"tool: {tool!r} is not one of {', '.join(TOOLS)}")
    # Only dfu-util takes the .bin (it writes the pieces outside the parameter sectors).
    candidates = [tool] if tool else (["dfu-util"] if str(image).endswith(".bin") else list(TOOLS))
    check_flashable(image, candidates[0] if len(candidates) == 1 else None, host_hash32)
    if tool == "st-flash":
        flash_plan(image, tool)  # refuses anything but the .hex before looking for the tool
    usable = [t for t in candidates if not (t == "st-flash" and not str(image).endswith(".hex"))]
    present = [t for t in candidates if which(t)]
    if not present:
        plans = "\n  ".join(f"{t}: {_plan_text(flash_plan(image, t))}" for t in usable)
        missing = ", ".join(candidates)
        raise FlashError(f"no flashing tool installed ({missing} not found; pyocd is not in "
                         f"host/requirements.lock). With one installed, the commands would be:\n  {plans}",
                         flash_command(image, usable[0]) if usable else None)
    t = present[0]
    plan = flash_plan(image, t)
    cmd = plan.steps[0].argv
    probe = _probe_command(t)
    try:
        r = run(probe, capture_output=True, text=True, timeout=20)
        found = _probe_found(t, (r.stdout or "") + (r.stderr or ""), r.returncode)
    except (OSError, subprocess.TimeoutExpired):
        found = False
    if not found:
        what = ("no STM32 bootloader in DFU mode on USB" if t == "dfu-util" else "no debug probe attached")
        how = ("Hold BOOT0 high, reset the controller and connect its USB port"
               if t == "dfu-util" else "Connect an ST-LINK or CMSIS-DAP probe")
        raise FlashError(f"{what} (checked with: {shlex.join(probe)}). {how}; the commands would be:\n  "
                         f"{_plan_text(plan)}", cmd)
    try:
        for path, data in plan.pieces.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    except OSError as exc:
        raise FlashError(f"cannot write the image pieces for {t} to {pieces_dir(image)}: {exc.strerror or exc}",
                         cmd) from None
    ran: list[list[str]] = []
    for step in plan.steps:
        for path, _, _ in step.readbacks:
            path.unlink(missing_ok=True)   # dfu-util -U refuses an existing file; no stale read-back
        try:
            r = run(step.argv, capture_output=True, text=True, timeout=180)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise FlashError(f"{t} did not finish ({step.what}): {exc}\ncommand: {shlex.join(step.argv)}",
                             cmd) from None
        ran.append(step.argv)
        out = (r.stdout or "") + (r.stderr or "")
        if r.returncode != 0:
            raise FlashError(f"{t} failed (exit {r.returncode}) at: {step.what}: {out.strip()[-400:]}\n"
                             f"command: {shlex.join(step.argv)}", cmd)
        if step.expect is not None and step.expect not in out:
            raise FlashError(f"{t} exited 0 but did not report {step.expect!r} ({step.what}): the flash is "
                             f"not verified: {out.strip()[-400:]}\ncommand: {shlex.join(step.argv)}", cmd)
        for path, addr, want in step.readbacks:
            _compare_readback(t, path, addr, want, cmd)
    return FlashResult(t, ran, plan.verify, plan.reset)


def _compare_readback(tool: str, path: Path, addr: int, want: bytes, cmd: list[str]) -> None:
    try:
        got = path.read_bytes()
    except OSError:
        raise FlashError(f"{tool} wrote no read-back file {path}: the flash is not verified", cmd) from None
    if got[:len(want)] == want and len(got) >= len(want):
        return
    n = min(len(got), len(want))
    diff = [i for i in range(n) if got[i] != want[i]]
    where = (f"{len(diff)} bytes differ, the first at 0x{addr + diff[0]:08x}" if diff
             else f"only {len(got)} of {len(want)} bytes came back")
    raise FlashError(f"verification failed: the flash at 0x{addr:08x} is not the image ({where}); the "
                     "controller holds a damaged image: flash it again", cmd)


# ---- confirming the running firmware ----------------------------------------------------------

class ConfirmError(ValueError):
    """The robot does not run the image (``mismatch`` True), or nothing answers (False)."""

    def __init__(self, message: str, mismatch: bool = False):
        super().__init__(message)
        self.mismatch = mismatch


def request_identity(address: str, timeout_s: float = 10.0) -> dict:
    """Asks the robot at address (a pymavlink address) for MEC_IDENTITY and MEC_BUILD_ID with
    MEC_COMMAND(IDENTIFY), every 0.5 s, until both came or timeout_s passed (a controller that
    was just flashed may still be booting, or its serial port re-appearing). Returns
    {"version": "a.b.c", "protocol_hash32", "build_hash", "board_id"} (board_id None: the
    firmware does not report it). ConfirmError when nothing answers."""
    import time

    if not isinstance(address, str) or not address:
        raise ConfirmError(f"address must be a pymavlink connection string, got {address!r}")
    if not (isinstance(timeout_s, (int, float)) and 0 < timeout_s <= 120):
        raise ConfirmError(f"timeout_s must be in (0, 120] s, got {timeout_s!r}")
    from .sitl.client import MavClient, unreachable

    deadline = time.monotonic() + timeout_s
    client = None
    why = "it sends no MEC_IDENTITY"
    got: dict = {}
    try:
        while time.monotonic() < deadline and not {"MEC_IDENTITY", "MEC_BUILD_ID"} <= set(got):
            if client is None:
                if unreachable(address, 1.0) is not None:
                    why = "nothing accepts connections there (is the robot, SITL or QEMU running?)"
                    time.sleep(0.2)
                    continue
                try:
                    client = MavClient(address)
                except OSError as exc:
                    why = f"it cannot be opened ({exc.strerror or exc})"
                    time.sleep(0.2)
                    continue
            client.send("MEC_COMMAND", {"command": 9, "traj_id": 0})  # MEC_CMD_IDENTIFY
            until = min(deadline, time.monotonic() + 0.5)
            while time.monotonic() < until and not {"MEC_IDENTITY", "MEC_BUILD_ID"} <= set(got):
                r = client.recv(["MEC_IDENTITY", "MEC_BUILD_ID"], until - time.monotonic())
                if r is not None:
                    got[r[0]] = r[1]
    finally:
        if client is not None:
            client.close()
    if "MEC_IDENTITY" not in got:
        raise ConfirmError(f"no robot answers at {address} within {timeout_s:g} s: {why}")
    if "MEC_BUILD_ID" not in got:
        raise ConfirmError(f"the robot at {address} sent MEC_IDENTITY but no MEC_BUILD_ID within {timeout_s:g} s")
    i, b = got["MEC_IDENTITY"], got["MEC_BUILD_ID"]
    # board_id (MEC_BOARD) is in MEC_IDENTITY; a firmware older than that field reports none.
    return {"version": f"{i['version_major']}.{i['version_minor']}.{i['version_patch']}",
            "protocol_hash32": int(i["protocol_hash"]), "build_hash": int(b["build_hash"]),
            "board_id": int(i["board_id"]) if "board_id" in i else None}


def confirm(image: str | os.PathLike, address: str, timeout_s: float = 10.0) -> dict:
    """Checks that the robot at address runs image: its firmware version, protocol hash and
    build hash must be the image header's, and so must the board id MEC_IDENTITY reports (so
    the robot and QEMU images of one build are told apart on the wire too). Returns the robot's identity with "board_reported" (bool), "board_id" and
    "board" of the header. ImageError for a bad image; ConfirmError (mismatch True) naming each
    field that differs, or (mismatch False) when nothing answers."""
    hdr = read_header(image)
    robot = request_identity(address, timeout_s)
    diffs = []
    if robot["version"] != hdr["version"]:
        diffs.append(f"firmware version {robot['version']}, the image {hdr['version']}")
    if robot["protocol_hash32"] != hdr["protocol_hash32"]:
        diffs.append(f"protocol {robot['protocol_hash32']:08x}, the image {hdr['protocol_hash32']:08x}")
    if robot["build_hash"] != hdr["build_hash"]:
        diffs.append(f"build {robot['build_hash']:016x}, the image {hdr['build_hash']:016x}")
    if robot.get("board_id") is not None and robot["board_id"] != hdr["board_id"]:
        diffs.append(f"board id {robot['board_id']}, the image {hdr['board_id']} ({hdr['board']})")
    if diffs:
        raise ConfirmError(f"the robot at {address} does not run {image}: it reports " + "; ".join(diffs)
                           + " (flash the image again, or check that --connect names the controller that "
                             "was flashed)", mismatch=True)
    return dict(robot, board_reported=robot["board_id"] is not None, board_id=hdr["board_id"], board=hdr["board"])


def confirm_line(image: str | os.PathLike, address: str, result: dict) -> str:
    """The sentence printed for a passed confirm."""
    board = (f"board {result['board']!r}" if result["board_reported"] else
             f"board {result['board']!r} checked in the image only: the firmware does not report its board")
    return (f"confirmed: the robot at {address} runs {image}: firmware {result['version']}, protocol "
            f"{result['protocol_hash32']:08x}, build {result['build_hash']:016x} ({board})")


# ---- command line ----------------------------------------------------------------------------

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
    p = sub.add_parser("flash", help="program the robot, verify, reset")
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
            res = flash(a.image, a.tool)
            for c in res.commands:
                print("ran: " + shlex.join(c))
            print(f"verified: {res.verified}")
            print(f"reset: {res.reset}")
    except (ImageError, FlashError, ValueError) as e:
        print(f"mecanum.image {a.cmd}: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
