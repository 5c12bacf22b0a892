"""mecanum.bench.layout against the ARM compiler: sizes, offsets and values of test structs.

The structs below are declared once, as C text; cffi parses them for the host and
arm-none-eabi-gcc compiles them for Cortex-M4, and the image exports every sizeof and
offsetof, which the layout computed from the cffi types must reproduce. Values encoded by
the layout are then read back by ARM code.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import cffi
import pytest

from mecanum.bench.arm import ArmRunner
from mecanum.bench.layout import ArmLayout, LayoutError, host_value

ROOT = Path(__file__).resolve().parents[2]
CC = shutil.which("arm-none-eabi-gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="arm-none-eabi-gcc is not installed")

DECLS = """
enum small { SMALL_A = 1, SMALL_B = 200 };
enum neg { NEG_A = -3, NEG_B = 100 };
enum wide { WIDE_A = 70000 };
struct inner { uint8_t a; int64_t b; uint16_t c; };
struct outer {
    char tag;
    enum small e1;
    enum neg e2;
    enum wide e3;
    const struct inner *ptr;
    long l;
    struct inner in[2];
    int32_t arr[3];
    uint64_t last;
    _Bool flag;
};
"""
FIELDS = {"outer": ["tag", "e1", "e2", "e3", "ptr", "l", "in", "arr", "last", "flag"],
          "inner": ["a", "b", "c"]}


@pytest.fixture(scope="module")
def image(tmp_path_factory: pytest.TempPathFactory) -> ArmRunner:
    tmp = tmp_path_factory.mktemp("layout")
    src = tmp / "layout.c"
    lines = ["#include <stdint.h>", "#include <stdbool.h>", "#include <stddef.h>", DECLS,
             '__attribute__((section(".text.bench_api"), used)) uint32_t bench_entry(void) { return 0u; }',
             '#define K(name, v) __attribute__((used)) const uint32_t name = (uint32_t)(v);']
    for s, fields in FIELDS.items():
        lines.append(f"K(size_{s}, sizeof(struct {s}))")
        lines += [f"K(off_{s}_{f}, offsetof(struct {s}, {f}))" for f in fields]
    lines.append("""__attribute__((section(".text.bench_api"), used, noinline))
int32_t read_outer(const struct outer *o, int32_t *out)
{
    out[0] = o->tag; out[1] = (int32_t)o->e1; out[2] = (int32_t)o->e2; out[3] = (int32_t)o->e3;
    out[4] = (int32_t)(uintptr_t)o->ptr; out[5] = (int32_t)o->l;
    out[6] = (int32_t)o->in[1].b; out[7] = (int32_t)(o->in[1].b >> 32); out[8] = o->in[1].c;
    out[9] = o->arr[2]; out[10] = (int32_t)(o->last >> 32); out[11] = o->flag;
    return 0;
}""")
    src.write_text("\n".join(lines) + "\n")
    elf = tmp / "layout.elf"
    subprocess.run([CC, "-mthumb", "-mcpu=cortex-m4", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16",
                    "-O2", "-std=c99", "-Wall", "-Werror", "-nostartfiles", "-T",
                    str(ROOT / "firmware" / "bench" / "bench.ld"), str(src), "-o", str(elf)],
                   check=True, capture_output=True, text=True)
    return ArmRunner(elf, "cortex-m4")


@pytest.fixture(scope="module")
def ffi() -> cffi.FFI:
    f = cffi.FFI()
    f.cdef(DECLS)
    return f


def _const(image: ArmRunner, name: str) -> int:
    return image.read_u32(image.symbol(name).address)


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_sizes_and_offsets_match_the_compiler(image: ArmRunner, ffi: cffi.FFI, name: str) -> None:
    layout = ArmLayout(ffi)
    assert layout.sizeof(f"struct {name}") == _const(image, f"size_{name}")
    offs = layout.offsets(f"struct {name}")
    for f in FIELDS[name]:
        assert offs[f] == _const(image, f"off_{name}_{f}"), f"{name}.{f}"


def test_encoded_values_read_back_on_arm(image: ArmRunner, ffi: cffi.FFI) -> None:
    layout = ArmLayout(ffi)
    host = ffi.new("struct outer *")
    host.tag, host.e1, host.e2, host.e3 = b"\xfb", 200, -3, 70000
    host.l = -123456
    host.arr = [1, 2, -3]
    host.last = 0xDEADBEEF_00000001
    host.flag = True
    getattr(host, "in")[1].b = -(2**40) + 7
    getattr(host, "in")[1].c = 65535
    sentinel = 0x2000_1234
    data = layout.encode("struct outer", host[0], pointer=lambda p: sentinel)
    addr = image.alloc(len(data))
    image.write(addr, data)
    out = image.alloc(48)
    image.call("read_outer", addr, out)
    got = struct.unpack("<12i", image.read(out, 48))
    b_lo, b_hi = struct.unpack("<iI", struct.pack("<q", -(2**40) + 7))
    b_hi = b_hi - 2**32 if b_hi >> 31 else b_hi
    # plain char is unsigned on ARM: 0xFB reads as 251
    assert got == (251, 200, -3, 70000, sentinel, -123456, b_lo, b_hi, 65535, -3,
                   0xDEADBEEF - 2**32, 1)
    back = layout.decode("struct outer", data)
    want = host_value(ffi, "struct outer", host[0], pointer=lambda p: sentinel)
    assert back == want


def test_unsupported_types_are_refused() -> None:
    f = cffi.FFI()
    f.cdef("struct bits { int a : 3; }; struct opaque;")
    layout = ArmLayout(f)
    with pytest.raises(LayoutError, match="bit-fields"):
        layout.sizeof("struct bits")
    with pytest.raises(LayoutError, match="opaque"):
        layout.sizeof("struct opaque")
    with pytest.raises(LayoutError, match="void"):
        layout.sizeof("void")
