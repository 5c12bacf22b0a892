"""Bounds and energies of the HIL scenarios, computed from the robot's parameters (never typed
in): the robot is the firmware's default robot, the one SITL's and the QEMU run's plant are
configured from (firmware/sim/plant_params.c), read here from the plant library.

Tracking bound. With the plant equal to the model the firmware's feedforward is built on (SITL,
QEMU), what remains between the reference and the odometry pose is the zero-order hold (the
voltage of tick k is computed for the reference at t_k and held until t_k+1: the pose lags by
at most one control period of reference motion, v_max T) and the encoder resolution (one count
on each wheel moves the least-squares pose by at most sum_i |K^+_ri| 2 pi / cpr). The robot
reports its error in whole mm and mrad, so the bound is the ceiling of the sum. It holds only
while no voltage saturates; the scenarios check that too.

Energy. The plant's motors are the torque law M = C_u U - C_v phi_dot of a DC motor behind a
lossless gearbox (docs/conventions.md). With k_t = k_e (SI) and the winding resistance R_a,
C_u = N k_t / R_a and C_v = N^2 k_t^2 / R_a, so the current is I = M / (N k_t) = (C_u / C_v) M
and the electrical power P = U I = (C_u / C_v) U M needs no constant the parameters lack. With
M = M* + alpha n and phi_dot orthogonal to n, sum_i U_i M_i = (sum M^2 + C_v phi_dot . M) / C_u
is least at alpha = 0: the minimum-energy allocation also minimises the electrical energy, and
any other allocation spends (T / C_v) sum_k |alpha_k n|^2 more. Regenerated energy counts
negative (a driver that cannot return it would make the naive allocation look worse still).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import HilError

__all__ = ["RobotFacts", "robot_facts", "tracking_bound", "electrical_energy_telemetry",
           "electrical_energy_plant", "model_energies", "stop_duration_s", "wheel_turns", "measured_turns"]


@dataclass(frozen=True)
class RobotFacts:
    robot: object              # mecanum.model.geometry.Robot (geometry and inertia)
    cu_n_m_per_v: float
    cv_n_m_s_per_rad: float
    supply_v: float
    counts_per_rev: float
    period_s: float
    counter_bits: int = 16     # width of the encoder counters the telemetry reports


def robot_facts() -> RobotFacts:
    """The firmware's default robot, from the plant library (mecanum.hil.plant)."""
    from mecanum.model.geometry import Robot

    from .plant import Plant

    p = Plant()
    c = p.config
    robot = Robot(a_m=list(c.a_m), b_m=list(c.b_m), delta_rad=list(c.delta_rad), R_m=c.R_m, m_G_kg=c.m_G_kg,
                  m_w_kg=c.m_w_kg, J_Gzz_kg_m2=c.J_Gzz_kg_m2, J_w22_kg_m2=c.J_w22_kg_m2,
                  J_w33_kg_m2=c.J_w33_kg_m2, name="firmware defaults")
    return RobotFacts(robot, float(c.cu_n_m_per_v), float(c.cv_n_m_s_per_rad), float(c.supply_v),
                      float(c.counts_per_rev * c.encoder_gear), p.period_us * 1e-6, int(c.counter_bits))


def _records(records) -> np.ndarray:
    from mecanum.link.records import RECORD_FIELDS

    if isinstance(records, np.ndarray):
        return records.astype(float)
    if not records or not isinstance(records[0], dict):
        raise HilError("records must be the upload records (list of dicts) or their (N+1, 10) array")
    return np.array([[r[k] for k in RECORD_FIELDS] for r in records], dtype=float)


