"""The reproduction command writes every result of chapter 2, and the numbers in it hold.

One run of ``python -m mecanum.thesis --out DIR`` (in process) serves all tests; expected
values are computed here from closed forms, not typed in.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import time

import numpy as np
import pytest

from mecanum.profiles import load_robot
from mecanum.thesis.__main__ import run
from mecanum.thesis.chapter2 import TABLE_2_1, TABLE_DURATION_S, TRAILER

FIGURES = ["fig-2-04", "fig-2-05", "fig-2-06", "fig-2-07", "fig-2-08", "fig-2-09", "fig-2-10",
           "fig-2-11", "fig-11", "fig-2-12", "fig-2-13", "fig-2-14", "fig-2-16", "fig-2-17",
           "fig-2-18", "fig-2-19", "fig-2-20", "fig-2-21"]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """Run the command once per test session, even when pytest-xdist spreads these tests over
    several workers: under xdist the base temp's parent belongs to this session and is shared by
    its workers (without xdist the base temp itself is used); the first worker to create
    the lock directory runs the command while the others wait for its 'done' marker."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the session's directory, above the per-worker ones
    d = root / "thesis-reproduction"
    done = root / "thesis-reproduction.done"
    try:
        os.mkdir(root / "thesis-reproduction.lock")
    except FileExistsError:
        deadline = time.monotonic() + 300
        while not done.exists():
            if time.monotonic() > deadline:
                pytest.fail("the reproduction run of another worker did not finish")
            time.sleep(0.2)
        text = done.read_text()
        if text.startswith("FAILED"):
            pytest.fail(f"the reproduction run of another worker {text}")
        return d, text
    d.mkdir(exist_ok=True)
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            code = run(["--out", str(d)])
        assert code == 0
    except BaseException as exc:
        done.write_text(f"FAILED: {exc!r}")
        raise
    done.write_text(buf.getvalue())
    return d, buf.getvalue()


def read(path):
    with path.open() as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    return {h: body[:, i] for i, h in enumerate(header)}


def test_every_figure_and_the_table_is_written(out):
    d, stdout = out
    for stem in FIGURES:
        png = d / f"{stem}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", stem
        data = read(d / f"{stem}.csv")
        assert all(len(v) > 1 and np.all(np.isfinite(v)) for v in data.values()), stem
    assert (d / "table-2-1.csv").is_file()
    assert "19 results of thesis chapter 2 written to" in stdout
    for label in ("Fig. 2.4", "Fig. 2.9", "Figure 11", "Fig. 2.21", "Table 2.1"):
        assert f"{label}:" in stdout


def test_each_printed_item_names_files_that_exist(out):
    # The command prints str(item) for every item reproduce() returns: "label: files -- summary".
    d, stdout = out
    lines = [ln for ln in stdout.splitlines() if " -- " in ln]
    assert len(lines) == 19
    written = set()
    for ln in lines:
        files = ln.split(": ", 1)[1].split(" -- ")[0].split(", ")
        for f in files:
            assert (d / f).is_file(), ln
            written.add(f)
    assert written == {p.name for p in d.iterdir()}


def test_fig_2_4_is_the_closed_form_straight_line(out):
    d, _ = out
    robot = load_robot("thesis-sim")
    data = read(d / "fig-2-04.csv")
    t = data["t_s"]
    # phi_dot_1 = 0, phi_dot_2 = phi_dot_3 = t on the X-pattern robot: v_x = v_y = R t / 2.
    np.testing.assert_allclose(data["x_m"], robot.R_m * t**2 / 4, atol=1e-12)
    np.testing.assert_allclose(data["y_m"], robot.R_m * t**2 / 4, atol=1e-12)
    np.testing.assert_allclose(data["phi_dot_4_rad_s"], 0.0, atol=1e-12)


