"""The STM32F4 images as files: header at its fixed address, CRC, identity, layout, sizes.

The CRC is recomputed here from the raw .bin with zlib, independently of mecanum.image's reader,
and the header fields are compared with their sources (pyproject version, generated protocol
hash, git commit, the board table linked into the image).
"""
from __future__ import annotations

import struct
import zlib

import pytest
from elftools.elf.elffile import ELFFile

from board_support import VARIANTS, fw_version, git_head64, image, load_tool, protocol_hash32

import mecanum.image as mi
BASE = 0x08000000


def _symbol(elf_path, name):
    with open(elf_path, "rb") as f:
        elf = ELFFile(f)
        sym = elf.get_section_by_name(".symtab").get_symbol_by_name(name)
        assert sym, f"{name} not in {elf_path}"
        s = sym[0]
        addr, size = s["st_value"], s["st_size"]
        for sec in elf.iter_sections():
            if sec["sh_addr"] <= addr < sec["sh_addr"] + sec["sh_size"] and sec["sh_type"] == "SHT_PROGBITS":
                off = addr - sec["sh_addr"]
                return addr, sec.data()[off:off + size]
    raise AssertionError(f"{name}: no data")


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_header_fields_and_crc(variant):
    board_id, board_name = VARIANTS[variant]
    binary = image(variant, "bin").read_bytes()
    raw = binary[0x200:0x240]
    hdr = mi.parse_header(raw)
    # independent CRC over the .bin, as image_header.h defines it
    crc = zlib.crc32(binary[:0x200 + 60])
    crc = zlib.crc32(binary[hdr["main_start"] - BASE:hdr["main_end"] - BASE], crc) & 0xFFFFFFFF
    assert crc == hdr["crc32"] == struct.unpack_from("<I", raw, 60)[0]
    assert hdr["version"] == fw_version()
    assert hdr["protocol_hash32"] == protocol_hash32()
    head = git_head64()
    assert hdr["build_hash"] == (head if head is not None else 0)
    assert (hdr["board_id"], hdr["board"]) == (board_id, board_name)
    assert hdr["vector_table"] == BASE
    # the same header, CRC-checked, from all three file formats
    for ext in ("elf", "hex", "bin"):
        h = mi.read_header(image(variant, ext))
        assert h["crc_ok"] and h["crc32"] == crc and h["board_id"] == board_id


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_header_address_and_board_table_agree(variant):
    elf = image(variant, "elf")
    addr, _ = _symbol(elf, "mec_image_header")
    assert addr == mi.HEADER_ADDR == 0x08000200
    # the table linked into the image says the same board as the header
    _, table = _symbol(elf, "mec_board")
    assert struct.unpack_from("<I", table, 0)[0] == VARIANTS[variant][0]


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_layout_keeps_parameter_sectors_free(variant):
    with open(image(variant, "elf"), "rb") as f:
        elf = ELFFile(f)
        loads = [(s["p_paddr"], s["p_filesz"]) for s in elf.iter_segments()
                 if s["p_type"] == "PT_LOAD" and s["p_filesz"]]
    for lo, n in loads:
        assert lo + n <= 0x08004000 or lo >= 0x0800C000, f"segment 0x{lo:08x}+{n} overlaps sectors 1-2"
    binary = image(variant, "bin").read_bytes()
    sp, reset = struct.unpack_from("<II", binary, 0)
    hdr = mi.parse_header(binary[0x200:0x240])
    assert 0x20000000 < sp <= 0x20020000 and sp % 8 == 0
    assert reset & 1 and hdr["main_start"] <= reset - 1 < hdr["main_end"]  # Thumb, in the image
    assert binary[0x4000:0xC000] == b"\xff" * 0x8000  # the .bin's gap: erased, not data


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_sizes_within_targets(variant):
    s = mi.sizes(image(variant, "elf"))
    assert 0 < s["flash_bytes"] <= 64 * 1024
    assert 0 < s["ram_bytes"] <= 16 * 1024


def test_damaged_or_foreign_images_are_refused(tmp_path):
    good = image("robot", "bin").read_bytes()
    hdr = mi.parse_header(good[0x200:0x240])
    bad = bytearray(good)
    bad[hdr["main_start"] - BASE + 100] ^= 0x01
    (tmp_path / "flip.bin").write_bytes(bytes(bad))
    with pytest.raises(mi.ImageError, match="CRC"):
        mi.read_header(tmp_path / "flip.bin")
    assert mi.read_header(tmp_path / "flip.bin", check_crc=False)["crc_ok"] is False
    bad = bytearray(good)
    bad[0x200] ^= 0xFF
    (tmp_path / "magic.bin").write_bytes(bytes(bad))
    with pytest.raises(mi.ImageError, match="magic"):
        mi.read_header(tmp_path / "magic.bin")
    bad = bytearray(good)
    struct.pack_into("<H", bad, 0x204, 2)
    (tmp_path / "ver.bin").write_bytes(bytes(bad))
    with pytest.raises(mi.ImageError, match="upgrade"):
        mi.read_header(tmp_path / "ver.bin")
    (tmp_path / "short.bin").write_bytes(good[:0x210])
    with pytest.raises(mi.ImageError, match="not in the image"):
        mi.read_header(tmp_path / "short.bin")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(mi.ImageError, match="neither ELF"):
        mi.read_header(tmp_path / "x.txt")
    with pytest.raises(mi.ImageError, match="no such file"):
        mi.read_header(tmp_path / "missing.elf")
    hexfile = image("robot", "hex").read_text().splitlines()
    hexfile[3] = hexfile[3][:-2] + ("00" if hexfile[3][-2:] != "00" else "01")
    (tmp_path / "sum.hex").write_text("\n".join(hexfile))
    with pytest.raises(mi.ImageError, match="checksum"):
        mi.read_header(tmp_path / "sum.hex")
    assert issubclass(mi.ImageError, ValueError)


def test_stack_walk_refuses_undeclared_indirect_calls(capsys):
    sd = load_tool("stack_depth")
    elf = image("robot", "elf")
    sus = sorted((elf.parent.parent / "obj").rglob("*.su"))
    args = ["--elf", str(elf), "--stack-bytes", "6144"] + [x for s in sus for x in ("--su", str(s))]
    assert sd.main(args) == 1
    err = capsys.readouterr().err
    assert "indirect call without --indirect board_timer_irq" in err
    # with every call site declared (as board.mk does), it passes and names the deepest path
    app = "mec_app_mav_receive" in image("robot", "map").read_text()
    ind = ["mec_upload_on_end=check_segments", "main=none"]
    ind += ["emit=send_mav", "board_timer_irq=tick_isr"] if app else ["board_timer_irq=control_tick"]
    full = args + [x for i in ind for x in ("--indirect", i)]
    rc = sd.main(full)
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "worst-case stack" in out.out and "Reset_Handler > main" in out.out
    small = ["--stack-bytes" if a == "--stack-bytes" else a for a in full]
    small[small.index("--stack-bytes") + 1] = "100"
    assert sd.main(small) == 1
    assert "OVER" in capsys.readouterr().out