def tracking_bound(facts: RobotFacts, records) -> tuple[int, int]:
    """(position bound mm per axis, heading bound mrad) of the module text for a trajectory
    given by its upload records: peak speed and yaw rate from the records' states (the quintic
    between two states does not overshoot them by more than the reconstruction tolerance)."""
    from mecanum.traj import hermite_trajectory

    rec = _records(records)
    tr = hermite_trajectory(rec)
    t = np.linspace(0.0, tr.duration_s, max(2, int(tr.duration_s / facts.period_s) + 1))
    v = tr(t).velocity
    v_max = float(np.hypot(v[:, 0], v[:, 1]).max())
    w_max = float(np.abs(v[:, 2]).max())
    per_count = np.abs(facts.robot.K_pinv).sum(axis=1) * 2.0 * math.pi / facts.counts_per_rev
    pos = v_max * facts.period_s + float(max(per_count[0], per_count[1]))
    psi = w_max * facts.period_s + float(per_count[2])
    return int(math.ceil(pos * 1e3)), int(math.ceil(psi * 1e3))


def electrical_energy_telemetry(facts: RobotFacts, voltage_mv: np.ndarray, rate_mrad_s: np.ndarray,
                                sample_s: float) -> float:
    """Electrical energy (J) from the robot's wheel telemetry: commanded voltages and measured
    wheel rates, one sample per sample_s."""
    u = np.asarray(voltage_mv, dtype=float) * 1e-3
    w = np.asarray(rate_mrad_s, dtype=float) * 1e-3
    if u.shape != w.shape or u.ndim != 2 or u.shape[1] != 4:
        raise HilError(f"voltage_mv and rate_mrad_s must be (N, 4) alike, got {u.shape} and {w.shape}")
    m = facts.cu_n_m_per_v * u - facts.cv_n_m_s_per_rad * w
    return float((facts.cu_n_m_per_v / facts.cv_n_m_s_per_rad * u * m).sum() * sample_s)


def electrical_energy_plant(facts: RobotFacts, record: dict, rows: np.ndarray) -> float:
    """Electrical energy (J) the plant's motors drew over the given rows of a QEMU record: the
    exact applied voltages and the motor torques at the start of each step."""
    u = np.stack([record[f"volt_{i}"][rows] for i in (1, 2, 3, 4)], -1)
    m = np.stack([record[f"torque_{i}"][rows] for i in (1, 2, 3, 4)], -1)
    return float((facts.cu_n_m_per_v / facts.cv_n_m_s_per_rad * u * m).sum() * facts.period_s)


def model_energies(facts: RobotFacts, records) -> dict[str, float]:
    """Electrical energy (J) of the host model along the uploaded trajectory, open loop, one
    sample per control period, for the minimum-energy allocation (M* = K (K^T K)^-1 F_b) and
    for a naive one: the three equations solved by wheels 1..3 with wheel 4 unpowered
    (M_4 = 0), a valid allocation of the same force that ignores the redundant wheel."""
    from mecanum.model.dynamics import inverse_dynamics
    from mecanum.traj import hermite_trajectory

    tr = hermite_trajectory(_records(records))
    t = np.arange(int(round(tr.duration_s / facts.period_s))) * facts.period_s
    s = tr(t)
    inv = inverse_dynamics(facts.robot, s.pose[:, 2], s.velocity, s.acceleration)
    K = facts.robot.K
    m_min = inv.torques_n_m
    m3 = np.linalg.solve(K[:3].T, inv.force_body.T).T
    m_naive = np.concatenate([m3, np.zeros((len(t), 1))], axis=1)
    cu, cv = facts.cu_n_m_per_v, facts.cv_n_m_s_per_rad

    def energy(m: np.ndarray) -> float:
        u = (m + cv * inv.phi_dot_rad_s) / cu
        return float((cu / cv * u * m).sum() * facts.period_s)

    return {"min_energy_j": energy(m_min), "naive_j": energy(m_naive),
            "peak_min_v": float(np.abs((m_min + cv * inv.phi_dot_rad_s) / cu).max()),
            "peak_naive_v": float(np.abs((m_naive + cv * inv.phi_dot_rad_s) / cu).max())}


