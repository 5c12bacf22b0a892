"""The main job on the simulated robot (``make demo``).

1. A figure-eight for the robot profile is made with the trajectory tools (mecanum.traj):
   generated, started from and brought to rest, cut into the firmware's segments, checked
   against the robot's limits and slowed down by time scaling if it is infeasible.
2. The SITL program (the firmware built as a Linux process, ``make sitl-bin``) is started in
   lockstep on a free port as the robot of the profile (plant and firmware parameters from the
   same profile; the parameters the robot reports are checked against the profile's); the trajectory is uploaded, run and followed over MAVLink exactly
   as ``mecanum run`` does it with a robot, and the run directory is written (telemetry log,
   CSV tables, parameters, summary, plots); SITL is stopped.
3. The reference model's prediction of the same path (minimum-energy feedforward voltages fed
   open loop to the double-precision dynamics) goes into the summary beside the robot's figures,
   and its path into the path plot.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["DemoResult", "run_demo", "make_figure_eight", "model_prediction"]


@dataclass
class DemoResult:
    out_dir: Path
    summary: dict
    files: list[Path] = field(default_factory=list)

    def summary_lines(self) -> list[str]:
        from .cli_run import summary_lines

        s = self.summary
        m = s["model"]
        lines = [f"robot profile: {s['profile']}; SITL in lockstep, {s['sitl_wall_s']:.2f} s wall for the run",
                 f"trajectory: {s['trajectory']}, time scale {s['time_scale']:.4g}"]
        lines += summary_lines(s)
        lines += [f"reference model, same path open loop: sum U^2 dt {m['sum_u2_dt_v2s']:.4g} V^2 s, "
                  f"peak voltage {m['peak_voltage_v']:.2f} V, path error max {m['position_error_max_m']:.2g} m",
                  f"run directory: {self.out_dir}"]
        return lines + [f"  {p.relative_to(self.out_dir)}" for p in self.files]


def make_figure_eight(profile: str, period_s: float, width_m: float = 2.0, height_m: float = 1.0,
                      ramp_s: float = 1.0, psi_amplitude_rad: float = 0.3):
    """The demo's trajectory: (TrajectoryFile, FitResult). The heading swings sinusoidally
    about 0, so the path starts at the pose of a robot at rest at the origin."""
    from . import traj as T
    from .profiles import load_robot

    robot = load_robot(profile)
    src = T.ramped(T.figure_eight(width_m, height_m, period_s, heading="sinusoid",
                                  psi_amplitude_rad=psi_amplitude_rad), ramp_s)
    res = T.fit(T.cut(src), robot)
    return T.TrajectoryFile(res.segmented, profile, res.k), res


def model_prediction(profile: str, trajectory, rate_hz: float = 200.0) -> dict:
    """The reference model's open-loop run of the trajectory: path (N, 2) [m], sum U^2 dt, peak
    voltage, largest distance from the reference path."""
    from .model.simulate import initial_state, open_loop_voltages, simulate_dynamic
    from .profiles import load_robot

    robot = load_robot(profile)
    t = np.linspace(0.0, trajectory.duration_s, int(round(trajectory.duration_s * rate_hz)) + 1)
    sim = simulate_dynamic(robot, t, initial_state(trajectory), voltages=open_loop_voltages(robot, trajectory),
                           method="rk4")
    ref = trajectory(t)
    U = sim.voltages_v
    u2 = np.sum(U ** 2, axis=1)
    return {"path_m": sim.pose[:, :2],
            "sum_u2_dt_v2s": float(np.sum(0.5 * (u2[1:] + u2[:-1]) * np.diff(t))),
            "peak_voltage_v": float(np.max(np.abs(U))),
            "position_error_max_m": float(np.max(np.hypot(*(sim.pose[:, :2] - ref.pose[:, :2]).T))),
            "integrator": f"RK4, fixed step {1.0 / rate_hz:g} s"}


def run_demo(out_dir: Path, profile: str = "kit-100mm", duration_s: float = 20.0) -> DemoResult:
    """Makes, runs (on SITL) and logs one figure-eight of period duration_s; returns what was
    written. Raises ValueError (SitlError, RunError, TrajError) with one sentence on failure."""
    from . import traj as T
    from .run import execute_run, write_report
    from .sitl import SitlProcess, binary_path
    from .sitl.process import SitlError, profile_params

    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s}")
    out_dir = Path(out_dir)
    tf, fit = make_figure_eight(profile, float(duration_s))
    if not binary_path().is_file():
        raise SitlError(f"no SITL program at {binary_path()}: build it with 'make sitl-bin'")
    out_dir.mkdir(parents=True, exist_ok=True)
    traj_path = out_dir / "trajectory.json"
    T.write(traj_path, tf)
    expected = profile_params(profile)
    with SitlProcess(lockstep=True, profile=profile) as sitl:
        t0 = time.monotonic()
        res = execute_run(sitl.address, traj_path, out_dir, print_fn=lambda line: None)
        wall_s = time.monotonic() - t0
    reported = json.loads((out_dir / "params.json").read_text())
    wrong = {k: (reported.get(k), v) for k, v in expected.items() if reported.get(k) != float(v)}
    if wrong:
        raise SitlError(f"the simulated robot's parameters differ from profile {profile} "
                        f"(name: (robot, profile)): {wrong}")
    ref = tf.segmented.trajectory()
    model = model_prediction(profile, ref)
    plots = write_report(out_dir, ref, model_path=model.pop("path_m"))
    summary = dict(res.summary)
    summary.update(profile=profile, sitl_wall_s=wall_s, model=model,
                   feasibility=fit.before.sentence())
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    files = [out_dir / n for n in ("trajectory.json", "params.json", "run.tlog", "summary.json")]
    files += [out_dir / "csv"] + plots
    return DemoResult(out_dir=out_dir, summary=summary, files=files)