def test_fig_2_10_matches_eq_14_with_equal_torques(out):
    d, _ = out
    r = load_robot("thesis-sim")
    data = read(d / "fig-2-10.csv")
    # Equal torques: only eq. 14 is forced, x_ddot = 4 M / (R (m + 4 J_w33 / R^2)).
    acc = 4 * 1e-3 / (r.R_m * (r.m_total_kg + 4 * r.J_w33_kg_m2 / r.R_m**2))
    np.testing.assert_allclose(data["x_m"], acc * data["t_s"] ** 2 / 2, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(data["y_m"], 0.0, atol=1e-15)


def test_table_2_1_printed_pairs_do_not_reach_the_line_except_at_45_degrees(out):
    d, _ = out
    robot = load_robot("thesis-sim")
    tab = read(d / "table-2-1.csv")
    assert list(tab["roller_angle_deg"]) == list(TABLE_2_1)
    for i, ang in enumerate(tab["roller_angle_deg"]):
        gap = abs(tab["sim_x_mm"][i] - tab["sim_y_mm"][i])
        if ang == 45:
            assert gap < 1e-9
            expected = robot.R_m * 0.5 * TABLE_DURATION_S**2 / 4 * 1e3
            assert tab["sim_x_mm"][i] == pytest.approx(expected, rel=1e-9)
        else:
            assert gap > 10.0
        # RK4 simulation and quadrature of the exact body velocity agree.
        assert tab["sim_x_mm"][i] == pytest.approx(tab["quad_x_mm"][i], abs=1e-6)
        # The printed distance is within 0.5 % of R a2 t^2 / 4, the forward travel in the
        # body frame, and differs from the simulated world x for every angle but 45 deg.
        assert abs(tab["thesis_x_over_body_forward"][i] - 1) < 5e-3
        if not np.isnan(tab["solved_a2"][i]):
            assert tab["solved_a2"][i] + tab["solved_a3"][i] == pytest.approx(1.0)


def test_fig_2_9_phi4_vanishes_only_at_45_degrees(out):
    d, _ = out
    data = read(d / "fig-2-09.csv")
    t = data["t_s"]
    for ang in (10, 30, 45, 60):
        a2, a3, _ = TABLE_2_1[ang]
        # phi_dot_4 = (a2 - a3) t for the X pattern with phi_dot_1 = 0 (any roller angle).
        np.testing.assert_allclose(data[f"phi_dot_4_rad_s_{ang}deg"], (a2 - a3) * t, atol=1e-9)


def test_figure_11_and_2_13_constant_velocity_needs_no_torque(out):
    d, _ = out
    r = load_robot("thesis-sim")
    m = read(d / "fig-11.csv")
    for i in range(1, 5):
        np.testing.assert_allclose(m[f"M_{i}_n_m"], 0.0, atol=1e-9)
    u = read(d / "fig-2-13.csv")
    phi_dot = r.K @ np.array([1.0, 1.0, 0.0])
    for i in range(1, 5):
        np.testing.assert_allclose(u[f"U_{i}_v"], r.cv_n_m_s_per_rad * phi_dot[i - 1] / r.cu_n_m_per_v, atol=1e-9)


def test_trailer_figures_keep_the_rod_and_drive_straight(out):
    d, _ = out
    for stem in ("fig-2-17", "fig-2-20"):
        data = read(d / f"{stem}.csv")
        np.testing.assert_allclose(data["rod_length_m"], TRAILER.rod_length_m, atol=1e-12)
        assert abs(data["theta_rad"][-1]) < abs(data["theta_rad"][0])
    robot = read(d / "fig-2-16.csv")
    np.testing.assert_allclose(robot["y_G_m"], 0.0, atol=1e-12)
    rates = read(d / "fig-2-21.csv")
    np.testing.assert_allclose(rates["phi_dot_4_rad_s"], 0.5 * rates["t_s"], atol=1e-9)
    assert math.isfinite(read(d / "fig-2-18.csv")["phi_dot_5_rad_s"][-1])
