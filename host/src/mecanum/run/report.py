"""Plots of a run directory, drawn from its CSV tables (so a run cut short still plots).

``write_report(run_dir, reference)`` writes plots/path.png (measured odometry path against the
reference), plots/wheel_rates.png, plots/voltages.png and plots/tracking_error.png, and returns
their paths; a table that is missing (its telemetry was off) gives no plot.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["read_table", "write_report"]


def read_table(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a run CSV by header (units included, e.g. "x_mm [mm]"); empty cells are NaN."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"table {path} is empty (no header)")
    head, body = rows[0], rows[1:]
    out = {}
    for j, h in enumerate(head):
        col = []
        for r in body:
            v = r[j] if j < len(r) else ""
            try:
                col.append(float(v) if v != "" else np.nan)
            except ValueError:
                col.append(np.nan)
        out[h] = np.array(col, dtype=float)
    return out


def _table(run_dir: Path, name: str) -> dict[str, np.ndarray] | None:
    p = run_dir / "csv" / f"{name}.csv"
    if not p.exists():
        return None
    t = read_table(p)
    keep = ~np.isnan(t["traj_time_s"])
    return {k: v[keep] for k, v in t.items()} if keep.any() else None


def write_report(run_dir: str | Path, reference: Any = None, model_path: np.ndarray | None = None) -> list[Path]:
    """Draws the plots; reference is a mecanum.model.reference.Trajectory (or None), model_path an
    optional (N, 2) predicted path of the reference model [m]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    (run_dir / "plots").mkdir(exist_ok=True)
    written: list[Path] = []

    def save(fig, name: str) -> None:
        fig.tight_layout()
        p = run_dir / "plots" / name
        fig.savefig(p, dpi=90)
        plt.close(fig)
        written.append(p)

    pose = _table(run_dir, "MEC_POSE")
    if pose is not None or reference is not None:
        fig, ax = plt.subplots(figsize=(6, 5))
        if reference is not None:
            r = reference(np.linspace(0.0, reference.duration_s, 800))
            ax.plot(r.pose[:, 0], r.pose[:, 1], "k--", lw=1.5, label="reference")
        if model_path is not None:
            ax.plot(model_path[:, 0], model_path[:, 1], "C2:", lw=1, label="reference model")
        if pose is not None:
            ax.plot(pose["x_mm [mm]"] / 1000, pose["y_mm [mm]"] / 1000, "C0", lw=1, label="robot (odometry)")
        ax.set(xlabel="x [m]", ylabel="y [m]", title="Path of the body centre", aspect="equal")
        ax.legend(fontsize=8)
        save(fig, "path.png")
    wheel = _table(run_dir, "MEC_WHEEL_STATE")
    if wheel is not None:
        for col, fname, label, scale in (("rate_mrad_s [mrad/s]", "wheel_rates.png", "wheel rate [rad/s]", 1e-3),
                                         ("voltage_mv [mV]", "voltages.png", "motor voltage [V]", 1e-3)):
            fig, ax = plt.subplots(figsize=(7, 4))
            for w in (1, 2, 3, 4):
                sel = wheel["wheel"] == w
                ax.plot(wheel["traj_time_s"][sel], wheel[col][sel] * scale, lw=1, label=f"wheel {w}")
            ax.set(xlabel="trajectory time [s]", ylabel=label)
            ax.legend(fontsize=8, ncol=4)
            save(fig, fname)
    err = _table(run_dir, "MEC_TRACKING_ERROR")
    if err is not None:
        fig, ax = plt.subplots(figsize=(7, 4))
        t = err["traj_time_s"]
        ax.plot(t, np.hypot(err["ex_mm [mm]"], err["ey_mm [mm]"]), lw=1, label="position [mm]")
        ax.plot(t, np.abs(err["epsi_mrad [mrad]"]), lw=1, label="|heading| [mrad]")
        ax.set(xlabel="trajectory time [s]", ylabel="error", title="Tracking error (reference - odometry)")
        ax.legend(fontsize=8)
        save(fig, "tracking_error.png")
    return written
