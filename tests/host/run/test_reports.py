"""``mecanum report`` and ``mecanum compare``: summaries rebuilt from the telemetry log equal the
live run's, for a complete run and for one killed before its summary was final; two runs side
by side with their differences and one overlay plot."""

from __future__ import annotations

import json
import math

import pytest

from mecanum.cli import run
from mecanum.link.mavlink import MavlinkCodec
from mecanum.run import RunWriter, execute_run
from mecanum.run.rebuild import ReportError, compare_runs, rebuild_summary
from mecanum.sitl import SitlProcess

from run_helpers import needs_sitl


class Clock:
    def __init__(self) -> None:
        self.t = 1_700_000_000.0

    def __call__(self) -> float:
        return self.t


def _synthetic_run(d, n=60):
    """A run directory written by RunWriter from robot frames (system 1) and host frames
    (system 255, which a report must not count)."""
    clock = Clock()
    robot, host = MavlinkCodec(1, 1), MavlinkCodec(255, 190)
    w = RunWriter(d, clock=clock)
    w.meta.update(trajectory="synthetic", outcome="completed", address="tcp:127.0.0.1:1")
    for k in range(n):
        msgs = [("MEC_TRAJ_PROGRESS", {"time_ms": 20 * k, "traj_id": 2, "segment_index": 1}),
                ("MEC_TRACKING_ERROR", {"ex_mm": (k % 5) - 2, "ey_mm": (3 * k) % 7 - 3, "epsi_mrad": k % 11}),
                ("MEC_POSE", {"x_mm": 3 * k, "y_mm": k})]
        msgs += [("MEC_WHEEL_STATE", {"rate_mrad_s": 100 * k, "voltage_mv": 50 * w_ * (k % 13) - 200,
                                      "wheel": w_}) for w_ in (1, 2, 3, 4)]
        if k == 30:
            msgs.append(("MEC_EVENT", {"value": 1, "error": 0, "kind": 3, "flag": 32}))
        for name, f in msgs:
            w.frame(robot.encode(name, f))
            w.message(name, f)
            clock.t += 0.002
        cmd = {"command": 9, "traj_id": 0, "target_system": 1, "target_component": 1}
        w.frame(host.encode("MEC_COMMAND", cmd))
    return w


def test_report_rebuilds_the_live_summary_from_the_log(tmp_path, capsys):
    d = tmp_path / "run"
    w = _synthetic_run(d)
    w.close()
    live = json.loads((d / "summary.json").read_text())
    (d / "summary.json").unlink()
    (d / "plots").mkdir(exist_ok=True)
    assert run(["report", str(d)]) == 0
    assert f"rewrote {d}/summary.json" in capsys.readouterr().out
    got = json.loads((d / "summary.json").read_text())
    for key in ("duration_s", "tracking_samples", "tracking_error_rms_m", "tracking_error_max_m",
                "heading_error_max_rad", "sum_u2_dt_v2s", "peak_voltage_v", "saturation_events",
                "messages", "frames_logged"):
        assert got[key] == pytest.approx(live[key]), key
    assert got["saturation_events"] == 1 and "MEC_COMMAND" not in got["messages"]
    for name in ("path", "wheel_rates", "voltages", "tracking_error"):
        assert (d / "plots" / f"{name}.png").stat().st_size > 1000, name


def test_report_of_a_run_cut_short_keeps_its_facts(tmp_path):
    d = tmp_path / "run"
    w = _synthetic_run(d, n=40)
    w.flush()                       # summary.json as of the last flush, "complete": false
    w._tlog.flush()
    s = rebuild_summary(d)
    assert s["complete"] is False and s["trajectory"] == "synthetic" and s["outcome"] == "completed"
    assert s["duration_s"] == pytest.approx(0.78)
    errs = [math.hypot((k % 5) - 2, (3 * k) % 7 - 3) / 1000 for k in range(40)]
    assert s["tracking_error_max_m"] == pytest.approx(max(errs))
    assert s["tracking_error_rms_m"] == pytest.approx(math.sqrt(sum(e * e for e in errs) / 40))
    w.close()


def test_report_errors_name_the_directory(tmp_path, capsys):
    assert run(["report", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert "run directory" in err and "not found" in err
    (tmp_path / "empty").mkdir()
    assert run(["report", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has no run.tlog" in err[0]
    with pytest.raises(ReportError):
        compare_runs(tmp_path / "empty", tmp_path / "empty")


def test_compare_two_runs_on_sitl(tmp_path, traj_file, capsys):
    """The same trajectory with the default wheel-rate gain and with a tenth of it: the table
    shows both, their difference, and the overlay plot is written."""
    needs_sitl()
    from mecanum.params import ParamClient

    a, b = tmp_path / "a", tmp_path / "b"
    with SitlProcess(lockstep=True) as s:
        execute_run(s.address, traj_file, a, print_fn=lambda line: None)
    with SitlProcess(lockstep=True) as s:
        with ParamClient(s.address) as p:
            p.set("RATE_KP_UV_RADS", 2000)
        execute_run(s.address, traj_file, b, print_fn=lambda line: None)
    png = tmp_path / "cmp.png"
    assert run(["compare", str(a), str(b), "--out", str(png)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"A = {a}" and out[1] == f"B = {b}"
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    for label, key, scale in (("tracking error max [mm]", "tracking_error_max_m", 1000.0),
                              ("energy proxy sum U^2 dt [V^2 s]", "sum_u2_dt_v2s", 1.0),
                              ("peak voltage [V]", "peak_voltage_v", 1.0)):
        row = next(line for line in out if line.startswith(label))
        va, vb, dv = (float(x) for x in row.split()[-3:])
        assert va == pytest.approx(sa[key] * scale, rel=1e-5)
        assert vb == pytest.approx(sb[key] * scale, rel=1e-5)
        assert dv == pytest.approx((sb[key] - sa[key]) * scale, rel=1e-5, abs=1e-9)
    assert sa["sum_u2_dt_v2s"] != sb["sum_u2_dt_v2s"]
    assert any(line.startswith("outcome") and line.split()[-1] == "same" for line in out)
    assert png.stat().st_size > 10000
