"""The benchmark driver (mecanum.bench.firmware) and the report printer (mecanum.bench.report)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mecanum.bench import firmware, report
from mecanum.bench.arm import ArmRunner
from mecanum.bench.inputs import SEGMENT_US

ROOT = Path(__file__).resolve().parents[2]
FIXED_M4 = ROOT / "build" / "bench" / "elf" / "cortex-m4" / "fixed.elf"


# ---- measurement -------------------------------------------------------------------------

def test_tick_counts_and_segment_switches() -> None:
    if not FIXED_M4.is_file():
        pytest.fail(f"{FIXED_M4} is missing: run `make bench-test-images`")
    ticks = 2 * SEGMENT_US // 1000 + 5
    stats = firmware.measure_ticks(FIXED_M4, "cortex-m4", firmware.FIXED_TICK,
                                   firmware.FIXED_STAGES, ticks, flat=True, odom_fn=firmware.FIXED_ODOM)
    # The segment index changes on the tick whose advance crosses a segment end.
    assert stats.switch_ticks == [k for k in range(ticks) if (k + 1) * 1000 % SEGMENT_US == 0]
    steady = [c for k, c in enumerate(stats.counts) if k not in stats.switch_ticks]
    assert stats.steady_max() == max(steady)
    assert stats.maximum == max(stats.counts) and min(stats.counts) <= stats.median
    # Every stage runs inside the period, the pose update inside the odometry step and the
    # others inside the tick (the saturation only above the limit, the separate torque and
    # motor-law stages only for a geometry without the fused matrices); the flat profile of a
    # steady period (the harness's own bench_tick left out) adds up to the tick and the
    # odometry step.
    conditional = {"sat_fast", "mec_alloc_saturate", "mec_alloc_torques", "mec_alloc_voltages"}
    assert len(stats.odom) == ticks and all(0 < o for o in stats.odom)
    for name, counts in stats.stages.items():
        within = stats.odom if name == "mec_odom_update" else stats.counts
        assert all(0 <= c < t for c, t in zip(counts, within)), name
        if name not in conditional:
            assert all(c > 0 for c in counts), name
    steady_odom = [c for k, c in enumerate(stats.odom) if k not in stats.switch_ticks]
    assert sum(stats.flat.values()) == sum(steady) + sum(steady_odom)


def test_snapshot_is_counted_apart_and_changes_no_tick() -> None:
    """The telemetry snapshot reads the controller only: the tick counts are the same with and
    without it, and its own count is there, non-zero, at the telemetry rate."""
    ticks = 45
    plain = firmware.measure_ticks(FIXED_M4, "cortex-m4", firmware.FIXED_TICK, (), ticks)
    snap = firmware.measure_ticks(FIXED_M4, "cortex-m4", firmware.FIXED_TICK, (), ticks, snapshot=True)
    assert plain.counts == snap.counts
    assert not plain.snapshots
    assert len(snap.snapshots) == len(range(0, ticks, firmware.TICK_HZ // firmware.TELEMETRY_HZ))
    assert all(c > 100 for c in snap.snapshots)
    assert snap.snapshot_per_tick() > 0


def _state(runner: ArmRunner) -> tuple[bytes, bytes, bytes]:
    """The harness's output, controller and snapshot, with the controller's pointer to the
    segment buffer (an address of that image) and the snapshot's padding blanked."""
    segs = runner.symbol("bench_segs").address
    ctl = bytearray(runner.read_symbol("bench_ctl"))
    for off in range(0, len(ctl) - 3, 4):
        if int.from_bytes(ctl[off:off + 4], "little") == segs:
            ctl[off:off + 4] = b"\0\0\0\0"
    snap = bytearray(runner.read_symbol("bench_snap"))
    # the snapshot starts with mec_traj_ref_t: 44 bytes of fields, padded to 48 (its int64
    # members align it to 8); the padding holds whatever the stack had
    snap[44:48] = b"\0\0\0\0"
    return runner.read_symbol("bench_out"), bytes(ctl), bytes(snap)


