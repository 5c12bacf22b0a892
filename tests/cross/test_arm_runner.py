"""The unicorn ARM runner itself: counts, calling convention, memory, errors.

The expected instruction counts are read from the disassembly of a small
self-test image (firmware/bench/selftest/runner_selftest.c) built here for
each target, never typed in: straight-line code executes every instruction of
its disassembly once, and a counted loop costs its body per extra iteration.
"""

from __future__ import annotations

import re
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from mecanum.bench.arm import (
    SCRATCH_BASE,
    ArmArgumentError,
    ArmRunner,
    EmulationFault,
    InstructionLimitExceeded,
)

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / "firmware" / "bench" / "selftest" / "runner_selftest.c"
LINKER_SCRIPT = ROOT / "firmware" / "bench" / "bench.ld"
CC = shutil.which("arm-none-eabi-gcc")
OBJDUMP = shutil.which("arm-none-eabi-objdump")

pytestmark = pytest.mark.skipif(CC is None or OBJDUMP is None,
                                reason="arm-none-eabi-gcc is not installed")

FLAGS = {
    "cortex-m0plus": ["-mcpu=cortex-m0plus", "-mfloat-abi=soft"],
    "cortex-m3": ["-mcpu=cortex-m3", "-mfloat-abi=soft"],
    "cortex-m4": ["-mcpu=cortex-m4", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"],
}
COND_BRANCH = re.compile(r"^b(eq|ne|cs|cc|hs|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le)(\.n|\.w)?$")
BRANCH = re.compile(r"^(b|bl|blx|bx|cbz|cbnz|b\.n|b\.w|b[a-z]{2}(\.n|\.w)?|pop|ldm|it[te]*)$")


def build(tmp: Path, target: str, flags: list[str] | None = None) -> Path:
    elf = tmp / f"selftest-{target}.elf"
    cmd = [CC, "-mthumb", *(flags or FLAGS[target]), "-O2", "-std=c99", "-Wall", "-Werror",
           "-ffunction-sections", "-fdata-sections", "-nostartfiles", "-T", str(LINKER_SCRIPT),
           str(SOURCE), "-o", str(elf), "-lgcc"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return elf


def disassembly(elf: Path, function: str) -> list[tuple[int, str, str]]:
    """(address, mnemonic, operands) of every instruction of ``function``.

    Bounded by the symbol's size, so alignment padding after the return is left out.
    """
    sym = ArmRunner(elf, "cortex-m3").symbol(function)
    out = subprocess.run([OBJDUMP, "-d", "--no-show-raw-insn", str(elf)], check=True,
                         capture_output=True, text=True).stdout
    block = re.search(rf"^[0-9a-f]+ <{re.escape(function)}>:\n(.*?)(?:\n\n|\Z)", out, re.S | re.M)
    assert block, f"{function} not found in the disassembly"
    insns = []
    for line in block.group(1).splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if m and not m.group(2).startswith("."):  # .word: literal pool, not code
            addr = int(m.group(1), 16)
            if sym.address <= addr < sym.address + sym.size:
                insns.append((addr, m.group(2), m.group(3)))
    return insns


@pytest.fixture(scope="module", params=sorted(FLAGS))
def image(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    target = request.param
    return target, build(tmp_path_factory.mktemp(target), target)


def test_straight_line_count_equals_disassembly(image: tuple[str, Path]) -> None:
    target, elf = image
    insns = disassembly(elf, "selftest_straight")
    control = [m for _, m, _ in insns[:-1] if BRANCH.match(m)]
    assert not control, f"selftest_straight is not straight-line on {target}: {control}"
    assert insns[-1][1] == "bx" and insns[-1][2] == "lr"
    runner = ArmRunner(elf, target)
    a, b, c, d = 0x1234, 0xFFFF0001, 77, 0x0BADF00D
    res = runner.call("selftest_straight", a, b, c, d)
    assert res.instructions == len(insns)
    m32 = 0xFFFF_FFFF
    assert res.r0 == ((((a * b) & m32) ^ ((c + (d << 3)) & m32)) - (a >> 5)) & m32


def test_loop_iteration_costs_its_body(image: tuple[str, Path]) -> None:
    target, elf = image
    insns = disassembly(elf, "selftest_loop")
    addrs = [a for a, _, _ in insns]
    backward = [(i, int(ops.split()[0], 16)) for i, (a, m, ops) in enumerate(insns)
                if COND_BRANCH.match(m) and int(ops.split()[0], 16) < a]
    assert len(backward) == 1, f"expected one backward conditional branch in selftest_loop on {target}"
    idx, dest = backward[0]
    body = idx - addrs.index(dest) + 1
    runner = ArmRunner(elf, target)
    counts = [runner.call("selftest_loop", n).instructions for n in (3, 4, 5, 40)]
    assert counts[1] - counts[0] == body
    assert counts[2] - counts[1] == body
    assert counts[3] - counts[0] == 37 * body
    s = 0
    for i in range(40):
        s = (s + i * i + (s >> 3)) & 0xFFFF_FFFF
    assert runner.call("selftest_loop", 40).r0 == s


def test_stack_arguments_and_memory(image: tuple[str, Path]) -> None:
    target, elf = image
    runner = ArmRunner(elf, target)
    args = [11, 22, 33, 44, 55, 0xFFFF_FFFF]
    expected = sum((i + 1) * v for i, v in enumerate(args)) & 0xFFFF_FFFF
    assert runner.call("selftest_six", *args).r0 == expected
    assert runner.call("selftest_six", 1, 2, 3, 4, -5, -6).r0_signed == 1 + 4 + 9 + 16 - 25 - 36

    assert struct.unpack("<I", runner.read_symbol("selftest_data_word"))[0] == 0x12345678
    buf = runner.alloc(4 * 10)
    assert buf >= SCRATCH_BASE
    runner.call("selftest_fill", buf, 10)
    runner.call("selftest_fill", buf, 3)
    assert list(struct.unpack("<10I", runner.read(buf, 40))) == [0xA5A50000 + i for i in range(10)]
    assert runner.read_u32(runner.symbol("selftest_bss_word").address) == 13
    runner.reload()
    assert runner.read_u32(runner.symbol("selftest_bss_word").address) == 0
    assert runner.read(buf, 40) == bytes(40)


def test_inclusive_tracking_of_callees(image: tuple[str, Path]) -> None:
    target, elf = image
    runner = ArmRunner(elf, target)
    inner = runner.call("selftest_inner", 5)
    res = runner.call("selftest_outer", 5, track=["selftest_inner", "selftest_outer"], flat=True)
    assert res.r0 == (5 * 3 + 1) + (6 * 3 + 1)
    assert res.inclusive["selftest_inner"] == 2 * inner.instructions
    assert res.inclusive["selftest_outer"] == res.instructions
    assert sum(res.flat.values()) == res.instructions
    assert res.flat["selftest_inner"] == 2 * inner.instructions


def test_faults_are_reported(image: tuple[str, Path]) -> None:
    target, elf = image
    runner = ArmRunner(elf, target, instruction_limit=10_000)
    with pytest.raises(EmulationFault, match="selftest_load"):
        runner.call("selftest_load", 0x6000_0000)
    with pytest.raises(EmulationFault, match="selftest_trap: .*(Invalid instruction|exception)"):
        runner.call("selftest_trap")
    flag = runner.alloc(4)
    with pytest.raises(InstructionLimitExceeded, match="10000"):
        runner.call("selftest_spin", flag)
    runner.write(flag, struct.pack("<I", 1))
    assert runner.call("selftest_spin", flag).instructions < 10
    with pytest.raises(InstructionLimitExceeded):
        runner.call("selftest_loop", 100_000, instruction_limit=500)


def test_bad_arguments(image: tuple[str, Path]) -> None:
    target, elf = image
    runner = ArmRunner(elf, target)
    with pytest.raises(ArmArgumentError, match="symbol: 'no_such_function'"):
        runner.call("no_such_function")
    with pytest.raises(ArmArgumentError, match="is data"):
        runner.call("selftest_data_word")
    with pytest.raises(ArmArgumentError, match=r"args\[0\]"):
        runner.call("selftest_loop", 1 << 32)
    with pytest.raises(ArmArgumentError, match="track"):
        runner.call("selftest_loop", 1, track=["selftest_data_word"])
    with pytest.raises(ArmArgumentError, match="size"):
        runner.alloc(0)
    with pytest.raises(ArmArgumentError, match="target"):
        ArmRunner(elf, "cortex-m7")
    with pytest.raises(ArmArgumentError, match="elf_path"):
        ArmRunner(elf.with_suffix(".missing"), target)
    with pytest.raises(ArmArgumentError, match="instruction_limit"):
        ArmRunner(elf, target, instruction_limit=0)


def test_m0plus_model_refuses_armv7m_instructions(tmp_path: Path) -> None:
    elf = build(tmp_path, "cortex-m3")
    assert ArmRunner(elf, "cortex-m3").call("selftest_divide", -100, 7).r0_signed == -14
    with pytest.raises(EmulationFault):
        ArmRunner(elf, "cortex-m0plus").call("selftest_divide", -100, 7)


def test_m4_fpu_is_enabled(tmp_path: Path) -> None:
    elf = build(tmp_path, "cortex-m4")
    insns = disassembly(elf, "selftest_fpu")
    assert any(m.startswith("v") for _, m, _ in insns), "selftest_fpu uses no FPU instruction"
    x = 1.5
    for _ in range(6):
        x = x * 1.25 + 0.5
    assert ArmRunner(elf, "cortex-m4").call("selftest_fpu", 6).r0 == int(x)


def test_uncounted_calls_keep_results_and_the_limit(image: tuple[str, Path]) -> None:
    target, elf = image
    runner = ArmRunner(elf, target)
    counted = runner.call("selftest_loop", 50)
    fast = runner.call("selftest_loop", 50, count=False)
    assert fast.r0 == counted.r0 and fast.instructions == -1
    with pytest.raises(InstructionLimitExceeded):
        runner.call("selftest_loop", 100_000, count=False, instruction_limit=counted.instructions)
    with pytest.raises(ArmArgumentError, match="count"):
        runner.call("selftest_loop", 5, count=False, flat=True)
