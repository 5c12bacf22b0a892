"""Golden vectors of the double-precision model, for the C unit tests and the ARM replay.

    python -m mecanum.fw.vectors --out build/vectors

writes ``kinematics.vec``, ``alloc.vec``, ``traj.vec`` and ``odometry.vec``. Inputs are in
the core's fixed-point encoding (the integers the C API takes); expected outputs are doubles
in SI units computed by the reference model (``mecanum.model``) or, for behaviour the model
does not cover, by ``mecanum.fw.oracle``, each line carrying the tolerance it must meet.
The output is reproducible byte for byte (fixed seeds, fixed formatting).

Format: whitespace-separated tokens, one record per line, readable with ``fscanf``::

    MECVEC <version> <kind>
    ROBOT <name> <n>                 n parameter lines follow: <TABLE_NAME> <int32 value>
    <SECTION> <count>                count record lines follow (layouts below)
    ...                              more ROBOT blocks and sections
    END

Sections (``q`` = integer input in the named Q-format, other values doubles in SI units):

    IK   vx_q24 vy_q24 omega_q24 | rate1..rate4 [rad/s] | tol [rad/s]
    FK   rate1_q16..rate4_q16 | vx vy omega [m/s, rad/s] tol_vel | residual [rad/s] tol_res
    FF   vx_q24 vy_q24 omega_q24 ax_q20 ay_q20 alpha_q20 | U1..U4 [V] tol_U | M1..M4 [N m] tol_M
    SAT  U1_q16..U4_q16 limit_q16 | flags | U1..U4 [V] tol_U
    TRAJ <nseg> (no ROBOT) followed by one START line and nseg SEG lines:
         START x_um y_um psi_urad vx_um_s vy_um_s omega_urad_s ax_um_s2 ay_um_s2 alpha_urad_s2
         SEG   duration_us <the same nine end-state integers>
         then EVAL <count> lines:
         t_us | x y psi vx vy omega ax ay alpha [SI, psi in rad] | tol_pos tol_psi tol_vel tol_acc
    ODOM <mode> <bits> <steps> followed by
         POSE x_q32 y_q32 heading_u64
         COUNTS c1 c2 c3 c4              (raw counters at the reset)
         then <steps> lines: c1 c2 c3 c4 | x y psi [m, rad] | tol_pos tol_psi

ROBOT blocks list every parameter of ``mec_param_table`` by name; a reader starts from
``mec_param_defaults`` and writes each value at the table's offset, then runs
``mec_geom_compute``. Saturation records are only emitted where the expected flags are
unambiguous (the peak is not within a few units of the limit, and the null step's optimum is
unique).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Iterable

import numpy as np

from mecanum.fw import core as fwcore
from mecanum.fw import params as fwp
from mecanum.fw.oracle import (encoder_counts, minmax_null_step, quintic_segment,
                               reference_poses, saturate, smooth_drive, traj_coefficient_peak)
from mecanum.model import allocation, dynamics, kinematics
from mecanum.profiles import load_robot

__all__ = ["FORMAT_VERSION", "TOLERANCES", "thesis_solid_wheels", "vector_robots", "write_all", "main"]

FORMAT_VERSION = 1

#: Tolerance of every expected value (SI). Rates and voltages are the issue's targets; the
#: others are a few units of the core's output formats, far below what the rates and voltages
#: derived from them need.
TOLERANCES = {
    "rate_rad_s": 1e-4, "volt_v": 1e-3, "vel": 2e-6, "torque_n_m": 3e-5,
    "traj_pos_m": 1e-5, "traj_psi_rad": 1e-6, "traj_vel": 2e-6, "traj_acc": 2e-4,
    "odom_pos_m": 1e-3, "odom_psi_rad": 1e-4,
}

SPEED_MAX_M_S = 3.0
YAW_RATE_MAX_RAD_S = 10.0
ACC_MAX_M_S2 = 5.0
YAW_ACC_MAX_RAD_S2 = 20.0


def _g(x: float) -> str:
    return format(float(x), ".17g")


def _line(*tokens) -> str:
    return " ".join(t if isinstance(t, str) else (_g(t) if isinstance(t, float) else str(int(t)))
                    for t in tokens) + "\n"


# ---- robots ----------------------------------------------------------------------------------

def _general(core, seed: int) -> dict:
    """A general geometry: unequal roller angles, wheels off the rectangle, G off-centre."""
    rng = np.random.default_rng(seed)
    base = load_robot("kit-100mm")
    params = fwp.robot_to_params(core, base)
    half_l, half_d = rng.integers(90_000, 250_000, 2)
    j = rng.integers(-25_000, 25_000, (2, 4))
    params["wheel_x_um"] = [int(v) for v in np.array([half_l, half_l, -half_l, -half_l]) + j[0]]
    params["wheel_y_um"] = [int(v) for v in np.array([half_d, -half_d, half_d, -half_d]) + j[1]]
    d = rng.integers(25_000, 65_000, 4)
    params["roller_angle_mdeg"] = [int(d[0]), -int(d[1]), -int(d[2]), int(d[3])]
    params["wheel_radius_um"] = int(rng.integers(30_000, 80_000))
    params["mass_body_mg"] = int(rng.integers(1_000_000, 10_000_000))
    params["encoder_bits"] = 16
    return params


def thesis_solid_wheels():
    """The thesis-sim robot with the wheel inertias of a solid wheel of its size.

    The thesis sets every inertial parameter to 1 in SI units, which for a 10 mm wheel means
    J_w33 = 1 kg m^2 and a feedforward of 100 N m per m/s^2, beyond the core's documented
    range (16 N m per m/s^2, mec_geometry.h), so the core refuses the profile as it is. A
    solid cylinder of the thesis's m_w = 1 kg and R = 10 mm, 20 mm wide, has
    J_w33 = m_w R^2 / 2 and J_w22 = m_w (3 R^2 + h^2) / 12; every other value is the profile's.
    """
    r = load_robot("thesis-sim")
    h = 0.020
    return r.replace(J_w33_kg_m2=r.m_w_kg * r.R_m**2 / 2,
                     J_w22_kg_m2=r.m_w_kg * (3 * r.R_m**2 + h**2) / 12,
                     name="thesis-solid-wheels")


def vector_robots(core) -> list[tuple[str, dict]]:
    """The robots the vectors are made for: the thesis robot (with solid-wheel inertias, see
    :func:`thesis_solid_wheels`), the kit profile and two general geometries."""
    out = [("thesis-solid-wheels", fwp.robot_to_params(core, thesis_solid_wheels())),
           ("kit-100mm", fwp.robot_to_params(core, load_robot("kit-100mm")))]
    out += [(f"general-{k}", _general(core, 100 + k)) for k in (1, 2)]
    return out


def _robot_block(core, name: str, params: dict) -> str:
    by_name = fwp.params_by_name(core, params)
    return _line("ROBOT", name, len(by_name)) + "".join(_line(k, v) for k, v in by_name.items())


def _null_in_core_sign(robot) -> np.ndarray:
    n = kinematics.left_null_vector(robot)
    return n if n[np.argmax(np.abs(n) > 1e-12)] > 0 else -n


def _body_states(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    speed = SPEED_MAX_M_S * np.sqrt(rng.uniform(0, 1, n))
    ang = rng.uniform(-math.pi, math.pi, n)
    w = rng.uniform(-YAW_RATE_MAX_RAD_S, YAW_RATE_MAX_RAD_S, n)
    amag = ACC_MAX_M_S2 * np.sqrt(rng.uniform(0, 1, n))
    aang = rng.uniform(-math.pi, math.pi, n)
    al = rng.uniform(-YAW_ACC_MAX_RAD_S2, YAW_ACC_MAX_RAD_S2, n)
    return (np.column_stack([speed * np.cos(ang), speed * np.sin(ang), w]),
            np.column_stack([amag * np.cos(aang), amag * np.sin(aang), al]))


def _q(x, frac: int) -> np.ndarray:
    return np.rint(np.asarray(x, dtype=float) * 2.0**frac).astype(np.int64)


# ---- kinematics --------------------------------------------------------------------------------

def kinematics_vectors(core, n: int = 200) -> str:
    out = [_line("MECVEC", FORMAT_VERSION, "kinematics")]
    for k, (name, params) in enumerate(vector_robots(core)):
        robot = fwp.params_to_robot(core, params, name)
        rng = np.random.default_rng(1000 + k)
        out.append(_robot_block(core, name, params))
        nu, _ = _body_states(rng, n)
        nq = _q(nu, 24)
        rates = kinematics.inverse_kinematics_body(robot, nq / 2.0**24)
        out.append(_line("IK", n))
        for qi, r in zip(nq, rates):
            out.append(_line(*qi, *map(float, r), TOLERANCES["rate_rad_s"]))
        meas = kinematics.inverse_kinematics_body(robot, nu) + rng.normal(0, 0.5, (n, 4))
        rq = _q(meas, 16)
        fk = kinematics.forward_kinematics(robot, rq / 2.0**16)
        res = (rq / 2.0**16) @ _null_in_core_sign(robot)
        out.append(_line("FK", n))
        for qi, v, r in zip(rq, fk.nu, res):
            out.append(_line(*qi, *map(float, v), TOLERANCES["vel"], float(r), TOLERANCES["rate_rad_s"]))
    out.append("END\n")
    return "".join(out)


# ---- allocation --------------------------------------------------------------------------------

def alloc_vectors(core, n: int = 200, n_sat: int = 120) -> str:
    out = [_line("MECVEC", FORMAT_VERSION, "alloc")]
    for k, (name, params) in enumerate(vector_robots(core)):
        robot = fwp.params_to_robot(core, params, name)
        rng = np.random.default_rng(2000 + k)
        out.append(_robot_block(core, name, params))
        limit = robot.supply_voltage_limit_v
        recs = []
        tries = 0
        while len(recs) < n and tries < 200 * n:
            tries += 1
            nu, acc = _body_states(rng, 1)
            # Small accelerations half of the time, so drives needing many volts per m/s^2
            # still give unsaturated cases.
            if rng.uniform() < 0.5:
                acc = acc * 10.0 ** rng.uniform(-6, -1)
                nu = nu * 10.0 ** rng.uniform(-2, 0)
            nq, aq = _q(nu[0], 24), _q(acc[0], 20)
            dnu, dacc = nq / 2.0**24, aq / 2.0**20
            w = dnu[2]
            nu_dot = np.array([dacc[0] + w * dnu[1], dacc[1] - w * dnu[0], dacc[2]])
            F = dynamics.generalized_force_body(robot, dnu, nu_dot)
            M = allocation.min_energy_torques(robot, F)
            U = allocation.min_energy_voltages(robot, dnu, F)
            if np.max(np.abs(U)) > limit:
                continue
            recs.append(_line(*nq, *aq, *map(float, U), TOLERANCES["volt_v"], *map(float, M),
                              TOLERANCES["torque_n_m"]))
        out.append(_line("FF", len(recs)))
        out.extend(recs)
        n_vec = _null_in_core_sign(robot)
        sat = []
        lsb = 2.0**-16
        while len(sat) < n_sat:
            lim_q = int(rng.integers(2**16 // 4, 24 * 2**16))
            uq = rng.integers(-40 * 2**16, 40 * 2**16, 4)
            U0 = uq / 2.0**16
            lim = lim_q / 2.0**16
            ref = saturate(U0, n_vec, lim)
            if not ref.null_used:
                continue
            alpha, peak = minmax_null_step(U0, n_vec)
            h = 1e-3
            f = lambda a: np.max(np.abs(U0 + a * n_vec))  # noqa: E731
            unique = min(f(alpha + h), f(alpha - h)) > peak + 0.05 * h
            clear = abs(peak - lim) > 8 * lsb and np.max(np.abs(U0)) - peak > 8 * lsb
            if not (unique and clear):
                continue
            flags = core.lib.MEC_ALLOC_SAT_NULL | (core.lib.MEC_ALLOC_SAT_SCALED if ref.scaled else 0)
            sat.append(_line(*uq, lim_q, flags, *map(float, ref.volt_v), TOLERANCES["volt_v"]))
        out.append(_line("SAT", len(sat)))
        out.extend(sat)
    out.append("END\n")
    return "".join(out)


# ---- trajectories ------------------------------------------------------------------------------

def _trajectory(rng, nseg: int, lib) -> tuple[list[int], list[tuple[int, list[int]]]]:
    r = rng.uniform(0, 990e6)
    th = rng.uniform(-math.pi, math.pi)
    x, y = int(r * math.cos(th)), int(r * math.sin(th))
    psi = int(rng.integers(-2_000_000_000, 2_000_000_000))

    def motion():
        sp = rng.uniform(0, SPEED_MAX_M_S)
        a = rng.uniform(-math.pi, math.pi)
        return [int(sp * math.cos(a) * 1e6), int(sp * math.sin(a) * 1e6),
                int(rng.integers(-10_000_000, 10_000_000)), int(rng.integers(-2_000_000, 2_000_000)),
                int(rng.integers(-2_000_000, 2_000_000)), int(rng.integers(-5_000_000, 5_000_000))]

    start = [x, y, psi] + motion()
    segs: list[tuple[int, list[int]]] = []
    prev = start
    while len(segs) < nseg:
        dur = int(rng.integers(500_000, 3_000_000))
        dist = rng.uniform(0, SPEED_MAX_M_S * dur * 0.8)
        a = rng.uniform(-math.pi, math.pi)
        nx = int(np.clip(x + dist * math.cos(a), -999e6, 999e6))
        ny = int(np.clip(y + dist * math.sin(a), -999e6, 999e6))
        npsi = int(np.clip(psi + rng.integers(-8 * dur, 8 * dur), -2_100_000_000, 2_100_000_000))
        end = [nx, ny, npsi] + motion()
        # Only segments well inside the coefficient limits: a golden vector must be loadable.
        if traj_coefficient_peak(prev, end, dur, lib) > 0.5:
            continue
        segs.append((dur, end))
        prev, x, y, psi = end, nx, ny, npsi
    return start, segs


def _states(p: list[int]) -> np.ndarray:
    return np.asarray(p, dtype=float).reshape(3, 3) * 1e-6


def traj_vectors(core=None, n_traj: int = 4, n_eval: int = 60) -> str:
    core = core or fwcore.load()
    rng = np.random.default_rng(3000)
    out = [_line("MECVEC", FORMAT_VERSION, "traj")]
    tol = (TOLERANCES["traj_pos_m"], TOLERANCES["traj_psi_rad"], TOLERANCES["traj_vel"],
           TOLERANCES["traj_acc"])
    for _ in range(n_traj):
        start, segs = _trajectory(rng, int(rng.integers(1, 5)), core.lib)
        out.append(_line("TRAJ", len(segs)))
        out.append(_line("START", *start))
        for dur, end in segs:
            out.append(_line("SEG", dur, *end))
        total = sum(d for d, _ in segs)
        times = sorted(int(t) for t in rng.integers(0, total + 500_000, n_eval))
        out.append(_line("EVAL", len(times)))
        for t in times:
            t0, prev, val = 0, start, None
            for dur, end in segs:
                if t < t0 + dur:
                    val = quintic_segment(_states(prev), _states(end), dur * 1e-6, (t - t0) * 1e-6)
                    break
                t0 += dur
                prev = end
            if val is None:
                val = _states(prev)
                val[1:] = 0.0
            out.append(_line(t, *map(float, val[0]), *map(float, val[1]), *map(float, val[2]), *tol))
    out.append("END\n")
    return "".join(out)


# ---- odometry ----------------------------------------------------------------------------------

def odometry_vectors(core, steps: int = 3000) -> str:
    out = [_line("MECVEC", FORMAT_VERSION, "odometry")]
    robots = dict(vector_robots(core))
    for k, (name, mode, bits) in enumerate([("kit-100mm", "MEC_ODOM_MIDPOINT", 32),
                                            ("general-1", "MEC_ODOM_EXACT", 16)]):
        params = dict(robots[name], encoder_bits=bits, odom_integration=getattr(core.lib, mode))
        robot = fwp.params_to_robot(core, params, name)
        dt = params["control_period_us"] * 1e-6
        cpr = params["encoder_cpr"]
        rng = np.random.default_rng(4000 + k)
        nu, pose0 = smooth_drive(rng, steps, dt)
        nu[:, :2] *= 3.0 / 2.9  # up to the envelope's speed
        cum = encoder_counts(robot, nu, dt, cpr)
        raw = (cum + ((1 << bits) - 777)) % (1 << bits)
        xq, yq = int(round(pose0[0] * 2**32)), int(round(pose0[1] * 2**32))
        hq = int(round((pose0[2] / (2 * math.pi)) % 1.0 * 2**64)) % 2**64
        pose_enc = (xq / 2**32, yq / 2**32, hq / 2**64 * 2 * math.pi)
        ref = reference_poses(robot, cum, cpr, pose_enc, "midpoint" if mode == "MEC_ODOM_MIDPOINT" else "exact")
        out.append(_robot_block(core, name, params))
        out.append(_line("ODOM", getattr(core.lib, mode), bits, steps))
        out.append(_line("POSE", xq, yq, hq))
        out.append(_line("COUNTS", *raw[0]))
        for c, p in zip(raw[1:], ref):
            out.append(_line(*c, *map(float, p), TOLERANCES["odom_pos_m"], TOLERANCES["odom_psi_rad"]))
    out.append("END\n")
    return "".join(out)


def write_all(out_dir: Path, core=None) -> list[Path]:
    """Write every vector file into ``out_dir``; returns their paths."""
    core = core or fwcore.load()
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {
        "kinematics.vec": kinematics_vectors(core),
        "alloc.vec": alloc_vectors(core),
        "traj.vec": traj_vectors(core),
        "odometry.vec": odometry_vectors(core),
    }
    paths = []
    for name, text in files.items():
        p = out_dir / name
        tmp = p.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(p)
        paths.append(p)
    return paths


def main(argv: Iterable[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mecanum.fw.vectors",
                                 description="Write the golden vectors of the double-precision model.")
    ap.add_argument("--out", type=Path, required=True, help="output directory (build/vectors)")
    args = ap.parse_args(list(argv) if argv is not None else None)
    try:
        paths = write_all(args.out)
    except (fwcore.CoreLibraryMissing, ValueError) as exc:
        print(f"mecanum.fw.vectors: {exc}", file=sys.stderr)
        return 1
    for p in paths:
        print(f"wrote {p} ({p.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