def test_fixed_images_are_bit_identical_across_cpus() -> None:
    """The benchmark run on Cortex-M0+, M3 and M4 (each with its own multiply paths: 16-bit
    limbs on the M0+, SMLAL on the M3, SMMLAR/SMMULR on the M4): the same tick outputs, the same
    controller state and the same telemetry snapshots, bit for bit, through segment switches and
    saturation."""
    runners = {}
    for cpu in firmware.CPUS:
        elf = ROOT / "build" / "bench" / "elf" / cpu / "fixed.elf"
        if not elf.is_file():
            pytest.fail(f"{elf} is missing: run `make bench-test-images`")
        runners[cpu] = ArmRunner(elf, cpu)
        assert runners[cpu].call("bench_setup", count=False, instruction_limit=firmware.SETUP_LIMIT).r0_signed == 0
    ticks = 2 * SEGMENT_US // 1000 + 30
    for k in range(ticks):
        states = []
        for r in runners.values():
            r.call("bench_plant", count=False)
            assert r.call("bench_tick", count=False).r0_signed >= 0
            assert r.call("bench_snapshot", count=False).r0_signed == 0
            states.append(_state(r))
        assert all(st == states[0] for st in states[1:]), f"tick {k}"


def test_tick_count_is_the_tick_function_alone() -> None:
    """bench_tick is one period: the tick and the odometry step, each counted on its own,
    and only a few instructions of the harness around them."""
    if not FIXED_M4.is_file():
        pytest.fail(f"{FIXED_M4} is missing: run `make bench-test-images`")
    r = ArmRunner(FIXED_M4, "cortex-m4")
    assert r.call("bench_setup", count=False, instruction_limit=10**9).r0_signed == 0
    r.call("bench_plant")
    res = r.call("bench_tick", track=[firmware.FIXED_TICK, firmware.FIXED_ODOM])
    tick, odom = res.inclusive[firmware.FIXED_TICK], res.inclusive[firmware.FIXED_ODOM]
    assert tick > 0 and odom > 0
    wrapper = res.instructions - tick - odom
    assert 0 < wrapper < 40, f"bench_tick adds {wrapper} instructions around the tick and odometry"


@pytest.mark.parametrize("cpu", ["cortex-m0plus", "cortex-m3", "cortex-m4"])
def test_flat_profile_names_every_function(cpu: str) -> None:
    """Each executed instruction is charged to the function whose body holds it, file-local
    functions of the same name in different files (gcc's specialised copies) included: the
    profile has no unnamed addresses."""
    elf = ROOT / "build" / "bench" / "elf" / cpu / "fixed.elf"
    if not elf.is_file():
        pytest.fail(f"{elf} is missing: run `make bench-test-images`")
    stats = firmware.measure_ticks(elf, cpu, firmware.FIXED_TICK, firmware.FIXED_STAGES, 30, flat=True)
    unnamed = sorted(name for name in stats.flat if name.startswith("0x"))
    assert not unnamed, f"{cpu}: instructions outside every function symbol: {unnamed}"
    assert firmware.FIXED_TICK in stats.flat


def test_library_size_parses_size_totals(tmp_path: Path) -> None:
    lib = ROOT / "build" / "arm" / "cortex-m4" / "libmeccore.a"
    if not lib.is_file():
        pytest.fail(f"{lib} is missing: run `make fw-arm`")
    text, data, bss = firmware.library_size("arm-none-eabi-size", lib)
    assert text > 1000 and data >= 0 and bss >= 0


def test_firmware_cli_refuses_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        firmware.run(["--elf-dir", str(tmp_path), "--lib-dir", str(tmp_path),
                      "--out", str(tmp_path / "f.json"), "--ticks", "0"])
    assert "--ticks" in capsys.readouterr().err
    assert firmware.run(["--elf-dir", str(tmp_path), "--lib-dir", str(tmp_path),
                         "--out", str(tmp_path / "f.json")]) == 2
    assert "missing" in capsys.readouterr().err
    with pytest.raises(ValueError, match="ticks"):
        firmware.measure_ticks(FIXED_M4, "cortex-m4", firmware.FIXED_TICK, (), 0)


# ---- report ------------------------------------------------------------------------------

def _write(path: Path, figures: object) -> None:
    path.write_text(json.dumps(figures))


