"""The Cortex-M0+, M3 and M4 builds of the core give bit-identical results to the host build.

The same inputs go to the host build (build/host/libmeccore.so through the cffi binding
mecanum.fw.core) and to each ARM build (build/bench/elf/<cpu>/bitexact.elf, the whole
libmeccore.a for that CPU, run under unicorn). Each CPU has its own multiply paths (16-bit
limbs on the M0+, SMLAL on the M3, SMMLAR/SMMULR on the M4), so each is compared. Every
output is compared as a complete struct, field by field, including all the state a function
keeps (geometry, trajectory, odometry, the whole controller), so a change on either side that
alters any bit fails.
Structs are moved between the two ABIs by mecanum.bench.layout (pointers and enums differ in
size); the trajectory's segment pointer is compared as "points at the segment buffer".

Inputs: the robot profiles, random robots (valid and refused), random states over and beyond
the operating envelope, the benchmark's trajectory and random trajectories, golden vectors
from mecanum.fw.vectors when that module provides them.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

from fwcross import body_and_wheels, general_geometry
from mecanum.bench import inputs as bench_inputs
from mecanum.bench.arm import ArmRunner
from mecanum.bench.layout import ArmLayout, host_value
from mecanum.fw import core as fwcore
from mecanum.fw import params as fwp
from mecanum.profiles import load_robot

ROOT = Path(__file__).resolve().parents[2]
CPUS = ("cortex-m4", "cortex-m3", "cortex-m0plus")
CORE = fwcore.load()
FFI, LIB = CORE.ffi, CORE.lib
LAYOUT = ArmLayout(FFI)
SEED = 20261214

I32 = (-(2**31), 2**31 - 1)


class Arm:
    """The image of one CPU, with struct transfer in the ARM layout."""

    def __init__(self, cpu: str) -> None:
        self.cpu = cpu
        self.elf = ROOT / "build" / "bench" / "elf" / cpu / "bitexact.elf"
        if not self.elf.is_file():
            pytest.fail(f"{self.elf} is missing: run `make bench-test-images` (a prerequisite of make test)")
        self.r = ArmRunner(self.elf, cpu, instruction_limit=200_000_000)

    def put(self, ctype: str, value: Any, pointer: Callable[[Any], int] | None = None) -> int:
        addr = self.r.alloc(LAYOUT.sizeof(ctype))
        self.r.write(addr, LAYOUT.encode(ctype, value, pointer))
        return addr

    def put_raw(self, data: bytes) -> int:
        addr = self.r.alloc(max(len(data), 4))
        self.r.write(addr, data)
        return addr

    def get(self, ctype: str, addr: int) -> Any:
        return LAYOUT.decode(ctype, self.r.read(addr, LAYOUT.sizeof(ctype)))

    def call(self, name: str, *args: int) -> int:
        return self.r.call(name, *args, count=False).r0_signed

    def call64(self, name: str, *args: int) -> int:
        res = self.r.call(name, *args, count=False)
        v = res.r0 | (res.r1 << 32)
        return v - (1 << 64) if v >> 63 else v


@pytest.fixture(scope="module", params=CPUS)
def arm(request: pytest.FixtureRequest) -> Arm:
    return Arm(request.param)


@pytest.fixture(autouse=True)
def _fresh_scratch(arm: Arm) -> None:
    arm.r.reset_scratch()


def hv(ctype: str, cdata: Any, pointer: Callable[[Any], int] | None = None) -> Any:
    return host_value(FFI, ctype, cdata, pointer)


def diff(a: Any, b: Any, path: str = "") -> list[str]:
    """Every leaf where two nested values differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in a:
            out += diff(a[k], b.get(k), f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += diff(x, y, f"{path}[{i}]")
        return out
    return [] if a == b else [f"{path}: host {a!r} arm {b!r}"]


def assert_same(what: str, host: Any, arm_value: Any) -> None:
    d = diff(host, arm_value)
    assert not d, f"{what}: host and ARM differ at {len(d)} place(s): " + "; ".join(d[:8])


def i32(rng: np.random.Generator, lo: float, hi: float, frac: int, n: int) -> list[int]:
    return [int(v) for v in np.clip(np.round(rng.uniform(lo, hi, n) * 2.0**frac), *I32)]


def raw32(rng: np.random.Generator, n: int) -> list[int]:
    """Values over the whole int32 range, extremes included."""
    edge = [I32[0], I32[1], 0, -1, 1]
    return [edge[k] if k < len(edge) else int(rng.integers(I32[0], I32[1], endpoint=True))
            for k in (rng.integers(0, 12, n))]


# ---- robots --------------------------------------------------------------------------------

def params_of(name: str, **overrides: int) -> dict:
    return fwp.robot_to_params(CORE, load_robot(name), **overrides)


def random_params(rng: np.random.Generator) -> dict:
    """A random robot: the geometry and masses of the firmware-against-model tests
    (fwcross.general_geometry, body_and_wheels), and every other parameter drawn over its
    whole range, so that every path of the core is compared."""

    def integer(lo: int, hi: int) -> int:
        return int(rng.integers(lo, hi, endpoint=True))

    stall = integer(5_000, 500_000)
    p = params_of("kit-100mm")
    p.update(general_geometry(integer, lambda: rng.random() < 0.6))
    p.update(body_and_wheels(integer))
    p.update({
        "motor_voltage_nom_mv": integer(3_000, 48_000),
        "motor_torque_stall_unm": stall,
        "motor_torque_nom_unm": integer(0, stall - 1),
        "motor_speed_nom_mrad_s": integer(100_000, 2_000_000),
        "gear_ratio_milli": integer(1_000, 100_000),
        "supply_limit_mv": integer(3_000, 48_000),
        "encoder_cpr": integer(64, 200_000),
        "encoder_bits": int(rng.choice([16, 32])),
        "odom_integration": integer(0, 1),
        "control_period_us": int(rng.choice([500, 1000, 2000, 5000])),
        "rate_kp_uv_per_rad_s": integer(0, 200_000),
        "rate_ki_uv_per_rad": integer(0, 2_000_000),
        "slip_threshold_mrad_s": integer(0, 3_000),
    })
    return p


def refused_params() -> list[dict]:
    base = params_of("kit-100mm")
    bad = []
    for field, value in (("wheel_radius_um", 0), ("roller_angle_mdeg", [0, -45000, -45000, 45000]),
                         ("roller_angle_mdeg", [45000] * 4), ("mass_body_mg", -1),
                         ("inertia_body_gcm2", -5), ("motor_torque_nom_unm", 20_000),
                         ("supply_limit_mv", 0), ("encoder_cpr", 2), ("encoder_bits", 24),
                         ("control_period_us", 50), ("odom_integration", 7),
                         ("rate_kp_uv_per_rad_s", -1), ("wheel_x_um", [6_000_000, 1, 2, 3])):
        p = dict(base)
        p[field] = value
        bad.append(p)
    return bad


def geom_pair(arm: Arm, params: dict) -> tuple[int, Any, int, int]:
    """(status, host geom cdata, ARM params address, ARM geom address)."""
    hp = fwp.params_struct(CORE, params)
    hg = FFI.new("mec_geom_t *")
    st = LIB.mec_geom_compute(hp, hg)
    ap = arm.put("mec_robot_params_t", hp[0])
    ag = arm.r.alloc(LAYOUT.sizeof("mec_geom_t"))
    ast = arm.call("mec_geom_compute", ap, ag)
    assert ast == st, f"mec_geom_compute status: host {st}, {arm.cpu} {ast}"
    assert_same("mec_geom_compute", hv("mec_geom_t", hg[0]), arm.get("mec_geom_t", ag))
    return st, hg, ap, ag


def _accepted(params: dict) -> bool:
    return LIB.mec_geom_compute(fwp.params_struct(CORE, params), FFI.new("mec_geom_t *")) == 0


# The kit robot and random robots the core accepts (the others are in the refusal test).
ROBOTS = {"kit-100mm": params_of("kit-100mm")}
_rng = np.random.default_rng(SEED)
for _ in range(200):
    _p = random_params(_rng)
    if _accepted(_p):
        ROBOTS[f"random-{len(ROBOTS)}"] = _p
    if len(ROBOTS) == 4:
        break


def test_enough_random_robots_are_accepted() -> None:
    assert len(ROBOTS) == 4, "fewer than 3 of 200 random robots accepted by mec_geom_compute"


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request: pytest.FixtureRequest, arm: Arm) -> tuple[dict, Any]:
    params = ROBOTS[request.param]
    arm.r.reset_scratch()
    st, hg, _, _ = geom_pair(arm, params)
    if st != 0:
        pytest.fail(f"robot {request.param} refused by mec_geom_compute ({st})")
    return params, hg


