"""Fixed-point arithmetic of the core (mec_fix.h) against exact Python integers.

Python's integers are unbounded, so every contract of mec_fix.h (rounding rule, saturation,
shift clamping, wrap-around of binary angles) has an exact reference here; hypothesis draws
the operands, with the extremes of each type always among the candidates.
"""

from __future__ import annotations

import math
from fractions import Fraction

from hypothesis import example, given, settings
from hypothesis import strategies as st

from mecanum.fw import core as fwcore
from mecanum.fw.q import bangle_to_rad, rad_to_bangle

PROPS = settings(max_examples=300, deadline=None, derandomize=True, database=None)

I32 = st.integers(-(2**31), 2**31 - 1)
I64 = st.integers(-(2**63), 2**63 - 1)
U32 = st.integers(0, 2**32 - 1)
SHIFT = st.integers(0, 80)


def sat(x: int, bits: int) -> int:
    return max(-(2 ** (bits - 1)), min(2 ** (bits - 1) - 1, x))


def rshr(x: int, n: int) -> int:
    """floor(x / 2^n + 1/2), exact."""
    return x if n == 0 else (x + (1 << (n - 1))) >> n


CORE = fwcore.load()
FFI, LIB = CORE.ffi, CORE.lib


@PROPS
@given(I64)
def test_sat_s32(x):
    assert LIB.mec_sat_s32(x) == sat(x, 32)


@PROPS
@given(I32, I32)
@example(-(2**31), -(2**31))
@example(2**31 - 1, 2**31 - 1)
def test_saturating_add_sub_neg_abs(a, b):
    assert LIB.mec_add_sat_s32(a, b) == sat(a + b, 32)
    assert LIB.mec_sub_sat_s32(a, b) == sat(a - b, 32)
    assert LIB.mec_neg_sat_s32(a) == sat(-a, 32)
    assert LIB.mec_abs_sat_s32(a) == sat(abs(a), 32)


@PROPS
@given(I64, I64)
@example(-(2**63), 2**63 - 1)
def test_saturating_add_sub_s64(a, b):
    assert LIB.mec_add_sat_s64(a, b) == sat(a + b, 64)
    assert LIB.mec_sub_sat_s64(a, b) == sat(a - b, 64)


@PROPS
@given(I32, I32, I32)
def test_clamp(x, lo, hi):
    expect = lo if lo > hi else max(lo, min(hi, x))
    assert LIB.mec_clamp_s32(x, lo, hi) == expect


@PROPS
@given(I32, I64, SHIFT)
@example(-(2**31), -(2**63), 31)
@example(2**31 - 1, 2**63 - 1, 1)
@example(2**30, 2**62, 32)
@example(2**30, 2**62, 64)
def test_shifts_floor_round_and_saturate(x32, x64, n):
    n32, n64 = min(n, 31), min(n, 63)
    assert LIB.mec_asr_s32(x32, n) == x32 >> n32
    assert LIB.mec_asr_s64(x64, n) == x64 >> n64
    # The rounding shift is exact for every n (header: floor(x / 2^n + 1/2)), beyond the width too.
    assert LIB.mec_rshr_s32(x32, n) == rshr(x32, n)
    assert LIB.mec_rshr_s64(x64, n) == rshr(x64, n)
    assert LIB.mec_shl_sat_s32(x32, n) == sat(x32 << n32, 32)
    assert LIB.mec_shl_sat_s64(x64, n) == sat(x64 << n64, 64)


@PROPS
@given(I32, I32, st.integers(0, 63))
@example(-(2**31), -(2**31), 0)
@example(-(2**31), -(2**31), 31)
def test_multiplies(a, b, n):
    assert LIB.mec_mul_s32_s64(a, b) == a * b
    if n <= 31:
        assert LIB.mec_mul_q_s32(a, b, n) == sat(rshr(a * b, n), 32)


@PROPS
@given(I64, I32, st.integers(0, 63))
@example(-(2**63), -(2**31), 0)
@example(-(2**63), -(2**31), 63)
@example(2**63 - 1, -(2**31), 30)
@example(-(2**63), 1, 1)
def test_mul_s64_s32_rshr_uses_the_full_product(a, b, n):
    assert LIB.mec_mul_s64_s32_rshr(a, b, n) == sat(rshr(a * b, n), 64)


@PROPS
@given(I32, I64, st.integers(0, 62), st.integers(0, 62))
def test_q_convert(x32, x64, frm, to):
    def conv(x: int, bits: int) -> int:
        return sat(x << (to - frm), bits) if to >= frm else rshr(x, frm - to)

    assert LIB.mec_q_convert_s32(x32, frm, to) == sat(conv(x32, 64), 32)
    assert LIB.mec_q_convert_s64(x64, frm, to) == conv(x64, 64)