def wheel_turns(facts: RobotFacts, records, pos_mm: int, psi_mrad: int) -> dict[str, np.ndarray]:
    """What each wheel turns along the uploaded trajectory by the host model's inverse
    kinematics, in encoder counts: ``net`` (signed, start to end) and ``travel`` (sum of |turn|),
    one sample per control period; and ``net_tol``, the net turn a robot that tracks within
    (pos_mm, psi_mrad) may differ by: |K_i| applied to that pose error (one wheel's rate is
    K_i . body velocity, so its angle follows the pose through the same row) plus one count of
    quantisation at each end."""
    from mecanum.model.dynamics import inverse_dynamics
    from mecanum.traj import hermite_trajectory

    tr = hermite_trajectory(_records(records))
    t = np.arange(int(round(tr.duration_s / facts.period_s))) * facts.period_s
    s = tr(t)
    inv = inverse_dynamics(facts.robot, s.pose[:, 2], s.velocity, s.acceleration)
    per_rad = facts.counts_per_rev / (2.0 * math.pi)
    K = np.abs(np.asarray(facts.robot.K, dtype=float))
    tol = (K[:, 0] + K[:, 1]) * pos_mm * 1e-3 + K[:, 2] * psi_mrad * 1e-3
    return {"net": inv.phi_dot_rad_s.sum(axis=0) * facts.period_s * per_rad,
            "travel": np.abs(inv.phi_dot_rad_s).sum(axis=0) * facts.period_s * per_rad,
            "net_tol": tol * per_rad + 2.0}


def measured_turns(facts: RobotFacts, counts: np.ndarray) -> dict[str, np.ndarray]:
    """``net`` and ``travel`` (counts per wheel) of successive counter samples (N, 4), the
    counters' wrap undone (a sample step is taken as the shortest way round the counter)."""
    c = np.asarray(counts, dtype=np.int64)
    if c.ndim != 2 or c.shape[1] != 4 or len(c) < 2:
        raise HilError(f"counts must be (N >= 2, 4) counter samples, got shape {c.shape}")
    span = 1 << facts.counter_bits
    d = (np.diff(c, axis=0) + span // 2) % span - span // 2
    return {"net": d.sum(axis=0), "travel": np.abs(d).sum(axis=0)}


def stop_duration_s(speed_m_s: float, rate_rad_s: float, dec_mm_s2: int, dec_mrad_s2: int,
                    min_s: float = 0.0) -> float:
    """Duration of the application's controlled stop (firmware/app/mec_app.c, plan_stop): the
    quintic whose peak deceleration is 15/8 of the mean, 15/8 |v| / decel, the larger of the
    linear and the angular need."""
    for name, v in (("dec_mm_s2", dec_mm_s2), ("dec_mrad_s2", dec_mrad_s2)):
        if not v > 0:
            raise HilError(f"{name} must be > 0, got {v!r}")
    return max(15 / 8 * abs(speed_m_s) / (dec_mm_s2 * 1e-3), 15 / 8 * abs(rate_rad_s) / (dec_mrad_s2 * 1e-3), min_s)


def plant_deviation(facts: RobotFacts, record: dict, records) -> np.ndarray:
    """Largest |reference - plant pose| (x m, y m, psi rad) over a run, from a QEMU target's
    per-tick record: the truth the robot's own tracking error estimates. Time alignment: the
    first RUNNING tick k0 reports trajectory time T, so trajectory time j T is the plant's state
    after step k0 - 2 + j (its pose at the start of tick k0 - 1 + j)."""
    from mecanum.traj import hermite_trajectory

    running = np.nonzero(record["mode"] == 2)[0]  # MEC_MODE_RUNNING
    if len(running) == 0:
        raise HilError("the record has no running tick")
    k0 = int(running[0])
    ref = hermite_trajectory(_records(records))
    n = int(round(ref.duration_s / facts.period_s))
    j = np.arange(2, n)
    rows = k0 - 2 + j
    if rows[-1] >= len(record["tick"]):
        raise HilError("the record ends before the trajectory")
    want = ref(j * facts.period_s).pose
    true = np.stack([record["x_m"][rows], record["y_m"][rows], record["psi_rad"][rows]], -1)
    return np.abs(want - true).max(axis=0)
