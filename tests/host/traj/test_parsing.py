"""Waypoint CSV, expressions and trajectory files: every malformed input and its message."""

import json

import numpy as np
import pytest
import sympy as sp

from mecanum.traj import (ExpressionError, TrajFileError, TrajectoryFile, WaypointError, cut,
                          from_expressions, line, parse_expression, parse_waypoints, read,
                          read_waypoints, write)
from mecanum.traj.expr import T_SYMBOL
from mecanum.traj.fileformat import dumps, loads

GOOD = "# a square\nt_s,x_m,y_m,psi_rad\n0,0,0,0\n\n2,1,0,0\n4, 1, 1, 1.5\n"


def test_good_csv_in_any_column_order():
    w = parse_waypoints(GOOD)
    assert w.tolist() == [[0, 0, 0, 0], [2, 1, 0, 0], [4, 1, 1, 1.5]]
    swapped = parse_waypoints("psi_rad,y_m,x_m,t_s\n0,0,0,1\n1.5,1,1,4\n")
    assert swapped.tolist() == [[1, 0, 0, 0], [4, 1, 1, 1.5]]


@pytest.mark.parametrize("text, match", [
    ("", "empty file"),
    ("t_s,x_m,y_m,psi_deg\n0,0,0,0\n1,1,1,1\n", r"line 1: unknown column 'psi_deg'"),
    ("t_s,x_m,y_m\n0,0,0\n1,1,1\n", r"line 1: missing column 'psi_rad'"),
    ("t_s,x_m,x_m,y_m,psi_rad\n", r"column 'x_m' appears twice"),
    ("t_s,x_m,y_m,psi_rad\n0,0,0,0\n1,nan,0,0\n", r"line 3: column x_m = 'nan' is not finite"),
    ("t_s,x_m,y_m,psi_rad\n0,0,0,0\n1,0,inf,0\n", r"line 3: column y_m = 'inf' is not finite"),
    ("t_s,x_m,y_m,psi_rad\n0,0,0,0\n1,0,0,abc\n", r"line 3: column psi_rad = 'abc' is not a number"),
    ("t_s,x_m,y_m,psi_rad\n0,0,0,0\n1,0,0\n", r"line 3: 3 values, expected 4"),
    ("t_s,x_m,y_m,psi_rad\n0,0,0,0\n2,1,0,0\n1,2,0,0\n", r"line 4: time t_s = 1 s is not after .* 2 s"),
    ("t_s,x_m,y_m,psi_rad\n0,0,0,0\n0,1,0,0\n", r"line 3: time t_s = 0 s is not after"),
    ("t_s,x_m,y_m,psi_rad\n0,0,0,0\n", r"1 waypoint\(s\), at least 2"),
])
def test_malformed_csv(text, match):
    with pytest.raises(WaypointError, match=match):
        parse_waypoints(text)


def test_csv_file_errors(tmp_path):
    with pytest.raises(WaypointError, match="not found"):
        read_waypoints(tmp_path / "missing.csv")
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(WaypointError, match="not UTF-8"):
        read_waypoints(p)
    p.write_text(GOOD)
    assert read_waypoints(p).shape == (3, 4)


def test_expression_derivatives_are_symbolic():
    e = parse_expression("0.5*sin(2*t) + t^3 - exp(-t)/pi")
    t = T_SYMBOL
    assert sp.simplify(e - (sp.Float(0.5) * sp.sin(2 * t) + t ** 3 - sp.exp(-t) / sp.pi)) == 0
    tr = from_expressions("0.5*sin(2*t)", "t**2", "atan2(1, t + 1)", 3.0)
    tt = np.linspace(0, 3, 7)
    s = tr(tt)
    assert np.allclose(s.velocity[:, 0], np.cos(2 * tt)) and np.allclose(s.jerk[:, 0], -4 * np.cos(2 * tt))
    assert np.allclose(s.acceleration[:, 1], 2.0)
    assert np.allclose(s.velocity[:, 2], -1 / (1 + (tt + 1) ** 2))


@pytest.mark.parametrize("text, match", [
    ("sin(t) + q", r"unknown symbol 'q'"),
    ("sin(t", r"syntax error at column"),
    ("2 *", r"syntax error"),
    ("foo(t)", r"unknown function 'foo'"),
    ("__import__('os').system('true')", r"unknown function"),
    ("t.real", r"'t.real' is not allowed"),
    ("'t'", r"'t' is not a number"),
    ("t if t else 1", r"is not allowed"),
    ("sin", r"function sin is used without arguments"),
    ("sin(t, t)", r"wrong number of arguments to sin"),
    ("sin(x=t)", r"keyword arguments"),
    ("  ", r"is empty"),
    ("2**1000**10", r"exponent '1000 \*\* 10' is larger than 1000"),
    ("(2**999)**999", r"is larger than 1e300"),
    ("t^(9^9)", r"exponent '9 \*\* 9' is larger than 1000"),
])
def test_malformed_expressions(text, match):
    with pytest.raises(ExpressionError, match=match):
        parse_expression(text, "x(t)")


def test_expression_trajectory_refusals():
    with pytest.raises(ExpressionError, match=r"psi\(t\).*unknown symbol 'u'"):
        from_expressions("t", "0", "u", 1.0)
    with pytest.raises(ExpressionError, match=r"y\(t\): value is not finite at t = 0 s"):
        from_expressions("t", "log(t)", "0", 1.0)
    with pytest.raises(ExpressionError, match=r"x\(t\): derivative 1 is not finite at t = 0 s"):
        from_expressions("sqrt(t)", "0", "0", 1.0)
    with pytest.raises(ExpressionError, match="duration_s"):
        from_expressions("t", "0", "0", -1.0)


def _doc():
    seg = cut(line((0, 0, 0), (0.5, 0.2, 0.3), 2.0))
    return seg, json.loads(dumps(TrajectoryFile(seg, "kit-100mm")))


def test_trajectory_file_round_trip(tmp_path):
    seg, doc = _doc()
    p = tmp_path / "t.json"
    write(p, TrajectoryFile(seg, "kit-100mm", 1.25))
    back = read(p)
    assert back.segmented.records.tolist() == seg.records.tolist()
    assert back.profile == "kit-100mm" and back.time_scale == 1.25
    assert doc["units"]["ax_um_s2"] == "um/s^2" and doc["duration_s"] == pytest.approx(2.0)


@pytest.mark.parametrize("change, match", [
    (lambda d: "{", "not JSON"),
    (lambda d: {**d, "format": "other"}, "not a mecanum-trajectory file"),
    (lambda d: {**d, "version": 2}, "version 2 is not supported"),
    (lambda d: {**d, "fields": d["fields"][::-1]}, "field list differs"),
    (lambda d: {**d, "segments": []}, "segments must be a non-empty list"),
    (lambda d: {**d, "segments": [d["segments"][0][:5]]}, "segment 1 must be a list of 10"),
    (lambda d: {**d, "segments": [[1000, 1.5] + d["segments"][0][2:]]}, "x_um must be an integer"),
    (lambda d: {**d, "segments": [[1000, 2 ** 31] + d["segments"][0][2:]]}, "x_um = 2147483648 outside"),
    (lambda d: {**d, "segments": [[999] + d["segments"][0][1:]]}, "duration_us = 999 outside"),
    (lambda d: {**d, "start": [5] + d["start"][1:]}, "start must have duration_us 0"),
])
def test_malformed_trajectory_files(change, match):
    _, doc = _doc()
    changed = change(doc)
    text = changed if isinstance(changed, str) else json.dumps(changed)
    with pytest.raises(TrajFileError, match=match):
        loads(text, "t.json")
