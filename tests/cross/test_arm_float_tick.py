"""The float benchmark tick computes the same thing on every target as on the host.

The instruction counts of ``make bench`` are only worth something if the code that was
counted does its job, so the float images (build/bench/elf/<cpu>/float.elf) are run tick by
tick and their outputs compared with a host build of the same sources
(firmware/bench/harness_float.c, float_tick.c, bench_plant.c):

- Cortex-M0+ and M3 (soft-float: libgcc's correctly rounded IEEE single operations, no fused
  multiply-add) must match the host's SSE single precision bit for bit;
- Cortex-M4 (FPU; gcc contracts a * b + c into a fused VFMA, rounded once) must agree within
  float rounding.
The outputs also have to be plausible against the double-precision model: the feedforward
voltages of the first tick are compared with mecanum.model's minimum-energy voltages.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mecanum.bench.arm import ArmRunner
from mecanum.bench import inputs as bench_inputs
from mecanum.model.allocation import feedforward
from mecanum.profiles import load_robot

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "firmware" / "bench"
GEN = ROOT / "build" / "bench" / "gen"
ELF_DIR = ROOT / "build" / "bench" / "elf"
CPUS = ("cortex-m0plus", "cortex-m3", "cortex-m4")
# ft_output_t: volt, volt_ff, torque_ff, rate_ref, rate_meas (4 each), slip, flags, nu_ref,
# acc_ref (3 each), ref (9): 37 4-byte fields.
FIELDS = 37
FLAGS_INDEX = 21
TICKS = 120


def _images_present() -> None:
    missing = [p for p in [GEN / "bench_inputs.h", *(ELF_DIR / c / "float.elf" for c in CPUS)]
               if not p.is_file()]
    if missing:
        pytest.fail(f"missing {', '.join(map(str, missing))}: run `make bench-test-images`")


@pytest.fixture(scope="module")
def host_outputs(tmp_path_factory: pytest.TempPathFactory) -> np.ndarray:
    _images_present()
    cc = shutil.which("gcc")
    assert cc, "gcc is needed for the host build of the float tick"
    exe = tmp_path_factory.mktemp("float-host") / "float_host"
    subprocess.run([cc, "-O2", "-std=c99", "-ffp-contract=off", "-Wall", "-Werror",
                    f"-I{ROOT / 'firmware' / 'core' / 'include'}", f"-I{BENCH}", f"-I{GEN}",
                    str(BENCH / "harness_float.c"), str(BENCH / "float_tick.c"),
                    str(BENCH / "bench_plant.c"), str(BENCH / "selftest" / "float_host_main.c"),
                    "-o", str(exe)], check=True, capture_output=True, text=True)
    raw = subprocess.run([str(exe)], check=True, capture_output=True).stdout
    out = np.frombuffer(raw, dtype="<u4")
    assert out.size % FIELDS == 0, "host ft_output_t is not 37 words"
    return out.reshape(-1, FIELDS)


def arm_outputs(cpu: str, ticks: int) -> np.ndarray:
    runner = ArmRunner(ELF_DIR / cpu / "float.elf", cpu)
    out_sym = runner.symbol("bench_out")
    assert out_sym.size == 4 * FIELDS
    assert runner.call("bench_setup", count=False).r0_signed == 0
    rows = []
    for _ in range(ticks):
        runner.call("bench_plant", count=False)
        assert runner.call("bench_tick", count=False).r0_signed >= 0
        rows.append(np.frombuffer(runner.read(out_sym.address, out_sym.size), dtype="<u4"))
    return np.array(rows)


@pytest.mark.parametrize("cpu", ["cortex-m0plus", "cortex-m3"])
def test_soft_float_targets_match_the_host_bit_for_bit(cpu: str, host_outputs: np.ndarray) -> None:
    arm = arm_outputs(cpu, TICKS)
    bad = np.argwhere(arm != host_outputs[:TICKS])
    assert bad.size == 0, f"{cpu}: first differences (tick, word) {bad[:5].tolist()}"


def test_fpu_target_agrees_within_rounding(host_outputs: np.ndarray) -> None:
    arm = arm_outputs("cortex-m4", TICKS)
    host = host_outputs[:TICKS]
    assert np.array_equal(arm[:, FLAGS_INDEX] & 3, host[:, FLAGS_INDEX] & 3)
    values = np.delete(np.arange(FIELDS), FLAGS_INDEX)
    a, h = arm[:, values].view("<f4"), host[:, values].view("<f4")
    assert np.all(np.isfinite(a))
    # positions (ref.p x, y ~ 500 m) carry absolute rounding of a few 1e-5 m
    np.testing.assert_allclose(a, h, rtol=2e-4, atol=2e-4)


def test_first_tick_feedforward_matches_the_model(host_outputs: np.ndarray) -> None:
    robot = load_robot("kit-100mm")
    start, _ = bench_inputs.trajectory()
    s = np.array([start[f] for f in ("x_um", "y_um", "psi_urad", "vx_um_s", "vy_um_s",
                                     "omega_urad_s", "ax_um_s2", "ay_um_s2", "alpha_urad_s2")]) * 1e-6
    ff = feedforward(robot, s[2], s[3:6], s[6:9])
    first = host_outputs[0].view("<f4")
    np.testing.assert_allclose(first[4:8], ff.voltages_v, atol=2e-3)      # volt_ff
    np.testing.assert_allclose(first[12:16], ff.phi_dot_rad_s, atol=1e-3)  # rate_ref
