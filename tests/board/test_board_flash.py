"""Flashing: the host function and `make flash` refuse clearly and show the exact commands when
no tool or no probe is there; foreign and damaged images never reach a tool; the commands each
tool would run write sectors 0 and 3+ only and verify what they wrote.

No flashing tool is installed here and no probe is faked: what is tested is the plan (the
commands and the pieces they write), the refusals, and the host's read-back comparison."""
from __future__ import annotations

import shlex
import shutil
import subprocess
import types

import pytest

from board_support import ROOT, image

import mecanum.image as mi


def test_no_tool_installed_names_the_commands():
    hexfile = image("robot", "hex")
    with pytest.raises(mi.FlashError) as e:
        mi.flash(hexfile, which=lambda name: None)
    msg = str(e.value)
    assert "no flashing tool installed" in msg and "pyocd is not in host/requirements.lock" in msg
    for tool in mi.TOOLS:
        assert f"{tool}: " + shlex.join(mi.flash_command(hexfile, tool)) in msg
    assert "dfu-util -d 0483:df11 -a 0 -s 0x08000000:" in msg  # the read-back that starts the image
    assert e.value.command == mi.flash_command(hexfile, "pyocd")


def test_no_probe_attached_names_the_command():
    hexfile = image("robot", "hex")
    seen = []

    def run(cmd, **kw):
        seen.append(cmd)
        return types.SimpleNamespace(returncode=0, stdout="No available debug probes are connected\n", stderr="")

    with pytest.raises(mi.FlashError) as e:
        mi.flash(hexfile, tool="pyocd", which=lambda n: "/usr/bin/" + n, run=run)
    assert "no debug probe attached" in str(e.value)
    assert e.value.command == ["pyocd", "flash", "--target", "stm32f405rg", str(hexfile), "--erase", "sector"]
    assert seen == [["pyocd", "list"]]  # only the probe check ran, never the flash command

    def run_st(cmd, **kw):
        return types.SimpleNamespace(returncode=0, stdout="Found 0 stlink programmers\n", stderr="")

    with pytest.raises(mi.FlashError, match="no debug probe"):
        mi.flash(hexfile, tool="st-flash", which=lambda n: "/usr/bin/" + n, run=run_st)

    def run_dfu(cmd, **kw):
        seen.append(cmd)
        return types.SimpleNamespace(returncode=0, stdout="dfu-util 0.11\n", stderr="")

    seen.clear()
    with pytest.raises(mi.FlashError, match="no STM32 bootloader in DFU mode.*BOOT0") as e:
        mi.flash(image("robot", "bin"), tool="dfu-util", which=lambda n: "/usr/bin/" + n, run=run_dfu)
    assert seen == [["dfu-util", "-l", "-d", "0483:df11"]]


def test_refusals_before_any_tool():
    with pytest.raises(mi.ImageError, match="not the robot"):
        mi.flash(image("qemu", "elf"), which=lambda n: None)
    with pytest.raises(mi.ImageError, match="openocd is given the .elf or .hex.*erases the parameter sectors"):
        mi.flash(image("robot", "bin"), tool="openocd", which=lambda n: None)
    with pytest.raises(mi.FlashError, match=r"no flashing tool installed \(dfu-util not found") as e:
        mi.flash(image("robot", "bin"), which=lambda n: None)  # a .bin goes to dfu-util only
    assert "dfu-util: dfu-util -d 0483:df11" in str(e.value) and "pyocd flash" not in str(e.value)
    with pytest.raises(mi.ImageError, match="speaks protocol"):
        mi.flash(image("robot", "hex"), which=lambda n: None, host_hash32=0x12345678)
    with pytest.raises(ValueError, match="tool"):
        mi.flash(image("robot", "hex"), tool="stm32flash", which=lambda n: None)
    with pytest.raises(ValueError, match="st-flash is given the .hex"):
        mi.flash_command(image("robot", "elf"), "st-flash")
    with pytest.raises(ValueError, match="st-flash is given the .hex"):
        mi.flash(image("robot", "elf"), tool="st-flash", which=lambda n: None)


def test_regions_skip_the_parameter_sectors_in_every_format():
    """The pieces a flashing writes are the same from ELF, HEX and BIN: sector 0 and sectors 3+,
    read here independently from the .bin (the build's flat image of the flash)."""
    binary = image("robot", "bin").read_bytes()
    hdr = mi.parse_header(binary[0x200:0x240])
    want_boot = binary[:0x4000].rstrip(b"\xff")
    want_main = binary[0xC000:].rstrip(b"\xff")
    for ext in ("elf", "hex", "bin"):
        (a0, boot), (a1, main) = mi.flash_regions(image("robot", ext))
        assert (a0, a1) == (0x08000000, 0x0800C000)
        assert boot.rstrip(b"\xff") == want_boot and len(boot) % 4 == 0
        assert main.rstrip(b"\xff") == want_main and len(main) % 4 == 0
        assert a1 + len(main) >= hdr["main_end"]


