"""A picture of a trajectory: path with heading arrows, wheel rates and voltages against the
robot's limits (and the trailer hitch angle when a trailer was checked). PNG via matplotlib's
Agg backend (no display needed)."""

from __future__ import annotations

import os

import numpy as np

from .feasibility import FeasibilityReport

__all__ = ["preview_png"]


def preview_png(report: FeasibilityReport, path: str | os.PathLike, title: str = "",
                arrows: int = 24) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = report.series
    t, pose = s["t_s"], s["pose"]
    trailer = "hitch_angle_rad" in s
    fig, axes = plt.subplots(1, 4 if trailer else 3, figsize=(18 if trailer else 15, 4.8))
    ax = axes[0]
    ax.plot(pose[:, 0], pose[:, 1], lw=1.2, label="path of G")
    idx = np.linspace(0, len(t) - 1, arrows).astype(int)
    span = max(np.ptp(pose[:, 0]), np.ptp(pose[:, 1]), 1e-3)
    ax.quiver(pose[idx, 0], pose[idx, 1], np.cos(pose[idx, 2]), np.sin(pose[idx, 2]),
              angles="xy", scale_units="xy", scale=12 / span, width=0.004, color="C3",
              label="heading")
    ax.plot(pose[0, 0], pose[0, 1], "go", label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    ax.set_title("path")
    for ax, key, lim_key, unit in ((axes[1], "wheel_rate_rad_s", "limit_wheel_rate", "rad/s"),
                                   (axes[2], "voltage_v", "limit_voltage", "V")):
        for i in range(4):
            ax.plot(t, s[key][:, i], lw=1, label=f"wheel {i + 1}")
        lim = float(s[lim_key])
        if np.isfinite(lim):
            for sign in (1, -1):
                ax.axhline(sign * lim, color="k", ls="--", lw=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{key.split('_')[0]} [{unit}]")
        ax.set_title(("wheel rates" if "rate" in key else "minimum-energy voltages")
                     + f" (limit {lim:.3g} {unit})")
        ax.legend(fontsize=8)
    if trailer:
        ax = axes[3]
        ax.plot(t, np.degrees(s["hitch_angle_rad"]))
        lim = np.degrees(float(s["limit_hitch_angle"]))
        for sign in (1, -1):
            ax.axhline(sign * lim, color="k", ls="--", lw=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("hitch angle [deg]")
        ax.set_title("trailer hitch angle")
    fig.suptitle((title + "\n" if title else "") + report.sentence(), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