# ---- layout ------------------------------------------------------------------------------

STRUCTS = ("mec_robot_params_t", "mec_geom_t", "mec_body_vel_t", "mec_body_acc_t",
           "mec_traj_point_t", "mec_traj_segment_t", "mec_traj_ref_t", "mec_traj_coef_t",
           "mec_traj_t", "mec_pose_t", "mec_odom_t", "mec_ctl_input_t", "mec_ctl_output_t",
           "mec_ctl_t")


@pytest.mark.parametrize("ctype", STRUCTS)
def test_arm_layout_matches_the_image(arm: Arm, ctype: str) -> None:
    name = f"bench_sizeof_{ctype}"
    assert arm.r.has_symbol(name), f"{arm.elf} does not export {name} (firmware/bench/bitexact.c)"
    assert arm.r.read_u32(arm.r.symbol(name).address) == LAYOUT.sizeof(ctype)


def test_the_comparison_sees_one_bit(arm: Arm) -> None:
    """The struct comparison used below fails on a single flipped bit anywhere."""
    _, hg, _, ag = geom_pair(arm, ROBOTS["kit-100mm"])
    host = hv("mec_geom_t", hg[0])
    raw = bytearray(arm.r.read(ag, LAYOUT.sizeof("mec_geom_t")))
    rng = np.random.default_rng(SEED)
    for bit in rng.integers(0, 8 * len(raw), 16):
        flipped = bytearray(raw)
        flipped[bit // 8] ^= 1 << (bit % 8)
        assert diff(host, LAYOUT.decode("mec_geom_t", bytes(flipped))), f"bit {bit} not seen"
    assert not diff(host, LAYOUT.decode("mec_geom_t", bytes(raw)))


# ---- geometry, kinematics, allocation --------------------------------------------------------

def test_geometry_random_and_refused_robots(arm: Arm) -> None:
    rng = np.random.default_rng(SEED + 1)
    statuses = set()
    profiles = [params_of(name) for name in ("kit-100mm", "thesis-sim")]
    for params in profiles + [random_params(rng) for _ in range(25)] + refused_params():
        arm.r.reset_scratch()
        statuses.add(geom_pair(arm, params)[0])
    assert 0 in statuses and len(statuses) > 5, f"too few distinct outcomes: {statuses}"


def _nu_cases(rng: np.random.Generator, n: int) -> list[list[int]]:
    env = [i32(rng, -3.0, 3.0, 24, n), i32(rng, -3.0, 3.0, 24, n), i32(rng, -10.0, 10.0, 24, n)]
    wild = [raw32(rng, n // 4) for _ in range(3)]
    return [list(v) for v in zip(*env)] + [list(v) for v in zip(*wild)]


def test_kinematics(arm: Arm, robot: tuple[dict, Any]) -> None:
    _, hg = robot
    ag = arm.put("mec_geom_t", hg[0])
    rng = np.random.default_rng(SEED + 2)
    nu_h, rate_h = FFI.new("mec_body_vel_t *"), FFI.new("int32_t[4]")
    nu_a, rate_a = arm.r.alloc(12), arm.r.alloc(16)
    for vx, vy, w in _nu_cases(rng, 120):
        nu_h.vx_q24_m_s, nu_h.vy_q24_m_s, nu_h.omega_q24_rad_s = vx, vy, w
        LIB.mec_kin_inverse(hg, nu_h, rate_h)
        arm.r.write(nu_a, LAYOUT.encode("mec_body_vel_t", nu_h[0]))
        arm.call("mec_kin_inverse", ag, nu_a, rate_a)
        assert_same("mec_kin_inverse", list(rate_h), arm.get("int32_t[4]", rate_a))
    rates = [list(v) for v in zip(*(i32(rng, -200.0, 200.0, 16, 120) for _ in range(4)))]
    rates += [list(v) for v in zip(*(raw32(rng, 40) for _ in range(4)))]
    for rate in rates:
        rate_h[0:4] = rate
        LIB.mec_kin_forward(hg, rate_h, nu_h)
        r_h = LIB.mec_kin_residual(hg, rate_h)
        arm.r.write(rate_a, struct.pack("<4i", *rate))
        arm.call("mec_kin_forward", ag, rate_a, nu_a)
        assert_same("mec_kin_forward", hv("mec_body_vel_t", nu_h[0]), arm.get("mec_body_vel_t", nu_a))
        assert arm.call("mec_kin_residual", ag, rate_a) == r_h


def test_allocation(arm: Arm, robot: tuple[dict, Any]) -> None:
    params, hg = robot
    ag = arm.put("mec_geom_t", hg[0])
    rng = np.random.default_rng(SEED + 3)
    nu_h, acc_h = FFI.new("mec_body_vel_t *"), FFI.new("mec_body_acc_t *")
    tq_h, rate_h, volt_h = FFI.new("int32_t[4]"), FFI.new("int32_t[4]"), FFI.new("int32_t[4]")
    nu_a, acc_a, tq_a, rate_a, volt_a = (arm.r.alloc(16) for _ in range(5))
    accs = [list(v) for v in zip(i32(rng, -5, 5, 20, 150), i32(rng, -5, 5, 20, 150),
                                  i32(rng, -20, 20, 20, 150))]
    accs += [list(v) for v in zip(*(raw32(rng, 37) for _ in range(3)))]
    ff_clamped = 0
    for (vx, vy, w), (ax, ay, al) in zip(_nu_cases(rng, 150), accs):
        nu_h.vx_q24_m_s, nu_h.vy_q24_m_s, nu_h.omega_q24_rad_s = vx, vy, w
        acc_h.ax_q20_m_s2, acc_h.ay_q20_m_s2, acc_h.alpha_q20_rad_s2 = ax, ay, al
        LIB.mec_alloc_torques(hg, nu_h, acc_h, tq_h)
        arm.r.write(nu_a, LAYOUT.encode("mec_body_vel_t", nu_h[0]))
        arm.r.write(acc_a, LAYOUT.encode("mec_body_acc_t", acc_h[0]))
        arm.call("mec_alloc_torques", ag, nu_a, acc_a, tq_a)
        assert_same("mec_alloc_torques", list(tq_h), arm.get("int32_t[4]", tq_a))
        LIB.mec_kin_inverse(hg, nu_h, rate_h)
        LIB.mec_alloc_voltages(hg, tq_h, rate_h, volt_h)
        arm.r.write(rate_a, struct.pack("<4i", *rate_h))
        arm.call("mec_alloc_voltages", ag, tq_a, rate_a, volt_a)
        assert_same("mec_alloc_voltages", list(volt_h), arm.get("int32_t[4]", volt_a))
        # the tick's fused feedforward, on these rates and on wild ones (its clamp included)
        for rate in (list(rate_h), raw32(rng, 4)):
            rate_h[0:4] = rate
            LIB.mec_alloc_ff_voltages(hg, nu_h, acc_h, rate_h, volt_h)
            arm.r.write(rate_a, struct.pack("<4i", *rate))
            arm.call("mec_alloc_ff_voltages", ag, nu_a, acc_a, rate_a, volt_a)
            assert_same("mec_alloc_ff_voltages", list(volt_h), arm.get("int32_t[4]", volt_a))
            ff_clamped += sum(abs(v) == 2**29 or v == 2**29 - 1 for v in volt_h)
    assert ff_clamped > 0, "no fused feedforward voltage reached its clamp"
    supply = hg.supply_q16
    volts = [[int(x) for x in rng.uniform(-2.0, 2.0, 4) * supply] for _ in range(300)]
    volts += [list(v) for v in zip(*(raw32(rng, 60) for _ in range(4)))]
    flags_seen = set()
    for v in volts:
        for limit in (supply, max(1, supply // 3), 0, -5):
            volt_h[0:4] = v
            f_h = LIB.mec_alloc_saturate(hg, volt_h, limit)
            arm.r.write(volt_a, struct.pack("<4i", *v))
            f_a = arm.call("mec_alloc_saturate", ag, volt_a, limit) & 0xFFFF_FFFF
            assert f_a == f_h, f"mec_alloc_saturate flags for {v}, limit {limit}"
            assert_same("mec_alloc_saturate", list(volt_h), arm.get("int32_t[4]", volt_a))
            flags_seen.add(f_h)
    assert {0, 1, 3} <= flags_seen


# ---- fixed-point arithmetic and sin/cos -----------------------------------------------------------

def test_sincos_and_wide_arithmetic(arm: Arm) -> None:
    rng = np.random.default_rng(SEED + 4)
    s_h, c_h = FFI.new("int32_t *"), FFI.new("int32_t *")
    s_a, c_a = arm.r.alloc(4), arm.r.alloc(4)
    angles = [0, 1 << 30, 1 << 31, 3 << 30, 0xFFFF_FFFF, (3 << 30) - 1, (3 << 30) + 1]
    angles += [int(a) for a in rng.integers(0, 1 << 32, 400, dtype=np.uint64)]
    for a in angles:
        LIB.mec_sincos(a, s_h, c_h)
        arm.call("mec_sincos", a, s_a, c_a)
        assert (s_h[0], c_h[0]) == struct.unpack("<2i", arm.r.read(s_a, 4) + arm.r.read(c_a, 4)), a
    for _ in range(300):
        a64 = int(rng.integers(-(2**63), 2**63 - 1, endpoint=True))
        b32 = int(rng.integers(I32[0], I32[1], endpoint=True))
        n = int(rng.integers(0, 64))
        lo, hi = a64 & 0xFFFF_FFFF, (a64 >> 32) & 0xFFFF_FFFF
        assert arm.call64("mec_mul_s64_s32_rshr", lo, hi, b32, n) == LIB.mec_mul_s64_s32_rshr(a64, b32, n)
        frm, to = int(rng.integers(0, 63)), int(rng.integers(0, 63))
        assert arm.call64("mec_q_convert_s64", lo, hi, frm, to) == LIB.mec_q_convert_s64(a64, frm, to)
        x = int(rng.integers(I32[0], I32[1], endpoint=True))
        assert arm.call("mec_q_convert_s32", x, frm, to) == LIB.mec_q_convert_s32(x, frm, to)
        q29 = int(rng.integers(-(2**31), 2**31))
        assert arm.call("mec_bangle_from_rad_q29", q29) & 0xFFFF_FFFF == LIB.mec_bangle_from_rad_q29(q29)


# ---- trajectories ------------------------------------------------------------------------------

def _point(rng: np.random.Generator, scale: float = 1.0) -> dict[str, int]:
    u = lambda lim: int(rng.uniform(-lim, lim) * scale)  # noqa: E731
    return {"x_um": u(1e9), "y_um": u(1e9), "psi_urad": u(2e9), "vx_um_s": u(3e6),
            "vy_um_s": u(3e6), "omega_urad_s": u(1e7), "ax_um_s2": u(5e6), "ay_um_s2": u(5e6),
            "alpha_urad_s2": u(2e7)}


def _random_trajectory(rng: np.random.Generator, n: int) -> tuple[dict, list[tuple[int, dict]]]:
    start = _point(rng)
    segs, prev = [], start
    for _ in range(n):
        dur = int(rng.integers(1_000, 400_000))
        end = _point(rng)
        t = dur * 1e-6
        # keep each segment drivable: end near where the start's motion leads
        for ax, v, a in (("x_um", "vx_um_s", "ax_um_s2"), ("y_um", "vy_um_s", "ay_um_s2"),
                         ("psi_urad", "omega_urad_s", "alpha_urad_s2")):
            end[ax] = int(prev[ax] + prev[v] * t + rng.uniform(-0.3, 0.3) * 1e6 * t)
            end[ax] = int(np.clip(end[ax], -1.9e9, 1.9e9))
        segs.append((dur, end))
        prev = end
    return start, segs


class Segments:
    """One segment buffer on both sides, and the pointer map between them."""

    def __init__(self, arm: Arm, segs: list[tuple[int, dict]]) -> None:
        self.host = FFI.new("mec_traj_segment_t[]", max(1, len(segs)))
        for k, (dur, end) in enumerate(segs):
            self.host[k].duration_us = dur
            for f, v in end.items():
                setattr(self.host[k].end, f, v)
        size = LAYOUT.sizeof("mec_traj_segment_t")
        self.arm = arm.r.alloc(size * max(1, len(segs)))
        for k in range(len(segs)):
            arm.r.write(self.arm + k * size, LAYOUT.encode("mec_traj_segment_t", self.host[k]))
        self._host_addr = int(FFI.cast("uintptr_t", self.host))

    def pointer(self, p: Any) -> int:
        """ARM address standing for host pointer p (the buffer itself, or NULL)."""
        addr = int(FFI.cast("uintptr_t", p))
        if addr == 0:
            return 0
        assert addr == self._host_addr, "unexpected pointer in a trajectory struct"
        return self.arm


def _trajectories(rng: np.random.Generator) -> list[tuple[dict, list[tuple[int, dict]]]]:
    cases = [bench_inputs.trajectory()]
    cases += [_random_trajectory(rng, int(rng.integers(1, 6))) for _ in range(8)]
    return cases


def test_trajectory_check_load_advance_eval(arm: Arm) -> None:
    rng = np.random.default_rng(SEED + 5)
    statuses = set()
    for start, segs in _trajectories(rng):
        arm.r.reset_scratch()
        buf = Segments(arm, segs)
        start_h = FFI.new("mec_traj_point_t *", start)
        start_a = arm.put("mec_traj_point_t", start_h[0])
        coef_h, coef_a = FFI.new("mec_traj_coef_t *"), arm.r.alloc(LAYOUT.sizeof("mec_traj_coef_t"))
        st = LIB.mec_traj_segment_check(start_h, buf.host, coef_h)
        assert arm.call("mec_traj_segment_check", start_a, buf.arm, coef_a) == st
        assert_same("mec_traj_segment_check", hv("mec_traj_coef_t", coef_h[0]),
                    arm.get("mec_traj_coef_t", coef_a))
        traj_h = FFI.new("mec_traj_t *")
        traj_a = arm.r.alloc(LAYOUT.sizeof("mec_traj_t"))
        bad_h, bad_a = FFI.new("uint32_t *"), arm.r.alloc(4)
        st = LIB.mec_traj_load(traj_h, start_h, buf.host, len(segs), bad_h)
        assert arm.call("mec_traj_load", traj_a, start_a, buf.arm, len(segs), bad_a) == st
        assert arm.r.read_u32(bad_a) == bad_h[0]
        statuses.add(st)
        assert_same("mec_traj_load", hv("mec_traj_t", traj_h[0], buf.pointer),
                    arm.get("mec_traj_t", traj_a))
        if st != 0:
            continue
        ref_h, ref_a = FFI.new("mec_traj_ref_t *"), arm.r.alloc(LAYOUT.sizeof("mec_traj_ref_t"))
        total = sum(d for d, _ in segs)
        steps = [int(x) for x in rng.integers(1, max(2, total // 25), 40)] + [total]
        for dt in steps:
            done_h = LIB.mec_traj_advance(traj_h, min(dt, 2**32 - 1))
            assert arm.call("mec_traj_advance", traj_a, min(dt, 2**32 - 1)) == done_h
            LIB.mec_traj_eval(traj_h, ref_h)
            arm.call("mec_traj_eval", traj_a, ref_a)
            assert_same("mec_traj_eval", hv("mec_traj_ref_t", ref_h[0]), arm.get("mec_traj_ref_t", ref_a))
            assert_same("mec_traj_advance", hv("mec_traj_t", traj_h[0], buf.pointer),
                        arm.get("mec_traj_t", traj_a))
        seek = int(rng.integers(0, total + 1))
        LIB.mec_traj_seek(traj_h, seek)
        # AAPCS: a 64-bit argument goes in an even register pair (r2:r3 here), r1 unused
        arm.call("mec_traj_seek", traj_a, 0, seek & 0xFFFF_FFFF, seek >> 32)
        assert_same("mec_traj_seek", hv("mec_traj_t", traj_h[0], buf.pointer), arm.get("mec_traj_t", traj_a))
    assert 0 in statuses


# ---- odometry ----------------------------------------------------------------------------------

def test_odometry(arm: Arm, robot: tuple[dict, Any]) -> None:
    params, hg = robot
    rng = np.random.default_rng(SEED + 6)
    for bits, integration in ((32, 0), (16, 1)):
        p = dict(params, encoder_bits=bits, odom_integration=integration)
        arm.r.reset_scratch()
        st, hg2, ap, ag = geom_pair(arm, p)
        assert st == 0
        hp = fwp.params_struct(CORE, p)
        odom_h, odom_a = FFI.new("mec_odom_t *"), arm.r.alloc(LAYOUT.sizeof("mec_odom_t"))
        st = LIB.mec_odom_configure(odom_h, hp, hg2)
        assert arm.call("mec_odom_configure", odom_a, ap, ag) == st == 0
        pose = {"x_q32_m": int(rng.integers(-(2**41), 2**41)), "y_q32_m": int(rng.integers(-(2**41), 2**41)),
                "heading": int(rng.integers(0, 2**64, dtype=np.uint64))}
        counts = [int(c) for c in rng.integers(0, 2**32, 4, dtype=np.uint64)]
        if bits == 16:
            counts = [c & 0xFFFF for c in counts]
        pose_h = FFI.new("mec_pose_t *", pose)
        cnt_h, cnt_a = FFI.new("uint32_t[4]", counts), arm.put_raw(struct.pack("<4I", *counts))
        pose_a = arm.put("mec_pose_t", pose_h[0])
        assert arm.call("mec_odom_reset", odom_a, pose_a, cnt_a) == LIB.mec_odom_reset(odom_h, pose_h, cnt_h)
        assert_same("mec_odom_reset", hv("mec_odom_t", odom_h[0]), arm.get("mec_odom_t", odom_a))
        cpr = p["encoder_cpr"]
        for step in range(150):
            if step % 50 == 49:
                delta = [int(d) for d in rng.integers(-(2**25), 2**25, 4)]  # refused steps
            else:
                rate = rng.uniform(-40, 40) + rng.normal(0, 3, 4)
                delta = [int(round(r * cpr * p["control_period_us"] * 1e-6 / (2 * np.pi))) for r in rate]
            mask = 0xFFFF if bits == 16 else 0xFFFF_FFFF
            counts = [(c + d) & mask for c, d in zip(counts, delta)]
            cnt_h[0:4] = counts
            arm.r.write(cnt_a, struct.pack("<4I", *counts))
            st = LIB.mec_odom_update(odom_h, cnt_h)
            assert arm.call("mec_odom_update", odom_a, cnt_a) == st
            assert_same(f"mec_odom_update step {step}", hv("mec_odom_t", odom_h[0]), arm.get("mec_odom_t", odom_a))
            heading = LIB.mec_pose_heading(FFI.addressof(odom_h[0], "pose"))
            assert arm.call("mec_pose_heading", odom_a + LAYOUT.offsets("mec_odom_t")["pose"]) & 0xFFFF_FFFF == heading


# ---- the full control tick -------------------------------------------------------------------

def test_control_tick(arm: Arm, robot: tuple[dict, Any]) -> None:
    params, _ = robot
    rng = np.random.default_rng(SEED + 7)
    hp = fwp.params_struct(CORE, params)
    ap = arm.put("mec_robot_params_t", hp[0])
    for case, (start, segs) in enumerate(_trajectories(rng)[:4]):
        buf = Segments(arm, segs)
        ctl_h, ctl_a = FFI.new("mec_ctl_t *"), arm.r.alloc(LAYOUT.sizeof("mec_ctl_t"))
        pose_h = FFI.new("mec_pose_t *", {"x_q32_m": start["x_um"] * 4295, "y_q32_m": start["y_um"] * 4295,
                                          "heading": 0x1234_5678_9ABC_DEF0})
        counts = [int(c) for c in rng.integers(0, 2**32, 4, dtype=np.uint64)]
        in_h = FFI.new("mec_ctl_input_t *", {"enc_counts": counts})
        pose_a, in_a = arm.put("mec_pose_t", pose_h[0]), arm.put("mec_ctl_input_t", in_h[0])
        st = LIB.mec_control_init(ctl_h, hp, pose_h, in_h.enc_counts)
        assert arm.call("mec_control_init", ctl_a, ap, pose_a, in_a) == st == 0
        start_h = FFI.new("mec_traj_point_t *", start)
        start_a = arm.put("mec_traj_point_t", start_h[0])
        bad_h, bad_a = FFI.new("uint32_t *"), arm.r.alloc(4)
        st = LIB.mec_control_start(ctl_h, start_h, buf.host, len(segs), bad_h)
        assert arm.call("mec_control_start", ctl_a, start_a, buf.arm, len(segs), bad_a) == st
        out_h, out_a = FFI.new("mec_ctl_output_t *"), arm.r.alloc(LAYOUT.sizeof("mec_ctl_output_t"))
        cpr, period = params["encoder_cpr"], params["control_period_us"] * 1e-6
        ticks = 300 if case == 0 else 60
        for k in range(ticks):
            # encoders follow the last reference, with noise and, now and then, a glitch
            rate = np.array(list(out_h.rate_ref_q16)) / 65536.0 + rng.normal(0, 2.0, 4)
            delta = np.round(rate * cpr * period / (2 * np.pi)).astype(np.int64)
            if k % 97 == 96:
                delta[int(rng.integers(0, 4))] += 2**25
            counts = [int((c + d) & 0xFFFF_FFFF) for c, d in zip(counts, delta)]
            in_h.enc_counts[0:4] = counts
            arm.r.write(in_a, struct.pack("<4I", *counts))
            for fn in ("mec_control_tick", "mec_control_odometry"):  # the period's two calls
                st = getattr(LIB, fn)(ctl_h, in_h, out_h)
                assert arm.call(fn, ctl_a, in_a, out_a) == st
                assert_same(f"{fn} {case}/{k} output", hv("mec_ctl_output_t", out_h[0]),
                            arm.get("mec_ctl_output_t", out_a))
                assert_same(f"{fn} {case}/{k} state", hv("mec_ctl_t", ctl_h[0], buf.pointer),
                            arm.get("mec_ctl_t", ctl_a))
        if case == 0:
            LIB.mec_control_stop(ctl_h)
            arm.call("mec_control_stop", ctl_a)
            assert_same("mec_control_stop", hv("mec_ctl_t", ctl_h[0], buf.pointer), arm.get("mec_ctl_t", ctl_a))


def test_slip_residual_at_its_clamp(arm: Arm) -> None:
    """The slip residual n . rate_meas where it is clamped to +-2^30 (16384 rad/s): a fast,
    coarse-encoder robot whose wheels turn against each other along the null vector, every step
    farther, so that the residual grows through the clamp, first one way, then the other; the
    same outputs and state on every
    CPU as on the host, and the clamp is reached."""
    params = params_of("kit-100mm", motor_voltage_nom_mv=3_000, motor_speed_nom_mrad_s=2_000_000,
                       gear_ratio_milli=1_000, supply_limit_mv=48_000, encoder_cpr=64, encoder_bits=32,
                       control_period_us=500)
    st, hg, ap, _ = geom_pair(arm, params)
    assert st == 0
    assert hg.rate_plaus_q16 == 2**30, "the plausibility limit must let the rates reach the clamp"
    hp = fwp.params_struct(CORE, params)
    counts = [1_000, 2_000_000, 3, 4_000_000_000]
    pose_h = FFI.new("mec_pose_t *", {"x_q32_m": 0, "y_q32_m": 0, "heading": 0})
    in_h = FFI.new("mec_ctl_input_t *", {"enc_counts": counts})
    pose_a, in_a = arm.put("mec_pose_t", pose_h[0]), arm.put("mec_ctl_input_t", in_h[0])
    ctl_h, ctl_a = FFI.new("mec_ctl_t *"), arm.r.alloc(LAYOUT.sizeof("mec_ctl_t"))
    assert LIB.mec_control_init(ctl_h, hp, pose_h, in_h.enc_counts) == 0
    assert arm.call("mec_control_init", ctl_a, ap, pose_a, in_a) == 0
    out_h, out_a = FFI.new("mec_ctl_output_t *"), arm.r.alloc(LAYOUT.sizeof("mec_ctl_output_t"))
    sign = [1 if n >= 0 else -1 for n in hg.null_q30]
    clamped = {1: 0, -1: 0}
    for k in list(range(1, 80)) + list(range(-1, -80, -1)):
        counts = [(c + s * k) & 0xFFFF_FFFF for c, s in zip(counts, sign)]
        in_h.enc_counts[0:4] = counts
        arm.r.write(in_a, struct.pack("<4I", *counts))
        for fn in ("mec_control_tick", "mec_control_odometry"):
            st = getattr(LIB, fn)(ctl_h, in_h, out_h)
            assert arm.call(fn, ctl_a, in_a, out_a) == st
            assert_same(f"{fn} {k} output", hv("mec_ctl_output_t", out_h[0]), arm.get("mec_ctl_output_t", out_a))
            assert_same(f"{fn} {k} state", hv("mec_ctl_t", ctl_h[0]), arm.get("mec_ctl_t", ctl_a))
        if st == 0:
            acc = sum(n * r for n, r in zip(hg.null_q30, out_h.rate_meas_q16))
            if abs(acc) >= 2**60:
                clamped[1 if acc > 0 else -1] += 1
    assert min(clamped.values()) > 10, f"the slip residual reached its clamp too rarely (ticks per sign: {clamped})"


# ---- golden vectors --------------------------------------------------------------------------

def _vector_texts() -> dict[str, str]:
    try:
        from mecanum.fw import vectors
    except ImportError:
        return {}
    makers = {"kinematics": lambda: vectors.kinematics_vectors(CORE),
              "alloc": lambda: vectors.alloc_vectors(CORE),
              "traj": vectors.traj_vectors,
              "odometry": lambda: vectors.odometry_vectors(CORE)}
    return {k: f() for k, f in makers.items()}


def _parse(text: str) -> list[tuple[dict | None, str, list[str], list[list[str]]]]:
    """(robot params, section, header tokens, record lines) for every section of a vector file."""
    rows = {r.name: r for r in fwp.param_table(CORE)}
    lines = [ln.split() for ln in text.splitlines() if ln.strip()]
    assert lines[0][0] == "MECVEC" and lines[-1] == ["END"]
    out, params, i = [], None, 1
    while lines[i] != ["END"]:
        head = lines[i]
        if head[0] == "ROBOT":
            params = fwp.default_params(CORE)
            for name, value in lines[i + 1:i + 1 + int(head[2])]:
                row = rows[name]
                if row.element is None:
                    params[row.field] = int(value)
                else:
                    params[row.field][row.element] = int(value)
            i += 1 + int(head[2])
        elif head[0] == "TRAJ":
            nseg = int(head[1])
            body = lines[i + 1:i + 2 + nseg]
            ev = lines[i + 2 + nseg]
            assert ev[0] == "EVAL"
            body += lines[i + 3 + nseg:i + 3 + nseg + int(ev[1])]
            out.append((None, "TRAJ", head, body))
            i += 3 + nseg + int(ev[1])
        elif head[0] == "ODOM":
            steps = int(head[3])
            out.append((params, "ODOM", head, lines[i + 1:i + 3 + steps]))
            i += 3 + steps
        else:
            n = int(head[1])
            out.append((params, head[0], head, lines[i + 1:i + 1 + n]))
            i += 1 + n
    return out


VECTORS = _vector_texts()


@pytest.mark.skipif(not VECTORS, reason="mecanum.fw.vectors is not part of this checkout")
@pytest.mark.parametrize("kind", ["kinematics", "alloc", "traj", "odometry"])
def test_golden_vectors_replay_bit_identically(arm: Arm, kind: str) -> None:
    sections = _parse(VECTORS[kind])
    assert sections, f"no sections in the {kind} vectors"
    replayed = 0
    for params, name, head, records in sections:
        arm.r.reset_scratch()
        if params is not None:
            # Same status and same (untouched) geometry on both sides is all this test asks;
            # whether the robot should be accepted is for the vector replay of tests/firmware.
            st, hg, ap, ag = geom_pair(arm, params)
            if st != 0:
                continue
        replayed += 1
        if name == "IK":
            nu_h, rate_h = FFI.new("mec_body_vel_t *"), FFI.new("int32_t[4]")
            nu_a, rate_a = arm.r.alloc(12), arm.r.alloc(16)
            for rec in records:
                nu_h.vx_q24_m_s, nu_h.vy_q24_m_s, nu_h.omega_q24_rad_s = (int(t) for t in rec[:3])
                LIB.mec_kin_inverse(hg, nu_h, rate_h)
                arm.r.write(nu_a, LAYOUT.encode("mec_body_vel_t", nu_h[0]))
                arm.call("mec_kin_inverse", ag, nu_a, rate_a)
                assert_same(f"IK {rec[:3]}", list(rate_h), arm.get("int32_t[4]", rate_a))
        elif name == "FK":
            rate_h, nu_h = FFI.new("int32_t[4]"), FFI.new("mec_body_vel_t *")
            rate_a, nu_a = arm.r.alloc(16), arm.r.alloc(12)
            for rec in records:
                rate = [int(t) for t in rec[:4]]
                rate_h[0:4] = rate
                arm.r.write(rate_a, struct.pack("<4i", *rate))
                LIB.mec_kin_forward(hg, rate_h, nu_h)
                arm.call("mec_kin_forward", ag, rate_a, nu_a)
                assert_same(f"FK {rate}", hv("mec_body_vel_t", nu_h[0]), arm.get("mec_body_vel_t", nu_a))
                assert arm.call("mec_kin_residual", ag, rate_a) == LIB.mec_kin_residual(hg, rate_h)
        elif name == "FF":
            nu_h, acc_h = FFI.new("mec_body_vel_t *"), FFI.new("mec_body_acc_t *")
            tq_h, rate_h, volt_h = (FFI.new("int32_t[4]") for _ in range(3))
            nu_a, acc_a, tq_a, rate_a, volt_a = (arm.r.alloc(16) for _ in range(5))
            for rec in records:
                v = [int(t) for t in rec[:6]]
                nu_h.vx_q24_m_s, nu_h.vy_q24_m_s, nu_h.omega_q24_rad_s = v[:3]
                acc_h.ax_q20_m_s2, acc_h.ay_q20_m_s2, acc_h.alpha_q20_rad_s2 = v[3:]
                LIB.mec_kin_inverse(hg, nu_h, rate_h)
                LIB.mec_alloc_torques(hg, nu_h, acc_h, tq_h)
                LIB.mec_alloc_voltages(hg, tq_h, rate_h, volt_h)
                arm.r.write(nu_a, LAYOUT.encode("mec_body_vel_t", nu_h[0]))
                arm.r.write(acc_a, LAYOUT.encode("mec_body_acc_t", acc_h[0]))
                arm.call("mec_kin_inverse", ag, nu_a, rate_a)
                arm.call("mec_alloc_torques", ag, nu_a, acc_a, tq_a)
                arm.call("mec_alloc_voltages", ag, tq_a, rate_a, volt_a)
                assert_same(f"FF torques {v}", list(tq_h), arm.get("int32_t[4]", tq_a))
                assert_same(f"FF voltages {v}", list(volt_h), arm.get("int32_t[4]", volt_a))
        elif name == "SAT":
            volt_h, volt_a = FFI.new("int32_t[4]"), arm.r.alloc(16)
            for rec in records:
                v, limit = [int(t) for t in rec[:4]], int(rec[4])
                volt_h[0:4] = v
                arm.r.write(volt_a, struct.pack("<4i", *v))
                f_h = LIB.mec_alloc_saturate(hg, volt_h, limit)
                assert arm.call("mec_alloc_saturate", ag, volt_a, limit) == f_h
                assert_same(f"SAT {v}", list(volt_h), arm.get("int32_t[4]", volt_a))
        elif name == "TRAJ":
            start = dict(zip(bench_inputs._WIRE_FIELDS, (int(t) for t in records[0][1:10])))
            nseg = int(head[1])
            segs = [(int(r[1]), dict(zip(bench_inputs._WIRE_FIELDS, (int(t) for t in r[2:11]))))
                    for r in records[1:1 + nseg]]
            buf = Segments(arm, segs)
            start_h = FFI.new("mec_traj_point_t *", start)
            start_a = arm.put("mec_traj_point_t", start_h[0])
            traj_h, traj_a = FFI.new("mec_traj_t *"), arm.r.alloc(LAYOUT.sizeof("mec_traj_t"))
            ref_h, ref_a = FFI.new("mec_traj_ref_t *"), arm.r.alloc(LAYOUT.sizeof("mec_traj_ref_t"))
            st = LIB.mec_traj_load(traj_h, start_h, buf.host, nseg, FFI.NULL)
            assert arm.call("mec_traj_load", traj_a, start_a, buf.arm, nseg, 0) == st
            assert_same("TRAJ load", hv("mec_traj_t", traj_h[0], buf.pointer), arm.get("mec_traj_t", traj_a))
            for rec in (records[1 + nseg:] if st == 0 else []):
                t_us = int(rec[0])
                LIB.mec_traj_seek(traj_h, t_us)
                arm.call("mec_traj_seek", traj_a, 0, t_us & 0xFFFF_FFFF, t_us >> 32)
                LIB.mec_traj_eval(traj_h, ref_h)
                arm.call("mec_traj_eval", traj_a, ref_a)
                assert_same(f"TRAJ t={t_us}", hv("mec_traj_ref_t", ref_h[0]), arm.get("mec_traj_ref_t", ref_a))
                assert_same(f"TRAJ t={t_us} state", hv("mec_traj_t", traj_h[0], buf.pointer),
                            arm.get("mec_traj_t", traj_a))
        elif name == "ODOM":
            hp = fwp.params_struct(CORE, params)
            odom_h, odom_a = FFI.new("mec_odom_t *"), arm.r.alloc(LAYOUT.sizeof("mec_odom_t"))
            assert arm.call("mec_odom_configure", odom_a, ap, ag) == LIB.mec_odom_configure(odom_h, hp, hg) == 0
            x, y, heading = (int(t) for t in records[0][1:4])
            pose_h = FFI.new("mec_pose_t *", {"x_q32_m": x, "y_q32_m": y, "heading": heading})
            counts = [int(t) for t in records[1][1:5]]
            cnt_h, cnt_a = FFI.new("uint32_t[4]", counts), arm.put_raw(struct.pack("<4I", *counts))
            pose_a = arm.put("mec_pose_t", pose_h[0])
            assert arm.call("mec_odom_reset", odom_a, pose_a, cnt_a) == LIB.mec_odom_reset(odom_h, pose_h, cnt_h)
            for k, rec in enumerate(records[2:]):
                counts = [int(t) for t in rec[:4]]
                cnt_h[0:4] = counts
                arm.r.write(cnt_a, struct.pack("<4I", *counts))
                assert arm.call("mec_odom_update", odom_a, cnt_a) == LIB.mec_odom_update(odom_h, cnt_h)
                if k % 10 == 0 or k == len(records) - 3:
                    assert_same(f"ODOM step {k}", hv("mec_odom_t", odom_h[0]), arm.get("mec_odom_t", odom_a))
            assert_same("ODOM final", hv("mec_odom_t", odom_h[0]), arm.get("mec_odom_t", odom_a))
        else:
            pytest.fail(f"unknown vector section {name} in the {kind} vectors")
    assert replayed, f"every robot of the {kind} vectors was refused: nothing replayed"
