"""Regenerate every result of thesis chapter 2 that can be regenerated.

Each ``_fig_*`` function computes one result with the reference model, writes a PNG and a CSV
of exactly the plotted data, and returns an :class:`Item` with a one-line summary of what came
out (numbers the documentation compares with the thesis).  The procedures, and where the thesis
leaves an input unstated the choice made here, are listed in docs/seed-reproduction.md; the
constants below are those choices, in one place.

Units: SI throughout (the thesis-sim profile: lengths in metres, R = 0.01 m, all masses and
inertias 1 kg and 1 kg m^2); plots show millimetres where the thesis quotes millimetres.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402
from scipy.integrate import quad  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from ..model.allocation import feedforward  # noqa: E402
from ..model.geometry import Robot  # noqa: E402
from ..model.reference import from_sympy  # noqa: E402
from ..model.simulate import (open_loop_torques, open_loop_voltages, simulate_dynamic,  # noqa: E402
                              simulate_kinematic, wheel_angles_along, initial_state)
from ..model.trailer import Scenario, Trailer, TrailerSystem  # noqa: E402
from ..profiles import load_robot  # noqa: E402

__all__ = ["Item", "reproduce", "PROFILE", "TRAILER", "TABLE_2_1"]

#: The robot of sections 2.2-2.5.
PROFILE = "thesis-sim"
#: Kinematic figures 2.4-2.9: duration and fixed RK4 step (the thesis says only "50 iterations").
KIN_DURATION_S = 10.0
KIN_STEP_S = 0.01
#: Dynamic figures 2.10-2.11: duration and RK4 step.
DYN_DURATION_S = 10.0
DYN_STEP_S = 0.01
#: Section 2.6 gives no trailer dimensions: a rod of 300 mm, the robot's own half-track of
#: 50 mm and wheel radius of 10 mm, and X-pattern rollers for the Mecanum trailer.
TRAILER = Trailer(rod_length_m=0.3, half_track_m=0.05, wheel_radius_m=0.01,
                  roller_angle_5_rad=math.pi / 4, roller_angle_6_rad=-math.pi / 4)
#: Initial rod/trailer angle of the trailer simulations (the thesis gives none): 30 degrees,
#: so that the figures show the trailer swinging in behind the robot.
TRAILER_THETA0_RAD = math.radians(30.0)
TRAILER_DURATION_S = 10.0
TRAILER_STEP_S = 0.01
#: Table 2.1 as printed: roller angle [deg] -> (a_2, a_3, x = y at t = 10 s [mm]).
TABLE_2_1 = {
    10: (0.2, 1.05, 49.97), 20: (0.285, 0.705, 71.1), 30: (0.31, 0.488, 77.41),
    45: (0.5, 0.5, 124.73), 50: (0.527, 0.473, 131.42), 60: (0.559, 0.431, 139.31),
    70: (0.5783, 0.4227, 144.02), 80: (0.5603, 0.4397, 139.43),
}
TABLE_DURATION_S = 10.0


@dataclass
class Item:
    """One reproduced result: its thesis label, the files written and a summary line."""

    name: str
    files: list[Path] = field(default_factory=list)
    summary: str = ""

    def __str__(self) -> str:
        return f"{self.name}: {', '.join(f.name for f in self.files)} -- {self.summary}"


# ---- output helpers ----------------------------------------------------------------------------
def _csv(path: Path, columns: dict[str, Sequence[float]]) -> Path:
    names = list(columns)
    data = [np.asarray(columns[n], dtype=float).reshape(-1) for n in names]
    n = {len(d) for d in data}
    if len(n) != 1:
        raise ValueError(f"{path.name}: columns of different lengths {sorted(n)}")
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*data):
            w.writerow([f"{v:.12g}" for v in row])
    return path


def _plot(path: Path, title: str, panels: list[dict], ncols: int | None = None) -> Path:
    """panels: dicts with x, ys (list of (label, y)), xlabel, ylabel, title, equal."""
    n = len(panels)
    ncols = ncols or min(n, 3)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.4 * nrows), squeeze=False)
    for ax, p in zip(axes.flat, panels):
        for label, y in p["ys"]:
            ax.plot(p["x"], y, label=label)
        ax.set_xlabel(p["xlabel"])
        ax.set_ylabel(p["ylabel"])
        ax.set_title(p.get("title", ""), fontsize=9)
        ax.grid(True, alpha=0.3)
        if p.get("equal"):
            ax.set_aspect("equal", adjustable="datalim")
        if len(p["ys"]) > 1:
            ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _traj_panel(x_m, y_m, title="centre of mass G") -> dict:
    return dict(x=np.asarray(x_m) * 1e3, ys=[("", np.asarray(y_m) * 1e3)], xlabel="x [mm]",
                ylabel="y [mm]", title=title, equal=True)


def _time_panel(t, y, ylabel, title="") -> dict:
    return dict(x=t, ys=[("", y)], xlabel="t [s]", ylabel=ylabel, title=title)


def _grid(duration_s: float, step_s: float) -> np.ndarray:
    return np.linspace(0.0, duration_s, int(round(duration_s / step_s)) + 1)


def _tsym():
    return sp.Symbol("t", real=True)


# ---- section 2.2: kinematics from three wheel rates -----------------------------------------------
def _kinematic_from_rates(out: Path, robot: Robot, stem: str, label: str,
                          rates: Callable[[float], Sequence[float]], text: str) -> Item:
    t = _grid(KIN_DURATION_S, KIN_STEP_S)
    res = simulate_kinematic(robot, rates, t, known_wheels=(1, 2, 3), method="rk4")
    x, y, psi = res.pose.T
    files = [
        _plot(out / f"{stem}.png", f"{label}: {text}", [_traj_panel(x, y)]),
        _csv(out / f"{stem}.csv", {"t_s": t, "x_m": x, "y_m": y, "psi_rad": psi,
                                   "phi_dot_1_rad_s": res.phi_dot_rad_s[:, 0],
                                   "phi_dot_2_rad_s": res.phi_dot_rad_s[:, 1],
                                   "phi_dot_3_rad_s": res.phi_dot_rad_s[:, 2],
                                   "phi_dot_4_rad_s": res.phi_dot_rad_s[:, 3]}),
    ]
    return Item(label, files, f"end at x = {x[-1] * 1e3:.4g} mm, y = {y[-1] * 1e3:.4g} mm, "
                              f"psi = {math.degrees(psi[-1]):.4g} deg; phi_dot_4(10 s) = "
                              f"{res.phi_dot_rad_s[-1, 3]:.4g} rad/s")


def _wheel_angles_for(out: Path, robot: Robot, stem: str, label: str, x_expr, y_expr,
                      duration_s: float, wheels: Sequence[int], text: str) -> Item:
    ts = _tsym()
    traj = from_sympy(x_expr(ts), y_expr(ts), sp.Integer(0), ts, duration_s=duration_s, name=text)
    t = _grid(duration_s, KIN_STEP_S)
    phi = wheel_angles_along(robot, traj, t, method="rk4", substeps=1)
    pose = traj(t).pose
    panels = [_traj_panel(pose[:, 0], pose[:, 1])]
    panels += [_time_panel(t, phi[:, w - 1], f"phi_{w} [rad]", f"wheel {w}") for w in wheels]
    files = [
        _plot(out / f"{stem}.png", f"{label}: {text}", panels),
        _csv(out / f"{stem}.csv", {"t_s": t, "x_m": pose[:, 0], "y_m": pose[:, 1], "psi_rad": pose[:, 2],
                                   **{f"phi_{w}_rad": phi[:, w - 1] for w in range(1, 5)}}),
    ]
    ends = ", ".join(f"phi_{w}(T) = {phi[-1, w - 1]:.4g} rad" for w in range(1, 5))
    return Item(label, files, f"{text} over {duration_s:.4g} s; {ends}")


# ---- section 2.3: Table 2.1 and Fig. 2.9 ---------------------------------------------------------
def _symmetric_robot(robot: Robot, delta_deg: float) -> Robot:
    d = math.radians(delta_deg)
    return robot.replace(delta_rad=[d, -d, -d, d])


def _endpoint_quadrature(robot: Robot, a2: float, a3: float, T: float) -> tuple[float, float, float]:
    """World position and heading at T for phi_dot = (0, a2 t, a3 t): the body velocity is
    t * nu1 exactly, so psi = nu1[2] t^2 / 2 and the position is a quadrature."""
    nu1 = np.linalg.solve(robot.K[:3], [0.0, a2, a3])
    k = nu1[2] / 2.0

    def vx(t):
        p = k * t * t
        return t * (nu1[0] * math.cos(p) - nu1[1] * math.sin(p))

    def vy(t):
        p = k * t * t
        return t * (nu1[0] * math.sin(p) + nu1[1] * math.cos(p))

    opts = dict(epsabs=1e-13, epsrel=1e-11, limit=200)
    return quad(vx, 0.0, T, **opts)[0], quad(vy, 0.0, T, **opts)[0], k * T * T


def _solve_table_row(robot: Robot, a2_printed: float, T: float) -> tuple[float, float] | None:
    """a_2 in (0, 1) with a_3 = 1 - a_2 putting the end point on x = y, nearest the printed a_2."""
    def g(a2):
        x, y, _ = _endpoint_quadrature(robot, a2, 1.0 - a2, T)
        return x - y

    grid = np.linspace(0.005, 0.995, 100)
    vals = [g(a) for a in grid]
    roots = [brentq(g, grid[i], grid[i + 1], xtol=1e-13) for i in range(len(grid) - 1)
             if vals[i] == 0.0 or vals[i] * vals[i + 1] < 0.0]
    if not roots:
        return None
    a2 = min(roots, key=lambda r: abs(r - a2_printed))
    return a2, _endpoint_quadrature(robot, a2, 1.0 - a2, T)[0]


def _table_2_1(out: Path, robot: Robot) -> tuple[Item, Item]:
    T = TABLE_DURATION_S
    t = _grid(T, KIN_STEP_S)
    rows: dict[str, list[float]] = {k: [] for k in (
        "roller_angle_deg", "thesis_a2", "thesis_a3", "thesis_x_mm", "sim_x_mm", "sim_y_mm",
        "sim_psi_deg", "quad_x_mm", "quad_y_mm", "body_forward_mm", "thesis_x_over_body_forward",
        "solved_a2", "solved_a3", "solved_x_mm")}
    phi4 = {}
    for ang, (a2, a3, x_mm) in TABLE_2_1.items():
        rb = _symmetric_robot(robot, ang)
        res = simulate_kinematic(rb, lambda tt, a2=a2, a3=a3: (0.0, a2 * tt, a3 * tt), t,
                                 known_wheels=(1, 2, 3), method="rk4")
        xq, yq, _ = _endpoint_quadrature(rb, a2, a3, T)
        # With phi_dot_1 = 0 the body-frame forward speed is R (phi_dot_1 + phi_dot_2) / 2 for
        # any roller angle of this X pattern: distance R a2 T^2 / 4 if the heading were fixed.
        fwd = rb.R_m * a2 * T * T / 4.0
        solved = _solve_table_row(rb, a2, T)
        sol = (solved[0], 1.0 - solved[0], solved[1] * 1e3) if solved else (math.nan,) * 3
        vals = [ang, a2, a3, x_mm, res.pose[-1, 0] * 1e3, res.pose[-1, 1] * 1e3,
                math.degrees(res.pose[-1, 2]), xq * 1e3, yq * 1e3, fwd * 1e3, x_mm / (fwd * 1e3),
                *sol]
        for k, v in zip(rows, vals):
            rows[k].append(v)
        phi4[ang] = (res.phi_rad[:, 3], res.phi_dot_rad_s[:, 3])
    table = Item("Table 2.1", [_csv(out / "table-2-1.csv", rows)])
    dev = np.abs(np.array(rows["sim_x_mm"]) - np.array(rows["sim_y_mm"]))
    table.summary = (
        f"with the printed a2, a3 the robot ends on x = y only at 45 deg (|x - y| up to "
        f"{dev.max():.4g} mm elsewhere); printed x / (R a2 t^2 / 4) in "
        f"[{min(rows['thesis_x_over_body_forward']):.4f}, {max(rows['thesis_x_over_body_forward']):.4f}]")
    angles = (10, 30, 45, 60)
    panels = [_time_panel(t, phi4[a][0], "phi_4 [rad]", f"roller angle {a} deg") for a in angles]
    cols = {"t_s": t}
    for a in angles:
        cols[f"phi_4_rad_{a}deg"] = phi4[a][0]
        cols[f"phi_dot_4_rad_s_{a}deg"] = phi4[a][1]
    fig = Item("Fig. 2.9", [
        _plot(out / "fig-2-09.png", "Fig. 2.9: phi_4(t) with the Table 2.1 inputs", panels, ncols=2),
        _csv(out / "fig-2-09.csv", cols)])
    fig.summary = ", ".join(f"phi_4(10 s) = {phi4[a][0][-1]:.4g} rad at {a} deg" for a in angles)
    return table, fig


# ---- section 2.4: dynamics under given torques ---------------------------------------------------
def _dynamic_from_torques(out: Path, robot: Robot, stem: str, label: str,
                          torques: Callable[[float], Sequence[float]], text: str) -> Item:
    t = _grid(DYN_DURATION_S, DYN_STEP_S)
    res = simulate_dynamic(robot, t, np.zeros(10), torques=torques, method="rk4")
    x, y, psi = res.pose.T
    files = [
        _plot(out / f"{stem}.png", f"{label}: {text}", [_traj_panel(x, y)]),
        _csv(out / f"{stem}.csv", {"t_s": t, "x_m": x, "y_m": y, "psi_rad": psi,
                                   "v_x_m_s": res.nu[:, 0], "v_y_m_s": res.nu[:, 1],
                                   "omega_rad_s": res.nu[:, 2]}),
    ]
    return Item(label, files, f"end at x = {x[-1] * 1e3:.6g} mm, y = {y[-1] * 1e3:.3g} mm, "
                              f"psi = {psi[-1]:.3g} rad (straight along the body's x axis)")


# ---- section 2.5: minimum-energy torques and voltages ---------------------------------------------
def _allocation_figure(out: Path, robot: Robot, stem: str, label: str, x_expr, y_expr,
                       duration_s: float, kind: str, text: str) -> Item:
    ts = _tsym()
    traj = from_sympy(x_expr(ts), y_expr(ts), sp.Integer(0), ts, duration_s=duration_s, name=text)
    t = _grid(duration_s, 0.005)
    s = traj(t)
    ff = feedforward(robot, s.pose[..., 2], s.velocity, s.acceleration)
    values = ff.torques_n_m if kind == "torque" else ff.voltages_v
    unit = "N m" if kind == "torque" else "V"
    sym = "M" if kind == "torque" else "U"
    panels = [_time_panel(t, values[:, i], f"{sym}_{i + 1} [{unit}]", f"wheel {i + 1}") for i in range(4)]
    cols = {"t_s": t, "x_m": s.pose[:, 0], "y_m": s.pose[:, 1]}
    cols.update({f"{sym}_{i + 1}_{'n_m' if kind == 'torque' else 'v'}": values[:, i] for i in range(4)})
    # Open-loop check: the computed inputs drive the dynamic model along the trajectory.
    t_chk = _grid(duration_s, 0.01)
    drive = open_loop_torques(robot, traj) if kind == "torque" else open_loop_voltages(robot, traj)
    kw = {"torques": drive} if kind == "torque" else {"voltages": drive}
    sim = simulate_dynamic(robot, t_chk, initial_state(traj), method="rk4", **kw)
    err = float(np.max(np.linalg.norm(sim.pose[:, :2] - traj(t_chk).pose[:, :2], axis=1)))
    files = [_plot(out / f"{stem}.png", f"{label}: {text}", panels, ncols=2),
             _csv(out / f"{stem}.csv", cols)]
    peak = float(np.max(np.abs(values)))
    return Item(label, files, f"{text}: peak |{sym}| = {peak:.4g} {unit}; replayed open loop, the "
                              f"dynamic model stays within {err:.2g} m of the trajectory")


# ---- section 2.6: robot and trailer ------------------------------------------------------------------
def _trailer_figures(out: Path, robot: Robot, scenario: Scenario, known: dict, labels: Sequence[str],
                     stems: Sequence[str], text: str, rate_wheels: Sequence[int]) -> list[Item]:
    system = TrailerSystem(scenario, TRAILER, robot)
    q0 = np.zeros(len(system.coordinates))
    q0[system.index("theta")] = TRAILER_THETA0_RAD
    traj = system.simulate(q0, known, TRAILER_DURATION_S, TRAILER_STEP_S)
    t = traj.t_s
    xg, yg = traj.column("x_G"), traj.column("y_G")
    xt, yt = traj.trailer_xy_m.T
    theta = traj.column("theta")
    rod = traj.rod_length_m()
    items = []
    f1 = [_plot(out / f"{stems[0]}.png", f"{labels[0]}: robot's centre of mass ({text})", [_traj_panel(xg, yg)]),
          _csv(out / f"{stems[0]}.csv", {"t_s": t, "x_G_m": xg, "y_G_m": yg, "psi_rad": traj.column("psi")})]
    items.append(Item(labels[0], f1, f"robot ends at ({xg[-1] * 1e3:.4g}, {yg[-1] * 1e3:.3g}) mm, "
                                     f"psi = {traj.column('psi')[-1]:.3g} rad"))
    f2 = [_plot(out / f"{stems[1]}.png", f"{labels[1]}: trailer's centre ({text})", [_traj_panel(xt, yt, "trailer centre T")]),
          _csv(out / f"{stems[1]}.csv", {"t_s": t, "x_T_m": xt, "y_T_m": yt, "theta_rad": theta,
                                         "hitch_angle_rad": traj.hitch_angle_rad(), "rod_length_m": rod})]
    items.append(Item(labels[1], f2, f"trailer ends at ({xt[-1] * 1e3:.4g}, {yt[-1] * 1e3:.4g}) mm, theta "
                                     f"{math.degrees(theta[0]):.3g} -> {math.degrees(theta[-1]):.3g} deg; "
                                     f"rod length kept to {np.ptp(rod):.1e} m"))
    panels = [_time_panel(t, traj.rate(f"phi_{w}"), f"phi_dot_{w} [rad/s]", f"wheel {w}") for w in rate_wheels]
    f3 = [_plot(out / f"{stems[2]}.png", f"{labels[2]}: wheel rates ({text})", panels),
          _csv(out / f"{stems[2]}.csv", {"t_s": t, **{f"phi_dot_{w}_rad_s": traj.rate(f"phi_{w}") for w in rate_wheels}})]
    items.append(Item(labels[2], f3, ", ".join(f"phi_dot_{w}(10 s) = {traj.rate(f'phi_{w}')[-1]:.4g} rad/s"
                                               for w in rate_wheels)))
    return items


# ---- the whole chapter -----------------------------------------------------------------------------
def reproduce(out_dir: Path | str) -> list[Item]:
    """Write every reproducible result of chapter 2 into out_dir (created if needed).

    Returns the items in thesis order.  Raises whatever the model raises if the profile is
    missing or invalid (ProfileError, a ValueError).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = load_robot(PROFILE)
    items: list[Item] = []
    items.append(_kinematic_from_rates(out, robot, "fig-2-04", "Fig. 2.4", lambda t: (0.0, t, t),
                                       "phi_dot_1 = 0, phi_dot_2 = phi_dot_3 = t"))
    items.append(_kinematic_from_rates(out, robot, "fig-2-05", "Fig. 2.5",
                                       lambda t: (0.0, math.sin(t), math.cos(t)),
                                       "phi_dot_1 = 0, phi_dot_2 = sin t, phi_dot_3 = cos t"))
    items.append(_wheel_angles_for(out, robot, "fig-2-06", "Fig. 2.6", lambda t: t, lambda t: t,
                                   KIN_DURATION_S, (2, 3), "x = y = t, psi = 0"))
    items.append(_wheel_angles_for(out, robot, "fig-2-07", "Fig. 2.7", sp.cos, sp.sin, 2 * math.pi,
                                   (1, 2, 3, 4), "x = cos t, y = sin t, psi = 0"))
    items.append(_wheel_angles_for(out, robot, "fig-2-08", "Fig. 2.8", lambda t: sp.cos(2 * t), sp.sin,
                                   2 * math.pi, (1, 2, 3, 4), "x = cos 2t, y = sin t, psi = 0"))
    items.extend(_table_2_1(out, robot))
    items.append(_dynamic_from_torques(out, robot, "fig-2-10", "Fig. 2.10", lambda t: [1e-3] * 4,
                                       "M_1 = M_2 = M_3 = M_4 = 1 N mm"))
    items.append(_dynamic_from_torques(out, robot, "fig-2-11", "Fig. 2.11", lambda t: [1e-3 * t] * 4,
                                       "M_1 = M_2 = M_3 = M_4 = t N mm"))
    items.append(_allocation_figure(out, robot, "fig-11", "Figure 11", lambda t: t, lambda t: t,
                                    KIN_DURATION_S, "torque", "minimum-energy torques for x = y = t"))
    items.append(_allocation_figure(out, robot, "fig-2-12", "Fig. 2.12", lambda t: sp.cos(2 * t), sp.sin,
                                    2 * math.pi, "torque", "minimum-energy torques for x = cos 2t, y = sin t"))
    items.append(_allocation_figure(out, robot, "fig-2-13", "Fig. 2.13", lambda t: t, lambda t: t,
                                    KIN_DURATION_S, "voltage", "minimum-energy voltages for x = y = t"))
    items.append(_allocation_figure(out, robot, "fig-2-14", "Fig. 2.14", sp.cos, sp.sin, 2 * math.pi,
                                    "voltage", "minimum-energy voltages for x = cos t, y = sin t"))
    half_t = {w: (lambda t: 0.5 * t) for w in (1, 2, 3)}
    items.extend(_trailer_figures(out, robot, Scenario.CONVENTIONAL_FIXED, half_t,
                                  ("Fig. 2.16", "Fig. 2.17", "Fig. 2.18"), ("fig-2-16", "fig-2-17", "fig-2-18"),
                                  "scenario 2, phi_dot_1..3 = 0.5 t", (5, 6)))
    items.extend(_trailer_figures(out, robot, Scenario.MECANUM_FIXED, {**half_t, 6: (lambda t: 0.5 * t)},
                                  ("Fig. 2.19", "Fig. 2.20", "Fig. 2.21"), ("fig-2-19", "fig-2-20", "fig-2-21"),
                                  "scenario 4, phi_dot_1..3 = phi_dot_6 = 0.5 t", (4,)))
    return items
