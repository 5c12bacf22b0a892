"""Instruction counts of the control tick on Cortex-M0+, M3 and M4, and the core's size.

Usage (what ``make bench`` runs)::

    python -m mecanum.bench.firmware --elf-dir build/bench/elf --lib-dir build/arm \\
        --out build/bench/firmware.json

For each target the two benchmark images built by ``firmware/bench/bench.mk`` are run
under unicorn (:mod:`mecanum.bench.arm`):

- ``fixed.elf``: the fixed-point core (``libmeccore.a``) driven by firmware/bench/harness.c;
- ``float.elf``: the same tick in single-precision float (firmware/bench/float_tick.c).

Both images expose the same harness functions: ``bench_setup`` (controller for the kit robot
profile and a trajectory of several segments), ``bench_plant`` (advances the simulated
encoders, not counted) and ``bench_tick`` (one period: the control tick, then the odometry
step on the same counts). The figures are exact counts of the instructions executed inside
each function (inclusive of its callees): the control tick (``FIXED_TICK`` / ``FLOAT_TICK``:
reference, inverse kinematics, feedforward, measured rates, rate feedback with anti-windup,
saturation, outputs), the odometry step (``FIXED_ODOM`` / ``FLOAT_ODOM``: pose and slip) and
the period, their sum; median and maximum over every period of the run, which passes through
segment switches and supply saturation. The targets are the control tick's. Per-stage counts
(inclusive of callees) and a per-function profile are printed as a breakdown and written
beside the figures (``<out stem>-breakdown.txt``).

Telemetry: the tick computes only what the servo loop needs; the rest (world reference
position, body-frame reference, feedforward torques, odometry velocity and unfiltered slip) is
``mec_control_snapshot``, which the fixed-point image calls after every 20th tick
(``bench_snapshot``: 50 Hz beside the 1 kHz tick). Its count is reported apart, per call and
spread over the ticks at that rate, so that nothing moved out of the tick goes uncounted.

Sizes: ``arm-none-eabi-size -t`` of each ``libmeccore.a`` (flash = text, that is
.text + .rodata; RAM = .data + .bss) and ``sizeof`` of the controller struct, read from the
image.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import statistics
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from .arm import ArmRunner, TARGETS
from .inputs import DURATION_US

__all__ = ["BenchError", "TickStats", "measure_ticks", "library_size", "run", "main",
           "FIXED_TICK", "FIXED_ODOM", "FIXED_SNAPSHOT", "FLOAT_TICK", "FLOAT_ODOM", "FIXED_STAGES",
           "FLOAT_STAGES", "TICK_TARGETS", "TELEMETRY_HZ", "TICK_HZ"]

ROOT = Path(__file__).resolve().parents[4]

#: Targets set for the fixed-point tick, instructions per tick (at most).
TICK_TARGETS = {"cortex-m4": 650, "cortex-m3": 1000, "cortex-m0plus": 3000}
CPUS = ("cortex-m0plus", "cortex-m3", "cortex-m4")

FIXED_TICK = "mec_control_tick"
#: The odometry step that follows the tick in each period, counted on its own.
FIXED_ODOM = "mec_control_odometry"
#: The telemetry of the last tick, counted apart from the tick (fixed-point image only).
FIXED_SNAPSHOT = "mec_control_snapshot"
#: Telemetry rate the snapshot's cost per tick is stated at, against the 1 kHz tick.
TELEMETRY_HZ = 50
TICK_HZ = 1000
FLOAT_TICK = "ft_tick"
FLOAT_ODOM = "ft_odometry_step"
#: Functions whose inclusive counts make the per-stage breakdown (those present in the image).
#: sat_fast is the tick's saturated step (the symmetric robot's closed form with the
#: conditional integration, mec_control.c); mec_alloc_saturate runs there only for the
#: general robot and for pi_general.
FIXED_STAGES = ("mec_traj_eval_motion", "mec_traj_advance", "mec_sincos", "mec_kin_inverse",
                "mec_alloc_ff_voltages", "mec_alloc_torques", "mec_alloc_voltages", "sat_fast",
                "mec_alloc_saturate", "mec_odom_update")
FLOAT_STAGES = ("ft_traj_eval", "ft_traj_advance", "ft_kin_inverse", "ft_alloc", "ft_saturate",
                "ft_odometry")
#: One tick per millisecond of the benchmark trajectory (the kit profile runs at 1 kHz).
DEFAULT_TICKS = DURATION_US // 1000
SETUP_LIMIT = 500_000_000


class BenchError(RuntimeError):
    """A benchmark image misbehaved (setup or tick returned an error) or a tool failed."""


@dataclass
class TickStats:
    #: instructions of the tick function, one per period
    counts: list[int]
    #: instructions of the odometry step of the same periods (empty when not measured)
    odom: list[int] = field(default_factory=list)
    stages: dict[str, list[int]] = field(default_factory=dict)
    switch_ticks: list[int] = field(default_factory=list)
    saturated_ticks: list[int] = field(default_factory=list)
    #: instructions per function body (exclusive), summed over the ticks without a switch
    flat: dict[str, int] = field(default_factory=dict)
    #: instructions of each telemetry snapshot taken (one every TICK_HZ / TELEMETRY_HZ ticks)
    snapshots: list[int] = field(default_factory=list)

    def snapshot_per_tick(self) -> float:
        """Mean snapshot cost spread over the ticks at the telemetry rate."""
        if not self.snapshots:
            return 0.0
        return statistics.fmean(self.snapshots) * TELEMETRY_HZ / TICK_HZ

    @property
    def median(self) -> int:
        return int(statistics.median_low(self.counts))

    @property
    def maximum(self) -> int:
        return max(self.counts)

    @property
    def period(self) -> list[int]:
        """Tick plus odometry step, per period."""
        if len(self.odom) != len(self.counts):
            raise BenchError("the odometry step was not measured in every period")
        return [t + o for t, o in zip(self.counts, self.odom)]

    def steady_max(self, counts: Sequence[int] | None = None) -> int:
        """Largest count (of the tick, or of ``counts`` per period) over periods without a
        segment switch."""
        values = self.counts if counts is None else counts
        skip = set(self.switch_ticks)
        rest = [c for k, c in enumerate(values) if k not in skip]
        return max(rest) if rest else max(values)


def measure_ticks(elf: Path, target: str, tick_fn: str, stages: Sequence[str],
                  ticks: int, flat: bool = False, snapshot: bool = False,
                  odom_fn: str | None = None) -> TickStats:
    """Run ``bench_setup`` then ``ticks`` times ``bench_plant`` + ``bench_tick`` (one period).

    ``odom_fn``: the odometry step's function, counted on its own beside ``tick_fn``.

    ``flat`` also collects the per-function profile of the ticks without a segment switch;
    ``snapshot`` calls ``bench_snapshot`` (``mec_control_snapshot``) after every
    TICK_HZ / TELEMETRY_HZ-th tick and counts it apart from the tick.
    """
    if ticks <= 0:
        raise ValueError(f"ticks: must be positive, got {ticks}")
    runner = ArmRunner(elf, target)
    # Set-up (geometry, every segment checked) is not timed and takes millions of
    # instructions on the M0+: run it uncounted, at full emulator speed.
    status = runner.call("bench_setup", count=False, instruction_limit=SETUP_LIMIT).r0_signed
    if status < 0:
        raise BenchError(f"{elf}: bench_setup returned status {status}")
    present = [s for s in stages if runner.has_symbol(s)]
    if odom_fn is not None and not runner.has_symbol(odom_fn):
        raise BenchError(f"{elf}: no function {odom_fn}")
    track = [tick_fn, *([odom_fn] if odom_fn else []), *present]
    stats = TickStats([], stages={s: [] for s in present})
    last_index = None
    for k in range(ticks):
        runner.call("bench_plant", count=False)
        res = runner.call("bench_tick", track=track, flat=flat)
        index = res.r0_signed
        if index < 0:
            raise BenchError(f"{elf}: bench_tick returned status {index} at tick {k}")
        stats.counts.append(res.inclusive[tick_fn])
        if odom_fn is not None:
            stats.odom.append(res.inclusive[odom_fn])
        for s in present:
            stats.stages[s].append(res.inclusive[s])
        if last_index is not None and index != last_index:
            stats.switch_ticks.append(k)
        elif flat:
            for fn, n in res.flat.items():
                if fn != "bench_tick":
                    stats.flat[fn] = stats.flat.get(fn, 0) + n
        last_index = index
        if runner.read_u32(runner.symbol("bench_last_flags").address) & 3:
            stats.saturated_ticks.append(k)
        if snapshot and k % (TICK_HZ // TELEMETRY_HZ) == 0:
            snap = runner.call("bench_snapshot", track=[FIXED_SNAPSHOT])
            if snap.r0_signed != 0:
                raise BenchError(f"{elf}: bench_snapshot returned status {snap.r0_signed} at tick {k}")
            stats.snapshots.append(snap.inclusive[FIXED_SNAPSHOT])
    return stats


def library_size(size_tool: str, lib: Path) -> tuple[int, int, int]:
    """(text, data, bss) totals of ``size -t`` over an archive."""
    out = subprocess.run([size_tool, "-t", str(lib)], check=True, capture_output=True,
                         text=True).stdout
    for line in out.splitlines():
        if line.rstrip().endswith("(TOTALS)"):
            text, data, bss = (int(v) for v in line.split()[:3])
            return text, data, bss
    raise BenchError(f"{size_tool} -t {lib}: no TOTALS line in its output")


def _rel(path: Path) -> str:
    """The path relative to the repository when inside it (symlinks kept: .venv/bin/python)."""
    try:
        return str(Path(os.path.abspath(path)).relative_to(ROOT))
    except ValueError:
        return str(path)


def _breakdown(title: str, odom_fn: str, stats: TickStats) -> list[str]:
    lines = [f"  {title}: median {stats.median}, max {stats.maximum} "
             f"(max without segment switches {stats.steady_max()}; "
             f"{len(stats.switch_ticks)} switch ticks, {len(stats.saturated_ticks)} saturated)"]
    if stats.odom:
        period = stats.period
        lines.append(f"  odometry step {odom_fn}: median {statistics.median_low(stats.odom)}, "
                     f"max {max(stats.odom)}; period (tick + odometry step): median "
                     f"{statistics.median_low(period)}, max without segment switches "
                     f"{stats.steady_max(period)}")
    lines.append("    per stage, per period (inclusive of callees; mec_sincos runs in the tick and "
                 "in the odometry step):")
    for name, counts in stats.stages.items():
        per_call = statistics.median_low(counts)
        lines.append(f"      {name:<24} median {per_call:>7}  max {max(counts):>7}")
    if stats.snapshots:
        lines.append(f"    telemetry {FIXED_SNAPSHOT} (not in the tick): median "
                     f"{statistics.median_low(stats.snapshots)}, max {max(stats.snapshots)} per call "
                     f"({len(stats.snapshots)} calls); at {TELEMETRY_HZ} Hz beside a {TICK_HZ} Hz tick "
                     f"{stats.snapshot_per_tick():.1f} per tick")
    if stats.flat:
        steady = len(stats.counts) - len(stats.switch_ticks)
        lines.append("    per function body (exclusive), mean over ticks without a segment switch:")
        for name, n in sorted(stats.flat.items(), key=lambda kv: -kv[1])[:12]:
            lines.append(f"      {name:<24} {n / steady:9.1f}")
    return lines


def run(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m mecanum.bench.firmware",
                                     description="Count the control tick's instructions on ARM.")
    parser.add_argument("--elf-dir", type=Path, required=True,
                        help="folder with <cpu>/fixed.elf and <cpu>/float.elf")
    parser.add_argument("--lib-dir", type=Path, required=True,
                        help="folder with <cpu>/libmeccore.a")
    parser.add_argument("--out", type=Path, required=True, help="figures file to write (JSON)")
    parser.add_argument("--ticks", type=int, default=DEFAULT_TICKS,
                        help=f"control ticks per run (default {DEFAULT_TICKS})")
    parser.add_argument("--size-tool", default="arm-none-eabi-size")
    args = parser.parse_args(argv)
    if args.ticks <= 0:
        parser.error(f"--ticks must be positive, got {args.ticks}")
    if shutil.which(args.size_tool) is None:
        parser.error(f"--size-tool: {args.size_tool} not found")

    command = shlex.join([_rel(Path(sys.executable)), "-m", "mecanum.bench.firmware",
                          "--elf-dir", _rel(args.elf_dir), "--lib-dir", _rel(args.lib_dir),
                          "--out", _rel(args.out), "--ticks", str(args.ticks)])
    figures: list[dict] = []
    report: list[str] = []
    for cpu in CPUS:
        fixed_elf = args.elf_dir / cpu / "fixed.elf"
        float_elf = args.elf_dir / cpu / "float.elf"
        lib = args.lib_dir / cpu / "libmeccore.a"
        for p in (fixed_elf, float_elf, lib):
            if not p.is_file():
                print(f"error: {p} is missing (run make bench)", file=sys.stderr)
                return 2
        fixed = measure_ticks(fixed_elf, cpu, FIXED_TICK, FIXED_STAGES, args.ticks, flat=True,
                              snapshot=True, odom_fn=FIXED_ODOM)
        flt = measure_ticks(float_elf, cpu, FLOAT_TICK, FLOAT_STAGES, args.ticks, odom_fn=FLOAT_ODOM)
        limit = TICK_TARGETS[cpu]
        figures += [
            {"name": f"{cpu} fixed-point tick, median", "value": fixed.median,
             "unit": "instructions", "command": command, "limit": limit,
             "pass": fixed.median <= limit},
            {"name": f"{cpu} fixed-point tick, max without segment switch",
             "value": fixed.steady_max(), "unit": "instructions", "command": command,
             "limit": limit, "pass": fixed.steady_max() <= limit},
            {"name": f"{cpu} fixed-point tick, max", "value": fixed.maximum,
             "unit": "instructions", "command": command},
            {"name": f"{cpu} telemetry snapshot, median per call",
             "value": int(statistics.median_low(fixed.snapshots)), "unit": "instructions",
             "command": command},
            {"name": f"{cpu} telemetry snapshot, max per call", "value": max(fixed.snapshots),
             "unit": "instructions", "command": command},
            {"name": f"{cpu} telemetry snapshot at {TELEMETRY_HZ} Hz, per {TICK_HZ} Hz tick",
             "value": round(fixed.snapshot_per_tick(), 1), "unit": "instructions",
             "command": command},
            {"name": f"{cpu} float tick, median", "value": flt.median,
             "unit": "instructions", "command": command},
        ]
        for label, stats in (("fixed-point", fixed), ("float", flt)):
            period = stats.period
            figures += [
                {"name": f"{cpu} {label} odometry step, median",
                 "value": int(statistics.median_low(stats.odom)), "unit": "instructions",
                 "command": command},
                {"name": f"{cpu} {label} period (tick + odometry step), median",
                 "value": int(statistics.median_low(period)), "unit": "instructions",
                 "command": command},
                {"name": f"{cpu} {label} period (tick + odometry step), max without segment switch",
                 "value": stats.steady_max(period), "unit": "instructions", "command": command},
            ]
        figures += [
            {"name": f"{cpu} float tick, max without segment switch", "value": flt.steady_max(),
             "unit": "instructions", "command": command},
            {"name": f"{cpu} float tick, max", "value": flt.maximum,
             "unit": "instructions", "command": command},
        ]
        size_cmd = shlex.join([args.size_tool, "-t", _rel(lib)])
        text, data, bss = library_size(args.size_tool, lib)
        image = ArmRunner(fixed_elf, cpu)
        ctl_bytes = image.read_u32(image.symbol("bench_controller_bytes").address)
        figures += [
            {"name": f"{cpu} core flash (.text+.rodata)", "value": text, "unit": "bytes",
             "command": size_cmd},
            {"name": f"{cpu} core RAM (.data+.bss)", "value": data + bss, "unit": "bytes",
             "command": size_cmd},
            {"name": f"{cpu} controller struct", "value": ctl_bytes, "unit": "bytes",
             "command": command},
        ]
        report.append(f"{cpu} ({TARGETS[cpu].note}), {args.ticks} ticks:")
        report += _breakdown("fixed-point " + FIXED_TICK, FIXED_ODOM, fixed)
        report += _breakdown("float " + FLOAT_TICK, FLOAT_ODOM, flt)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(figures, indent=2) + "\n")
    # The breakdown is for reading, not a figure: next to the JSON, not in it.
    args.out.with_name(args.out.stem + "-breakdown.txt").write_text("\n".join(report) + "\n")
    print("\n".join(report))
    print(f"wrote {args.out}")
    return 0


def main() -> None:
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
