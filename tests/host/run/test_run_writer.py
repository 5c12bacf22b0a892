"""The run directory writer: telemetry log read back by pymavlink, CSV tables, flushing, and
the summary's figures against an independent computation."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import textwrap

import pytest
from mecanum.link.mavlink import MavlinkCodec
from mecanum.run import RunWriter, RunWriterError, read_table
from run_helpers import read_tlog


class FakeClock:
    def __init__(self, t0: float = 1_700_000_000.0) -> None:
        self.t = t0

    def __call__(self) -> float:
        return self.t


def _traffic():
    """A plausible run's messages: progress, tracking error, wheel states, an event."""
    msgs = []
    for k in range(40):
        msgs.append(("MEC_TRAJ_PROGRESS", {"time_ms": 20 * k, "traj_id": 3, "segment_index": 1 + k // 10}))
        msgs.append(("MEC_TRACKING_ERROR", {"ex_mm": k % 7 - 3, "ey_mm": (2 * k) % 5 - 2, "epsi_mrad": -k}))
        for w in (1, 2, 3, 4):
            msgs.append(("MEC_WHEEL_STATE", {"rate_mrad_s": 1000 * w + k, "voltage_mv": 100 * w * (k % 9) - 300,
                                             "wheel": w}))
        msgs.append(("MEC_POSE", {"x_mm": k, "y_mm": -2 * k}))
    msgs.append(("MEC_EVENT", {"value": 7000, "error": 0, "kind": 3, "flag": 32}))
    msgs.append(("MEC_EVENT", {"value": 3068, "error": 0, "kind": 3, "flag": 16}))
    return msgs


def _feed(writer, clock, msgs, dt_s=0.001):
    codec = MavlinkCodec(1, 1)
    for name, f in msgs:
        writer.frame(codec.encode(name, f))
        writer.message(name, f)
        clock.t += dt_s


def test_tlog_opens_with_pymavlink_and_yields_the_same_messages(tmp_path):
    clock = FakeClock()
    msgs = _traffic()
    times = []
    with RunWriter(tmp_path, clock=clock) as w:
        codec = MavlinkCodec(1, 1)
        for name, f in msgs:
            times.append(clock.t)
            w.frame(codec.encode(name, f))
            clock.t += 0.0137
    got = read_tlog(tmp_path / "run.tlog")
    assert [(n, f) for _, n, f in got] == msgs
    # mavlogfile's timestamps: microseconds since the epoch
    assert all(abs(ts - t) < 2e-6 for (ts, _, _), t in zip(got, times))


def test_csv_tables_parse_with_units_in_the_header(tmp_path):
    clock = FakeClock()
    msgs = _traffic()
    with RunWriter(tmp_path, clock=clock) as w:
        _feed(w, clock, msgs)
    with open(tmp_path / "csv" / "MEC_WHEEL_STATE.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["host_time_s", "traj_time_s", "rate_mrad_s [mrad/s]", "voltage_mv [mV]", "wheel"]
    wheel_msgs = [f for n, f in msgs if n == "MEC_WHEEL_STATE"]
    assert len(rows) - 1 == len(wheel_msgs)
    assert [int(r[2]) for r in rows[1:]] == [f["rate_mrad_s"] for f in wheel_msgs]
    t = read_table(tmp_path / "csv" / "MEC_TRAJ_PROGRESS.csv")
    assert list(t["time_ms [ms]"]) == [20.0 * k for k in range(40)]
    # each row carries the trajectory time of the latest progress message, its own included
    assert list(t["traj_time_s"]) == pytest.approx([0.02 * k for k in range(40)])
    pose = read_table(tmp_path / "csv" / "MEC_POSE.csv")
    assert list(pose["y_mm [mm]"]) == [-2.0 * k for k in range(40)]


def test_summary_figures_match_an_independent_computation(tmp_path):
    clock = FakeClock()
    msgs = _traffic()
    with RunWriter(tmp_path, clock=clock) as w:
        _feed(w, clock, msgs)
    s = json.loads((tmp_path / "summary.json").read_text())
    errs = [math.hypot(f["ex_mm"], f["ey_mm"]) / 1000 for n, f in msgs if n == "MEC_TRACKING_ERROR"]
    assert s["tracking_error_max_m"] == pytest.approx(max(errs))
    assert s["tracking_error_rms_m"] == pytest.approx(math.sqrt(sum(e * e for e in errs) / len(errs)))
    assert s["heading_error_max_rad"] == pytest.approx(0.039)
    # energy proxy: the voltages of step k held over the next progress interval (20 ms)
    u2 = 0.0
    for k in range(39):
        u2 += sum((0.1 * wh * (k % 9) - 0.3) ** 2 for wh in (1, 2, 3, 4)) * 0.02
    assert s["sum_u2_dt_v2s"] == pytest.approx(u2)
    assert s["saturation_events"] == 1 and s["slip_events"] == 1
    assert s["duration_s"] == pytest.approx(0.78)
    assert s["complete"] is True


_CHILD = textwrap.dedent("""
    import os, signal, sys
    from mecanum.link.mavlink import MavlinkCodec
    from mecanum.run import RunWriter
    clock = [1000.0]
    w = RunWriter(sys.argv[1], clock=lambda: clock[0])
    codec = MavlinkCodec(1, 1)
    for k in range(120):
        f = {"time_ms": 10 * k, "traj_id": 1, "segment_index": 1}
        w.frame(codec.encode("MEC_TRAJ_PROGRESS", f))
        w.message("MEC_TRAJ_PROGRESS", f)
        clock[0] += 0.01    # 100 messages per second: a flush after about 100
    os.kill(os.getpid(), signal.SIGKILL)   # no close, no interpreter exit: buffers are lost
""")


def test_a_run_killed_mid_way_keeps_what_was_flushed(tmp_path):
    r = subprocess.run([sys.executable, "-c", _CHILD, str(tmp_path)], capture_output=True, text=True, timeout=30)
    assert r.returncode == -signal.SIGKILL, r.stderr
    got = read_tlog(tmp_path / "run.tlog")
    assert all(n == "MEC_TRAJ_PROGRESS" for _, n, _ in got)
    # the flush at t = 1 s wrote the first 100 frames at least; later ones may be lost, not mangled
    assert 100 <= len(got) <= 120
    assert [f["time_ms"] for _, _, f in got] == [10 * k for k in range(len(got))]
    t = read_table(tmp_path / "csv" / "MEC_TRAJ_PROGRESS.csv")
    assert len(t["time_ms [ms]"]) >= 100
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["complete"] is False and s["duration_s"] >= 1.0


def test_bad_arguments_are_refused(tmp_path):
    with pytest.raises(RunWriterError, match="flush_interval_s"):
        RunWriter(tmp_path, flush_interval_s=0)
    with pytest.raises(RunWriterError, match="flush_interval_s"):
        RunWriter(tmp_path, flush_interval_s=5.0)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(RunWriterError, match="out_dir"):
        RunWriter(blocker / "run")
    w = RunWriter(tmp_path / "ok")
    with pytest.raises(RunWriterError, match="raw"):
        w.frame(b"")
    with pytest.raises(RunWriterError, match="name"):
        w.message("not a name", {})
    w.close()
    w.close()  # a second close does nothing
    assert os.path.exists(tmp_path / "ok" / "summary.json")
