"""`mecanum firmware flash|confirm`, `mecanum qemu` and `mecanum hil`: each command, and each
failure a user meets (tool not installed, image for another board or protocol, nothing
listening, identity mismatch) as one sentence and a non-zero exit.

The confirm runs against the QEMU image (qemu-system-arm, netduinoplus2, USART1 on TCP): the
right image passes, an image whose header differs (version, build, protocol) fails. No flashing
tool is installed here and no probe is faked."""

from __future__ import annotations

import select
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

import mecanum.image as mi
from mecanum.cli import run

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "build" / "stm32f4"
QEMU = shutil.which("qemu-system-arm")
needs_qemu = pytest.mark.skipif(QEMU is None, reason="qemu-system-arm is not installed")


def _image(variant: str, ext: str) -> Path:
    p = OUT / variant / f"mec_{variant}.{ext}"
    if not p.is_file():
        pytest.fail(f"{p} is missing: run `make firmware` first (the top Makefile's py-test does)")
    return p


def _patched_bin(tmp_path: Path, variant: str, **fields) -> Path:
    """The variant's .bin with header fields changed and the CRC made good again, so that only
    the fields differ (offsets of image_header.h: version 8..10, protocol 12, build 16/20)."""
    raw = bytearray(_image(variant, "bin").read_bytes())
    h = 0x200
    if "version" in fields:
        raw[h + 8:h + 11] = bytes(fields["version"])
    if "protocol" in fields:
        struct.pack_into("<I", raw, h + 12, fields["protocol"])
    if "build" in fields:
        struct.pack_into("<II", raw, h + 16, fields["build"] & 0xFFFFFFFF, fields["build"] >> 32)
    hdr = mi.parse_header(bytes(raw[h:h + 64]))
    struct.pack_into("<I", raw, h + 60, mi.image_crc({mi.FLASH_BASE: bytes(raw)}, hdr))
    out = tmp_path / f"patched_{variant}.bin"
    out.write_bytes(bytes(raw))
    assert mi.read_header(out)["crc_ok"]
    return out


@pytest.fixture(scope="module")
def qemu_robot():
    """The QEMU image with its USART1 on a TCP port (no plant): (address, header)."""
    if QEMU is None:
        pytest.skip("qemu-system-arm is not installed")
    from mecanum.qemu import QemuProcess

    q = QemuProcess(_image("qemu", "elf")).start()
    yield q.address, mi.read_header(_image("qemu", "elf"))
    q.stop()


# ---- firmware flash ---------------------------------------------------------------------------