@PROPS
@given(U32)
def test_signed_views(u):
    assert LIB.mec_s32_from_u32(u) == (u - 2**32 if u >= 2**31 else u)
    u16 = u & 0xFFFF
    assert LIB.mec_s32_from_u16(u16) == (u16 - 2**16 if u16 >= 2**15 else u16)


@PROPS
@given(U32, U32)
@example(0, 2**31)
@example(2**31, 0)
def test_bangle_diff_wraps_to_half_turn(a, b):
    d = (a - b) % 2**32
    assert LIB.mec_bangle_diff(a, b) == (d - 2**32 if d >= 2**31 else d)


# Exact value of pi to far beyond double precision, for correctly-rounded references.
_PI = Fraction(
    "3.14159265358979323846264338327950288419716939937510582097494459230781640628620899863")


@PROPS
@given(I32)
@example(0)
@example(-(2**31))
@example(2**31 - 1)
def test_bangle_from_rad_within_one_unit(rad_q29):
    # The core multiplies by 4/pi rounded to Q32, which adds up to 1/4 unit to the 1/2 unit
    # of rounding at |x| = 4 rad: the result is within one unit, not always the nearest.
    exact = Fraction(rad_q29, 2**29) * 2**32 / (2 * _PI)
    got = LIB.mec_bangle_from_rad_q29(rad_q29)
    err = (Fraction(got) - exact + 2**31) % 2**32 - 2**31  # modulo one turn
    assert abs(err) < 1
    # Odd symmetry, as the header promises (ties away from zero).
    if rad_q29 != -(2**31):
        assert LIB.mec_bangle_from_rad_q29(-rad_q29) == (-got) % 2**32
    # The Python conversion helper agrees within one unit (it works in doubles).
    assert abs(((rad_to_bangle(rad_q29 / 2**29) - got + 2**31) % 2**32) - 2**31) <= 1


@PROPS
@given(U32)
@example(2**31)
@example(3 * 2**30)
def test_bangle_to_rad_within_one_unit(angle):
    # pi/4 rounded to Q32 adds up to 1/4 unit to the rounding at +-pi (see above).
    signed = angle - 2**32 if angle >= 2**31 else angle
    exact = Fraction(signed, 2**32) * 2 * _PI * 2**29
    got = LIB.mec_bangle_to_rad_q29(angle)
    assert abs(Fraction(got) - exact) < 1
    assert -_PI * 2**29 <= got < _PI * 2**29
    assert abs(bangle_to_rad(angle) - got / 2**29) <= 2**-29


# ---- sin and cos of binary angles ------------------------------------------------------------

SINCOS_TOL = 1e-8  # mec_fix.h promises |error| <= 1e-8 (the issue asks for 1e-6)


def _exact_sin_cos(angle: int) -> tuple[float, float]:
    # The angle in turns is exact; math.sin of the double radian value errs by ~1e-16.
    rad = (angle / 2**32) * 2 * math.pi
    return math.sin(rad), math.cos(rad)


@PROPS
@given(U32)
@example(3 * 2**30)          # -90 deg, where a well-known fixed-point cosine breaks
@example(3 * 2**30 - 1)
@example(3 * 2**30 + 1)
@example(2**32 - 1)
def test_sin_cos_within_1e_8_everywhere(angle):
    s, c = _exact_sin_cos(angle)
    sq, cq = LIB.mec_sin_q30(angle), LIB.mec_cos_q30(angle)
    assert abs(sq / 2**30 - s) <= SINCOS_TOL
    assert abs(cq / 2**30 - c) <= SINCOS_TOL
    assert -(2**30) <= sq <= 2**30 and -(2**30) <= cq <= 2**30
    ps, pc = FFI.new("int32_t *"), FFI.new("int32_t *")
    LIB.mec_sincos(angle, ps, pc)
    assert (ps[0], pc[0]) == (sq, cq)


@PROPS
@given(st.integers(0, 3), st.integers(-4096, 4096))
def test_sin_cos_near_every_quadrant_edge(quadrant, offset):
    angle = (quadrant * 2**30 + offset) % 2**32
    s, c = _exact_sin_cos(angle)
    assert abs(LIB.mec_sin_q30(angle) / 2**30 - s) <= SINCOS_TOL
    assert abs(LIB.mec_cos_q30(angle) / 2**30 - c) <= SINCOS_TOL


def test_sin_cos_exact_at_multiples_of_90_deg():
    one = LIB.MEC_UNIT_ONE
    assert [LIB.mec_sin_q30(q * 2**30) for q in range(4)] == [0, one, 0, -one]
    assert [LIB.mec_cos_q30(q * 2**30) for q in range(4)] == [one, 0, -one, 0]