def test_report_prints_every_file_and_writes_markdown(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    _write(tmp_path / "a.json", [{"name": "tick m4", "value": 612, "unit": "instructions",
                                  "command": "cmd one", "limit": 650, "pass": True}])
    _write(tmp_path / "b.json", [{"name": "flash", "value": 29476, "unit": "bytes", "command": "size -t x"},
                                 {"name": "ratio", "value": 0.25, "unit": "1", "command": "cmd | tee"}])
    assert report.run([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for text in ("a.json", "b.json", "tick m4", "612", "<= 650 pass", "29,476", "0.25"):
        assert text in out
    md = (tmp_path / "report.md").read_text()
    assert "`cmd one`" in md and "`cmd \\| tee`" in md and md.count("\n| ") == 4


def test_report_strict_fails_on_a_missed_target(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(tmp_path / "a.json", [{"name": "tick", "value": 2900, "unit": "instructions",
                                  "command": "c", "limit": 650, "pass": False}])
    assert report.run([str(tmp_path)]) == 0
    assert "FAIL" in capsys.readouterr().out
    assert report.run([str(tmp_path), "--strict"]) == 1


@pytest.mark.parametrize("content, message", [
    ("{not json", "not valid JSON"),
    ('{"name": "x"}', "JSON list"),
    ('[{"name": "x", "value": 1, "unit": "b"}]', "missing command"),
    ('[{"name": "", "value": 1, "unit": "b", "command": "c"}]', "name must be"),
    ('[{"name": "x", "value": true, "unit": "b", "command": "c"}]', "value must be"),
    ('[{"name": "x", "value": 1, "unit": "b", "command": "c", "pass": "yes"}]', "pass must be"),
    ('[{"name": "x", "value": 1, "unit": "b", "command": "c", "limit": "650"}]', "limit must be"),
    ("[]", "hold no figures"),
])
def test_report_refuses_malformed_figures(tmp_path: Path, content: str, message: str) -> None:
    (tmp_path / "bad.json").write_text(content)
    with pytest.raises(report.ReportError, match=message):
        report.load_figures(tmp_path)
    assert report.run([str(tmp_path)]) == 2


def test_report_refuses_an_empty_or_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(report.ReportError, match="no \\*.json"):
        report.load_figures(tmp_path)
    with pytest.raises(report.ReportError, match="not a directory"):
        report.load_figures(tmp_path / "nope")


def test_firmware_figures_file_is_complete(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    elf_dir = ROOT / "build" / "bench" / "elf"
    if not all((elf_dir / c / f).is_file() for c in firmware.CPUS for f in ("fixed.elf", "float.elf")):
        pytest.fail(f"benchmark images missing in {elf_dir}: run `make bench-test-images`")
    out = tmp_path / "firmware.json"
    assert firmware.run(["--elf-dir", str(elf_dir), "--lib-dir", str(ROOT / "build" / "arm"),
                         "--out", str(out), "--ticks", "3"]) == 0
    figures = report.load_figures(tmp_path)
    names = {f.name for f in figures}
    for cpu, limit in firmware.TICK_TARGETS.items():
        for what in ("fixed-point tick, median", "fixed-point tick, max", "float tick, median",
                     "core flash (.text+.rodata)", "core RAM (.data+.bss)", "controller struct",
                     "telemetry snapshot, median per call", "telemetry snapshot, max per call",
                     f"telemetry snapshot at {firmware.TELEMETRY_HZ} Hz, per {firmware.TICK_HZ} Hz tick"):
            assert f"{cpu} {what}" in names
        median = next(f for f in figures if f.name == f"{cpu} fixed-point tick, median")
        assert median.limit == limit and median.passed == (median.value <= limit)
        # the odometry step and the period: the period is the tick plus the step, both positive
        for label in ("fixed-point", "float"):
            tick = next(f for f in figures if f.name == f"{cpu} {label} tick, median")
            odom = next(f for f in figures if f.name == f"{cpu} {label} odometry step, median")
            period = next(f for f in figures if f.name == f"{cpu} {label} period (tick + odometry step), median")
            assert 0 < odom.value and 0 < tick.value < period.value
            assert next(f for f in figures if f.name == f"{cpu} {label} period (tick + odometry step), "
                        "max without segment switch").value >= period.value
    assert all("--ticks 3" in f.command or f.command.startswith("arm-none-eabi-size -t")
               for f in figures)
    assert (tmp_path / "firmware-breakdown.txt").is_file()
    printed = capsys.readouterr().out
    assert "mec_control_tick" in printed and "mec_control_odometry" in printed