def test_flash_without_any_tool(monkeypatch, capsys):
    monkeypatch.setattr(mi.shutil, "which", lambda name: None)
    hexfile = _image("robot", "hex")
    assert run(["firmware", "flash", str(hexfile), "--connect", "tcp:127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mecanum firmware: no flashing tool installed (pyocd, openocd, st-flash, dfu-util not found")
    assert f"dfu-util: dfu-util -d 0483:df11 -a 0 -s 0x0800c000 -D {mi.pieces_dir(hexfile)}" in err


def test_flash_named_tool_missing(monkeypatch, capsys):
    monkeypatch.setattr(mi.shutil, "which", lambda name: None)
    assert run(["firmware", "flash", str(_image("robot", "bin")), "--tool", "dfu-util"]) == 2
    err = capsys.readouterr().err
    assert "no flashing tool installed (dfu-util not found" in err and "pyocd:" not in err
    assert ":leave -U" in err


def test_flash_refuses_the_qemu_image(capsys):
    assert run(["firmware", "flash", str(_image("qemu", "elf"))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not the robot's controller" in err


def test_flash_refuses_another_protocol(tmp_path, capsys):
    img = _patched_bin(tmp_path, "robot", protocol=0x0BADF00D)
    assert run(["firmware", "flash", str(img), "--tool", "dfu-util"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "speaks protocol 0badf00d" in err and "rebuild the image" in err


def test_flash_refuses_a_damaged_image(tmp_path, capsys):
    raw = bytearray(_image("robot", "bin").read_bytes())
    raw[0xC000 + 100] ^= 0xFF
    bad = tmp_path / "damaged.bin"
    bad.write_bytes(bytes(raw))
    assert run(["firmware", "flash", str(bad)]) == 2
    assert "the file is damaged" in capsys.readouterr().err


# ---- firmware confirm -------------------------------------------------------------------------

@needs_qemu
def test_confirm_the_running_image(qemu_robot, capsys):
    address, hdr = qemu_robot
    assert run(["firmware", "confirm", str(_image("qemu", "elf")), "--connect", address]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"confirmed: the robot at {address} runs ")
    assert f"firmware {hdr['version']}, protocol {hdr['protocol_hash32']:08x}, build {hdr['build_hash']:016x}" in out
    assert "checked in the image only" not in out  # the image reports its board in MEC_IDENTITY


@needs_qemu
def test_confirm_refuses_the_robot_variant_of_the_same_build(qemu_robot, capsys):
    """The robot's image of the same build has the same version, protocol and build hash: only
    the board id MEC_IDENTITY carries tells it from the QEMU image that runs."""
    address, hdr = qemu_robot
    robot = mi.read_header(_image("robot", "elf"))
    assert (robot["version"], robot["protocol_hash32"], robot["build_hash"]) == \
        (hdr["version"], hdr["protocol_hash32"], hdr["build_hash"])
    assert run(["firmware", "confirm", str(_image("robot", "elf")), "--connect", address]) == 1
    err = capsys.readouterr().err
    assert f"board id {hdr['board_id']}, the image {robot['board_id']} ({robot['board']})" in err


@needs_qemu
@pytest.mark.parametrize("field, value, says", [
    ("version", (9, 8, 7), "firmware version {v}, the image 9.8.7"),
    ("build", 0x0123456789ABCDEF, "build {b:016x}, the image 0123456789abcdef"),
    ("protocol", 0x0BADF00D, "protocol {p:08x}, the image 0badf00d"),
])
def test_confirm_refuses_another_image(qemu_robot, tmp_path, capsys, field, value, says):
    address, hdr = qemu_robot
    img = _patched_bin(tmp_path, "qemu", **{field: value})
    assert run(["firmware", "confirm", str(img), "--connect", address]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"mecanum firmware: the robot at {address} does not run {img}")
    assert says.format(v=hdr["version"], b=hdr["build_hash"], p=hdr["protocol_hash32"]) in err


def test_confirm_compares_the_board_once_reported(monkeypatch):
    hdr = mi.read_header(_image("robot", "hex"))
    ident = {"version": hdr["version"], "protocol_hash32": hdr["protocol_hash32"], "build_hash": hdr["build_hash"]}
    monkeypatch.setattr(mi, "request_identity", lambda a, t: dict(ident, board_id=2))
    with pytest.raises(mi.ConfirmError, match=r"board id 2, the image 1 \(stm32f405-robot\)") as e:
        mi.confirm(_image("robot", "hex"), "tcp:127.0.0.1:1")
    assert e.value.mismatch
    monkeypatch.setattr(mi, "request_identity", lambda a, t: dict(ident, board_id=1))
    res = mi.confirm(_image("robot", "hex"), "tcp:127.0.0.1:1")
    assert res["board_reported"] and "checked in the image only" not in mi.confirm_line("x", "y", res)


def test_confirm_with_nothing_listening(capsys):
    from mecanum.sitl import find_free_port

    port = find_free_port()
    t0 = time.monotonic()
    assert run(["firmware", "confirm", str(_image("robot", "hex")), "--connect", f"tcp:127.0.0.1:{port}",
                "--timeout", "0.5"]) == 2
    assert time.monotonic() - t0 < 5
    err = capsys.readouterr().err
    assert err == (f"mecanum firmware: no robot answers at tcp:127.0.0.1:{port} within 0.5 s: nothing accepts "
                   "connections there (is the robot, SITL or QEMU running?)\n")


def test_confirm_with_a_silent_listener(capsys):
    import socket

    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen(4)
        port = srv.getsockname()[1]
        assert run(["firmware", "confirm", str(_image("robot", "hex")), "--connect", f"tcp:127.0.0.1:{port}",
                    "--timeout", "1"]) == 2
    assert "it sends no MEC_IDENTITY" in capsys.readouterr().err


def test_confirm_bad_arguments(capsys):
    assert run(["firmware", "confirm", str(_image("robot", "hex")), "--connect", "tcp:127.0.0.1:1",
                "--timeout", "0"]) == 2
    assert "timeout_s must be in (0, 120]" in capsys.readouterr().err


# ---- qemu -------------------------------------------------------------------------------------

def test_qemu_refusals(monkeypatch, tmp_path, capsys):
    import mecanum.qemu as mq

    assert run(["qemu", str(tmp_path / "none.elf")]) == 2
    assert capsys.readouterr().err == f"mecanum qemu: no QEMU image at {tmp_path / 'none.elf'}: build it with 'make firmware'\n"
    assert run(["qemu", str(_image("robot", "elf"))]) == 2
    assert "is not the QEMU image" in capsys.readouterr().err
    assert run(["qemu", str(_image("qemu", "hex"))]) == 2
    assert "QEMU loads the ELF image" in capsys.readouterr().err
    monkeypatch.setenv("MECANUM_QEMU_PLANT_LIB", str(tmp_path / "none.so"))
    if QEMU is not None:
        assert run(["qemu", "--tcp", "0"]) == 2
        assert "build it with 'make hil-plant' (or run without the plant: --no-plant)" in capsys.readouterr().err
    monkeypatch.setattr(mq.shutil, "which", lambda name: None)
    assert run(["qemu", "--no-plant"]) == 2
    assert capsys.readouterr().err == ("mecanum qemu: qemu-system-arm is not installed (Debian package "
                                       "qemu-system-arm; make setup installs it)\n")


def test_qemu_that_fails_to_start(monkeypatch, tmp_path):
    import mecanum.qemu as mq

    fake = tmp_path / "qemu-system-arm"
    fake.write_text("#!/bin/sh\necho 'qemu-system-arm: -M netduinoplus2: unsupported machine type' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setattr(mq.shutil, "which", lambda name: str(fake))
    with pytest.raises(mq.QemuError, match=r"QEMU exited with status 1 before listening on tcp:127\.0\.0\.1:\d+ "
                                           r"\(.*\): qemu-system-arm: -M netduinoplus2: unsupported machine type"):
        mq.QemuProcess(_image("qemu", "elf")).start()


@needs_qemu
def test_qemu_port_in_use(capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        assert run(["qemu", "--no-plant", "--tcp", str(port)]) == 2
    assert f"TCP port {port} is in use" in capsys.readouterr().err


def _foreground(args: list[str], timeout_s: float = 15.0):
    p = subprocess.Popen([sys.executable, "-m", "mecanum", "qemu", "--tcp", "0", *args], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ready, _, _ = select.select([p.stdout], [], [], timeout_s)
    line = p.stdout.readline() if ready else ""
    return p, line


def _stop(p) -> tuple[int, str]:
    p.send_signal(signal.SIGINT)
    try:
        out, _ = p.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        out, _ = p.communicate()
        pytest.fail(f"mecanum qemu did not stop on SIGINT: {out}")
    return p.returncode, out


@needs_qemu
@pytest.mark.parametrize("plant", [False, True], ids=["no-plant", "plant"])
def test_qemu_in_the_foreground(plant):
    """Prints the address, serves MAVLink there (the identity matches the image), stops on
    Ctrl-C with exit 0; with the plant, through the lockstep server of mecanum.hil.qemu."""
    from mecanum.hil.plant import library_path

    if plant and not library_path().is_file():
        pytest.skip(f"no plant library at {library_path()} (make hil-plant)")
    p, line = _foreground([] if plant else ["--no-plant"])
    try:
        assert " listening: connect with --connect tcp:127.0.0.1:" in line, line
        address = line.split("--connect ")[1].split(";")[0]
        res = mi.confirm(_image("qemu", "elf"), address, timeout_s=10.0)
        assert res["version"] == mi.read_header(_image("qemu", "elf"))["version"]
    finally:
        rc, out = _stop(p)
    assert rc == 0, out
    assert "QEMU stopped" in out


# ---- hil --------------------------------------------------------------------------------------

def test_hil_refusals(monkeypatch, tmp_path, capsys):
    import mecanum.cli as cli

    assert run(["hil", "--target", "bogus"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mecanum hil: target must be one of: ") and err.endswith("got 'bogus'\n")
    monkeypatch.setattr(cli, "hil_suite_dir", lambda: tmp_path / "tests" / "hil")
    assert run(["hil"]) == 2
    assert capsys.readouterr().err == (f"mecanum hil: no HIL suite at {tmp_path / 'tests' / 'hil'}: mecanum hil "
                                       "runs tests/hil of a repository checkout (an installed package does not "
                                       "carry it)\n")


def test_hil_runs_the_suite_with_the_target(capfd):
    if not (ROOT / "tests" / "hil" / "conftest.py").is_file():
        pytest.skip("tests/hil is not in this checkout")
    rc = run(["hil", "--target", "serial:/dev/mecanum-none,115200", "--", "-q", "-p", "no:cacheprovider",
              "-k", "test_target_specs"])
    out = capfd.readouterr().out
    assert rc == 0, out
    assert f"running (in {ROOT}): {sys.executable} -m pytest tests/hil --target serial:/dev/mecanum-none,115200 -q" in out
    assert "1 passed" in out


# ---- docs -------------------------------------------------------------------------------------

def test_docs_embed_the_current_help(monkeypatch):
    """docs/host-tools.md embeds the help of these commands (cli-help blocks): each must be the
    parser's own."""
    import re

    from mecanum.cli import build_parser

    monkeypatch.setenv("COLUMNS", "80")  # argparse wraps to the terminal width
    sub = build_parser()._subparsers._group_actions[0].choices
    fw = sub["firmware"]._subparsers._group_actions[0].choices
    parsers = {"firmware": sub["firmware"], "firmware-flash": fw["flash"], "firmware-confirm": fw["confirm"],
               "qemu": sub["qemu"], "hil": sub["hil"]}
    doc = (ROOT / "docs" / "host-tools.md").read_text()
    assert sorted(re.findall(r"<!-- cli-help:([\w-]+) ", doc)) == sorted(parsers)
    for key, parser in parsers.items():
        block = doc.split(f"<!-- cli-help:{key} ")[1].split(f"<!-- /cli-help:{key} -->")[0]
        assert block.split("```\n")[1] == parser.format_help(), key
