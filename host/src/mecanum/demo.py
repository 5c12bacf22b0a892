"""The main job on the simulated robot.

Until the firmware runs in simulation, the demo is the reference model's own run: a
figure-eight is turned into minimum-energy motor voltages (inverse kinematics, inverse dynamics
and allocation), the voltages are fed open loop to the dynamic simulation, and the simulated
path is compared with the reference. Everything lands in one run directory: the data as CSV,
the plots as PNG, and a summary as JSON.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["DemoResult", "run_demo"]


@dataclass
class DemoResult:
    out_dir: Path
    summary: dict
    files: list[Path] = field(default_factory=list)

    def summary_lines(self) -> list[str]:
        s = self.summary
        return [
            f"robot profile: {s['profile']}",
            f"trajectory: {s['trajectory']} ({s['duration_s']:g} s, {s['samples']} samples)",
            f"tracking error: max {s['position_error_max_m']:.3g} m, "
            f"heading {s['heading_error_max_rad']:.3g} rad",
            f"peak voltage {s['peak_voltage_v']:.3g} V of {s['supply_limit_v']:.3g} V supply "
            f"({'within' if s['within_supply'] else 'EXCEEDS'} the limit)",
            f"energy objective sum U^2 dt: {s['sum_u2_dt_v2s']:.4g} V^2 s minimum-energy, "
            f"{s['naive_sum_u2_dt_v2s']:.4g} V^2 s with a null-space squeeze (same path)",
            f"run directory: {self.out_dir}",
        ] + [f"  {p.name}" for p in self.files]


def run_demo(out_dir: Path, profile: str = "kit-100mm", duration_s: float = 20.0,
             rate_hz: float = 200.0) -> DemoResult:
    """Simulate one figure-eight and write the run directory. Returns what was written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .model.allocation import feedforward
    from .model.kinematics import left_null_vector
    from .model.reference import figure_eight
    from .model.simulate import initial_state, open_loop_voltages, simulate_dynamic
    from .profiles import load_robot

    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s}")
    robot = load_robot(profile)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    traj = figure_eight(width_m=2.0, height_m=1.0, period_s=duration_s, heading="tangent")
    n = int(round(duration_s * rate_hz))
    t = np.linspace(0.0, duration_s, n + 1)
    voltages = open_loop_voltages(robot, traj)
    sim = simulate_dynamic(robot, t, initial_state(traj), voltages=voltages, method="rk4")

    ref = traj(t)
    ff = feedforward(robot, ref.pose[:, 2], ref.velocity, ref.acceleration)
    pos_err = np.hypot(*(sim.pose[:, :2] - ref.pose[:, :2]).T)
    psi_err = np.abs(np.angle(np.exp(1j * (sim.pose[:, 2] - ref.pose[:, 2]))))
    U = sim.voltages_v
    dt = np.diff(t)

    def trapz(y: np.ndarray) -> float:
        return float(np.sum(0.5 * (y[1:] + y[:-1]) * dt))

    # The motor law M = C_u U - C_v phi_dot carries no winding resistance, so the figure of
    # merit is the allocation's own objective, sum U^2 dt (the thesis's P ~ U^2).
    sum_u2 = trapz(np.sum(U ** 2, axis=1))
    n_vec = left_null_vector(robot)
    # The naive allocation adds a null-space squeeze (same motion, more current): 20 % of the
    # largest minimum-energy voltage.
    squeeze = 0.2 * np.max(np.abs(ff.voltages_v))
    naive = ff.voltages_v + squeeze * n_vec / np.max(np.abs(n_vec))
    naive_u2 = trapz(np.sum(naive ** 2, axis=1))
    limit = float(robot.supply_voltage_limit_v)

    summary = {
        "profile": profile,
        "trajectory": traj.name,
        "duration_s": duration_s,
        "samples": int(t.size),
        "integrator": f"RK4, fixed step {1.0 / rate_hz:g} s",
        "position_error_max_m": float(pos_err.max()),
        "position_error_rms_m": float(np.sqrt(np.mean(pos_err ** 2))),
        "heading_error_max_rad": float(psi_err.max()),
        "peak_voltage_v": float(np.max(np.abs(U))),
        "supply_limit_v": float(limit),
        "within_supply": bool(np.max(np.abs(U)) <= limit),
        "sum_u2_dt_v2s": sum_u2,
        "naive_sum_u2_dt_v2s": naive_u2,
    }
    files: list[Path] = []

    csv_path = out_dir / "run.csv"
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "x_ref_m", "y_ref_m", "psi_ref_rad", "x_m", "y_m", "psi_rad",
                    *[f"rate{i}_rad_s" for i in range(1, 5)], *[f"u{i}_v" for i in range(1, 5)]])
        for k in range(t.size):
            w.writerow([f"{t[k]:.6f}", *(f"{v:.9g}" for v in ref.pose[k]),
                        *(f"{v:.9g}" for v in sim.pose[k]),
                        *(f"{v:.9g}" for v in sim.phi_dot_rad_s[k]), *(f"{v:.9g}" for v in U[k])])
    files.append(csv_path)

    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    ax[0, 0].plot(ref.pose[:, 0], ref.pose[:, 1], "k--", lw=2, label="reference")
    ax[0, 0].plot(sim.pose[:, 0], sim.pose[:, 1], "C0", lw=1, label="simulated (open loop)")
    ax[0, 0].set(xlabel="x [m]", ylabel="y [m]", title="Path of the centre of mass", aspect="equal")
    ax[0, 0].legend(loc="upper right", fontsize=8)
    for i in range(4):
        ax[0, 1].plot(t, U[:, i], label=f"U{i + 1}")
    ax[0, 1].axhline(limit, color="r", lw=0.8, ls=":")
    ax[0, 1].axhline(-limit, color="r", lw=0.8, ls=":", label="supply limit")
    ax[0, 1].set(xlabel="t [s]", ylabel="voltage [V]", title="Minimum-energy motor voltages")
    ax[0, 1].legend(fontsize=8, ncol=3)
    for i in range(4):
        ax[1, 0].plot(t, sim.phi_dot_rad_s[:, i], label=f"wheel {i + 1}")
    ax[1, 0].set(xlabel="t [s]", ylabel="rate [rad/s]", title="Wheel rates")
    ax[1, 0].legend(fontsize=8, ncol=2)
    ax[1, 1].semilogy(t, np.maximum(pos_err, 1e-16), label="position [m]")
    ax[1, 1].semilogy(t, np.maximum(psi_err, 1e-16), label="heading [rad]")
    ax[1, 1].set(xlabel="t [s]", ylabel="error", title="Tracking error (integration only)")
    ax[1, 1].legend(fontsize=8)
    fig.suptitle(f"{traj.name} on {profile}")
    fig.tight_layout()
    png = out_dir / "demo.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    files.append(png)

    summary_path = out_dir / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    files.append(summary_path)
    return DemoResult(out_dir=out_dir, summary=summary, files=files)