def test_bin_with_data_in_the_parameter_sectors_is_refused(tmp_path):
    raw = bytearray(image("robot", "bin").read_bytes())
    raw[0x4000 + 17] = 0x00
    bad = tmp_path / "bad.bin"
    bad.write_bytes(bytes(raw))
    with pytest.raises(mi.ImageError, match="parameter sectors"):
        mi.flash_regions(bad)


def test_dfu_util_plan_writes_pieces_and_reads_them_back():
    binfile = image("robot", "bin")
    plan = mi.flash_plan(binfile, "dfu-util")
    regions = dict(mi.flash_regions(binfile))
    d = mi.pieces_dir(binfile)
    downloads = [s.argv for s in plan.steps if "-D" in s.argv]
    uploads = [s for s in plan.steps if "-U" in s.argv]
    base = ["dfu-util", "-d", "0483:df11", "-a", "0", "-s"]
    # the main area first, the vector table last; each from its own raw piece
    assert downloads == [base + ["0x0800c000", "-D", str(d / "mec_robot.0800c000.bin")],
                         base + ["0x08000000", "-D", str(d / "mec_robot.08000000.bin")]]
    assert {p.name: data for p, data in plan.pieces.items()} == {
        "mec_robot.0800c000.bin": regions[0x0800C000], "mec_robot.08000000.bin": regions[0x08000000]}
    assert [s.argv[6] for s in uploads] == [f"0x0800c000:{len(regions[0x0800C000])}",
                                            f"0x08000000:{len(regions[0x08000000])}:leave"]
    for s in uploads:
        (path, addr, want), = s.readbacks
        assert str(path) == s.argv[-1] and want == regions[addr]
    assert "compared by the host" in plan.verify and ":leave" in plan.reset
    # the same commands from the ELF (other piece names, same addresses and bytes)
    elf_plan = mi.flash_plan(image("robot", "elf"), "dfu-util")
    assert sorted(plan.pieces.values()) == sorted(elf_plan.pieces.values())


def test_each_tool_says_what_it_verifies():
    hexfile = image("robot", "hex")
    oo = mi.flash_plan(hexfile, "openocd")
    assert oo.steps[0].argv[-1] == f"program {hexfile} verify reset exit" and oo.steps[0].expect == "Verified OK"
    st = mi.flash_plan(hexfile, "st-flash")
    assert st.steps[0].argv == ["st-flash", "--reset", "--format", "ihex", "write", str(hexfile)]
    py = mi.flash_plan(hexfile, "pyocd")
    assert py.steps[0].argv == ["pyocd", "flash", "--target", "stm32f405rg", str(hexfile), "--erase", "sector"]
    backs = py.steps[1].readbacks
    assert [f"savemem 0x{a:08x} {len(w)} {p}" for p, a, w in backs] == py.steps[1].argv[5::2]
    for plan in (oo, st, py):
        assert "verify" in plan.verify or "compared" in plan.verify
        assert "reset" in plan.reset


def test_readback_comparison(tmp_path):
    want = bytes(range(256)) * 4
    f = tmp_path / "rb.bin"
    f.write_bytes(want + b"\xff" * 4)  # a tool may read whole pages: longer is fine
    mi._compare_readback("dfu-util", f, 0x0800C000, want, ["x"])
    bad = bytearray(want)
    bad[300] ^= 1
    bad[700] ^= 1
    f.write_bytes(bytes(bad))
    with pytest.raises(mi.FlashError, match=r"2 bytes differ, the first at 0x0800c12c.*flash it again"):
        mi._compare_readback("dfu-util", f, 0x0800C000, want, ["x"])
    f.write_bytes(want[:100])
    with pytest.raises(mi.FlashError, match="only 100 of 1024 bytes came back"):
        mi._compare_readback("dfu-util", f, 0x0800C000, want, ["x"])
    with pytest.raises(mi.FlashError, match="no read-back file"):
        mi._compare_readback("pyocd", tmp_path / "none.bin", 0x08000000, want, ["x"])


@pytest.mark.skipif(any(shutil.which(t) for t in mi.TOOLS),
                    reason="a flashing tool is installed: `make flash` would look for a probe")
def test_make_flash_without_tool():
    r = subprocess.run(["make", "--no-print-directory", "-s", "-C", str(ROOT), "flash"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "no flashing tool installed" in r.stderr
    assert "program " in r.stderr and "mec_robot.hex verify reset exit" in r.stderr
