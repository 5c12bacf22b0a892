"""`mecanum traj` make / check / preview, in-process through mecanum.cli_traj."""

import argparse

import pytest

from mecanum.cli_traj import KINDS, add_traj_commands, run
from mecanum.traj import read


def _err_lines(capsys):
    return [l for l in capsys.readouterr().err.strip().splitlines() if l]


@pytest.mark.parametrize("kind, extra", [
    ("line", ["--to", "1", "0.5", "0.3", "--duration", "4"]),
    ("circle", ["--radius", "0.5", "--period", "10"]),
    ("figure-eight", ["--period", "12"]),
    ("figure-eight", ["--period", "12", "--heading-mode", "sinusoid", "--psi-amplitude", "0.5"]),
    ("circle", ["--radius", "0.5", "--period", "10", "--heading-mode", "free", "--psi-rate", "0.2"]),
    ("lemniscate", ["--size", "0.8", "--period", "12"]),
    ("polygon", ["--sides", "3", "--radius", "0.5", "--edge-time", "2"]),
    ("rotate", ["--angle-deg", "180", "--duration", "3"]),
    ("expr", ["--x", "0.2*sin(t)", "--y", "0.1*t^2", "--psi-expr", "0.3*t", "--duration", "3"]),
])
def test_make_each_kind_then_check_feasible(tmp_path, capsys, kind, extra):
    out = tmp_path / f"{kind}.json"
    assert run(["make", kind, "--profile", "kit-100mm", "--out", str(out), *extra]) == 0
    assert read(out).segmented.count >= 1
    capsys.readouterr()
    assert run(["check", str(out)]) == 0                 # the profile recorded in the file
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("feasible")


def test_kinds_cover_every_generator():
    assert set(KINDS) == {"line", "circle", "figure-eight", "lemniscate", "polygon", "rotate",
                          "waypoints", "expr"}


def test_make_from_waypoints(tmp_path):
    csv = tmp_path / "w.csv"
    csv.write_text("t_s,x_m,y_m,psi_rad\n0,0,0,0\n3,0.5,0,0\n6,0.5,0.5,1.5\n")
    out = tmp_path / "w.json"
    for mode in ("stop", "spline"):
        assert run(["make", "waypoints", "--csv", str(csv), "--mode", mode,
                    "--profile", "kit-100mm", "--out", str(out)]) == 0
        rec = read(out).segmented.records
        assert rec[-1, 1:4].tolist() == [500000, 500000, 1500000]


def test_infeasible_check_fix_and_preview(tmp_path, capsys):
    f = tmp_path / "fast.json"
    assert run(["make", "figure-eight", "--period", "4", "--ramp", "1", "--profile", "kit-100mm",
                "--out", str(f)]) == 1
    capsys.readouterr()
    assert run(["check", str(f), "--profile", "kit-100mm"]) == 1
    err = _err_lines(capsys)
    assert len(err) == 1 and "infeasible: the motor voltage" in err[0] and "--fix" in err[0]
    fixed = tmp_path / "fixed.json"
    assert run(["check", str(f), "--fix", "--out", str(fixed)]) == 0
    assert "slowed down by" in capsys.readouterr().out
    tf = read(fixed)
    assert tf.time_scale > 1 and tf.segmented.duration_s > read(f).segmented.duration_s
    assert run(["check", str(fixed)]) == 0
    png = tmp_path / "p.png"
    assert run(["preview", str(fixed), "--out", str(png), "--trailer", "0.5"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_hitch_angle_is_reported_and_not_fixable(tmp_path, capsys):
    f = tmp_path / "e.json"
    assert run(["make", "figure-eight", "--period", "16", "--profile", "kit-100mm",
                "--out", str(f)]) == 0
    capsys.readouterr()
    assert run(["check", str(f), "--trailer", "0.6", "--hitch-limit-deg", "30"]) == 1
    err = _err_lines(capsys)
    assert len(err) == 1 and "infeasible at any speed: the trailer hitch angle" in err[0]
    assert run(["check", str(f), "--trailer", "0.6", "--hitch-limit-deg", "30", "--fix"]) == 2
    assert "hitch angle" in _err_lines(capsys)[0]


@pytest.mark.parametrize("argv, match", [
    (["make", "line", "--profile", "no-such-robot", "--out", "{d}/x.json"], "no-such-robot"),
    (["make", "waypoints", "--profile", "kit-100mm", "--out", "{d}/x.json"], "needs --csv"),
    (["make", "waypoints", "--csv", "{d}/none.csv", "--profile", "kit-100mm", "--out", "{d}/x.json"],
     "not found"),
    (["make", "expr", "--x", "t", "--y", "0", "--psi-expr", "cos(", "--profile", "kit-100mm",
      "--out", "{d}/x.json"], "syntax error"),
    (["make", "circle", "--radius", "-1", "--profile", "kit-100mm", "--out", "{d}/x.json"], "radius_m"),
    (["make", "circle", "--heading-mode", "sinusoid", "--profile", "kit-100mm",
      "--out", "{d}/x.json"], "does not apply to the circle"),
    (["make", "figure-eight", "--heading-mode", "free", "--profile", "kit-100mm",
      "--out", "{d}/x.json"], "does not apply to the figure-eight"),
    (["check", "{d}/none.json", "--profile", "kit-100mm"], "not found"),
    (["check", "{d}/bad.json", "--profile", "kit-100mm"], "not JSON"),
    (["preview", "{d}/bad.json", "--out", "{d}/x.png"], "not JSON"),
])
def test_bad_input_is_one_sentence_and_exit_2(tmp_path, capsys, argv, match):
    (tmp_path / "bad.json").write_text("{")
    assert run([a.format(d=tmp_path) for a in argv]) == 2
    err = _err_lines(capsys)
    assert len(err) == 1 and match in err[0]


def test_add_traj_commands_plugs_into_a_top_level_parser():
    p = argparse.ArgumentParser(prog="mecanum")
    sub = p.add_subparsers(dest="command")
    add_traj_commands(sub)
    args = p.parse_args(["traj", "check", "f.json", "--profile", "kit-100mm", "--fix"])
    assert args.command == "traj" and args.traj_command == "check" and args.fix
    assert callable(args.func)


def test_every_option_is_documented():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[3] / "docs" / "trajectories.md").read_text()
    p = argparse.ArgumentParser(prog="mecanum")
    add_traj_commands(p.add_subparsers(dest="command"))
    traj = p._subparsers._group_actions[0].choices["traj"]
    for name, sub in traj._subparsers._group_actions[0].choices.items():
        assert f"mecanum traj {name}" in doc
        for action in sub._actions:
            for opt in action.option_strings:
                if opt not in ("-h", "--help"):
                    assert f"`{opt}" in doc or f" {opt}" in doc, (name, opt)
