"""Trajectory evaluation at the edges of its formats: the host build against the Cortex-M0+, M3
and M4 images, bit for bit.

Real segments keep their coefficients far from the limits of mec_traj_coef_t, so the
evaluation's per-CPU paths (the LDM + SMLAL / SMMLAR blocks of Cortex-M3/M4, the 16-bit limb
step of Cortex-M0+, the output rounding, folded or not) would not meet a coefficient sum near
2^31 or the extreme shifts in a benchmark run. Here the coefficients of a loaded segment are
overwritten with such values: a polynomial's magnitudes summing to just below 2^31 (what the
segment check allows), every shift of its range, both rounding forms, at the times 0, 1, T/2,
T - 1 and T of durations on both sides of the powers of two that change the time scale.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from mecanum.bench.arm import ArmRunner
from mecanum.bench.layout import ArmLayout, host_value
from mecanum.fw import core as fwcore

ROOT = Path(__file__).resolve().parents[2]
CPUS = ("cortex-m0plus", "cortex-m3", "cortex-m4")
# 1 ms .. 100 s, with both sides of 2^10, 2^16, 2^25 and 2^26 us
DURATIONS_US = (1000, 1023, 1024, 65535, 65536, 33554431, 33554432, 67108863, 100000000)
TRIALS = 6


@pytest.fixture(scope="module")
def host():
    core = fwcore.load()
    return core.ffi, core.lib


@pytest.fixture(scope="module")
def images():
    runners = {}
    for cpu in CPUS:
        elf = ROOT / "build" / "bench" / "elf" / cpu / "fixed.elf"
        if not elf.is_file():
            pytest.fail(f"{elf} is missing: run `make bench-test-images`")
        runners[cpu] = ArmRunner(elf, cpu, instruction_limit=10**7)
    return runners


def _edge_coefficients(c, rnd: random.Random, trial: int) -> None:
    """Polynomials whose magnitudes sum to 2^31 - 7 (one coefficient takes the rest), all
    zero but the largest in every fourth trial; shifts over their whole ranges."""
    for a in range(3):
        for arr, n in ((c.pos[a], 6), (c.vel[a], 5), (c.acc[a], 4)):
            left = 2**31 - 7
            big = rnd.randrange(n)
            for j in range(n):
                if j != big:
                    v = 0 if trial % 4 == 0 else rnd.randint(-(left // (n + 1)), left // (n + 1))
                    arr[j] = v
                    left -= abs(v)
            arr[big] = -left if rnd.random() < 0.5 else left
        c.pos_shl[a] = rnd.randint(0, 12 if a == 2 else 16)
        c.vel_shr[a] = trial % 7
        c.acc_shr[a] = trial % 9
    c.rounded = (trial // 3) % 2


def test_trajectory_evaluation_at_the_format_edges_is_bit_identical(host, images) -> None:
    ffi, lib = host
    layout = ArmLayout(ffi)
    rnd = random.Random(20261215)
    start = ffi.new("mec_traj_point_t *")
    segs = ffi.new("mec_traj_segment_t[1]")
    checked = 0
    for duration_us in DURATIONS_US:
        segs[0].duration_us = duration_us
        traj = ffi.new("mec_traj_t *")
        assert lib.mec_traj_load(traj, start, segs, 1, ffi.NULL) == 0
        for trial in range(TRIALS):
            _edge_coefficients(traj.coef, rnd, trial)
            for elapsed_us in (0, 1, duration_us // 2, duration_us - 1, duration_us):
                ref = ffi.new("mec_traj_ref_t *")
                assert lib.mec_traj_eval_at(traj, 0, elapsed_us, ref) == 0
                want_ref = host_value(ffi, "mec_traj_ref_t", ref[0])
                motion = None
                if elapsed_us < duration_us:  # inside the segment: the tick's own evaluation
                    traj.elapsed_us = elapsed_us
                    m = ffi.new("mec_traj_motion_t *")
                    lib.mec_traj_eval_motion(traj, m)
                    motion = host_value(ffi, "mec_traj_motion_t", m[0])
                image_traj = layout.encode("mec_traj_t", host_value(ffi, "mec_traj_t", traj[0], lambda p: 0),
                                           lambda p: 0)
                traj.elapsed_us = 0
                for cpu, r in images.items():
                    r.reset_scratch()
                    ta = r.alloc(layout.sizeof("mec_traj_t"))
                    r.write(ta, image_traj)
                    ra = r.alloc(layout.sizeof("mec_traj_ref_t"))
                    # mec_traj_eval_at with the active index: the coefficients in the struct
                    assert r.call("mec_traj_eval_at", ta, 0, elapsed_us, ra, count=False).r0_signed == 0
                    got = layout.decode("mec_traj_ref_t", r.read(ra, layout.sizeof("mec_traj_ref_t")))
                    assert got == want_ref, (cpu, duration_us, trial, elapsed_us, "eval_at")
                    if motion is not None:
                        ma = r.alloc(layout.sizeof("mec_traj_motion_t"))
                        r.call("mec_traj_eval_motion", ta, ma, count=False)
                        got_m = layout.decode("mec_traj_motion_t", r.read(ma, layout.sizeof("mec_traj_motion_t")))
                        assert got_m == motion, (cpu, duration_us, trial, elapsed_us, "eval_motion")
                    checked += 1
    assert checked == len(DURATIONS_US) * TRIALS * 5 * len(CPUS)
