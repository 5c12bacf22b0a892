"""Flashing: the host function and `make flash` refuse clearly and show the exact command
when no tool or no probe is there; foreign and damaged images never reach a tool."""
from __future__ import annotations

import shutil
import subprocess
import types

import pytest

from board_support import ROOT, image, load_tool

import mecanum.image as mi


def test_no_tool_installed_names_the_command():
    hexfile = image("robot", "hex")
    with pytest.raises(mi.FlashError) as e:
        mi.flash(hexfile, which=lambda name: None)
    msg = str(e.value)
    assert "no flashing tool installed" in msg and "pyocd is not in host/requirements.lock" in msg
    assert " ".join(mi.flash_command(hexfile, "openocd")) in msg
    assert " ".join(mi.flash_command(hexfile, "st-flash")) in msg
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
    assert e.value.command == ["pyocd", "flash", "--target", "stm32f405rg", str(hexfile)]
    assert seen == [["pyocd", "list"]]  # only the probe check ran, never the flash command

    def run_st(cmd, **kw):
        return types.SimpleNamespace(returncode=0, stdout="Found 0 stlink programmers\n", stderr="")

    with pytest.raises(mi.FlashError, match="no debug probe"):
        mi.flash(hexfile, tool="st-flash", which=lambda n: "/usr/bin/" + n, run=run_st)


def test_refusals_before_any_tool():
    with pytest.raises(mi.ImageError, match="not the robot"):
        mi.flash(image("qemu", "elf"), which=lambda n: None)
    with pytest.raises(mi.ImageError, match="erases the parameter sectors"):
        mi.flash(image("robot", "bin"), which=lambda n: None)
    with pytest.raises(ValueError, match="tool"):
        mi.flash(image("robot", "hex"), tool="dfu-util", which=lambda n: None)
    with pytest.raises(ValueError, match="st-flash is given the .hex"):
        mi.flash_command(image("robot", "elf"), "st-flash")


@pytest.mark.skipif(any(shutil.which(t) for t in ("pyocd", "openocd", "st-flash")),
                    reason="a flashing tool is installed: `make flash` would look for a probe")
def test_make_flash_without_tool():
    r = subprocess.run(["make", "--no-print-directory", "-s", "-C", str(ROOT), "flash"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "no flashing tool installed" in r.stderr
    assert "program " in r.stderr and "mec_robot.hex verify reset exit" in r.stderr
