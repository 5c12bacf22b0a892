"""``mecanum demo`` (``make demo``): a figure-eight made by the trajectory tools, run on SITL in
lockstep, logged, and compared with the reference model's prediction of the same path."""

from __future__ import annotations

import json

import pytest

from mecanum.cli import run
from mecanum.demo import make_figure_eight
from run_helpers import needs_sitl, read_tlog


def test_demo_runs_the_figure_eight_on_sitl_and_writes_the_run_directory(tmp_path, capsys):
    needs_sitl()
    out = tmp_path / "demo"
    assert run(["demo", "--out", str(out), "--duration", "4"]) == 0
    for name in ("run.tlog", "trajectory.json", "params.json", "summary.json", "csv/MEC_POSE.csv",
                 "plots/path.png", "plots/wheel_rates.png", "plots/voltages.png", "plots/tracking_error.png"):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    traj = json.loads((out / "trajectory.json").read_text())
    assert s["outcome"] == "completed" and s["complete"] is True
    # a 4 s figure-eight of 2 x 1 m is too fast for the kit: slowed down by the time scale found
    assert traj["time_scale"] > 1
    assert traj["duration_s"] == pytest.approx(traj["time_scale"] * (4.0 + 1.0), rel=1e-5)  # period + ramp
    assert s["duration_s"] == pytest.approx(traj["duration_s"], abs=0.021)
    assert s["tracking_error_max_m"] <= 0.03 and s["faults_latched"] == []
    # the reference model follows the same segments open loop to integration accuracy, and its
    # minimum-energy voltages cost about what the robot's controller spends
    m = s["model"]
    assert m["position_error_max_m"] < 1e-6
    assert 0.5 < s["sum_u2_dt_v2s"] / m["sum_u2_dt_v2s"] < 2.0
    assert s["sitl_wall_s"] < 20
    names = {n for _, n, _ in read_tlog(out / "run.tlog")}
    assert {"MEC_TRAJ_SEGMENT", "MEC_TRAJ_PROGRESS", "MEC_TRACKING_ERROR"} <= names
    assert str(out) in capsys.readouterr().out


def test_an_infeasible_figure_eight_is_time_scaled_until_feasible():
    tf, fit = make_figure_eight("kit-100mm", 1.0)
    assert not fit.before.feasible and fit.after.feasible
    assert fit.k > 1 and tf.time_scale == fit.k
    assert tf.segmented.duration_s == pytest.approx(fit.k * (1.0 + 1.0), rel=1e-5)


def test_demo_unknown_profile_is_one_sentence_and_exit_2(tmp_path, capsys):
    assert run(["demo", "--out", str(tmp_path), "--profile", "no-such-robot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no-such-robot" in err[0]


def test_demo_refuses_non_positive_duration(tmp_path, capsys):
    assert run(["demo", "--out", str(tmp_path), "--duration", "0"]) == 2
    assert "duration" in capsys.readouterr().err


def test_demo_without_sitl_program_says_how_to_build_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MECANUM_SITL_BIN", str(tmp_path / "no-such-sitl"))
    assert run(["demo", "--out", str(tmp_path / "d"), "--duration", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "make sitl-bin" in err[0]
