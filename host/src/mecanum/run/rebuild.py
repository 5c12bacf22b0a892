"""Reports of run directories after the fact: ``rebuild_report`` (``mecanum report``) and
``compare_runs`` (``mecanum compare``).

``rebuild_report(run_dir)`` replays the telemetry log (``run.tlog``: every frame the robot sent,
in order) through the same statistics as the live run (mecanum.run.stats), so the summary it
writes is what the run would have written, also for a run that was killed before its summary
was final; it keeps the run's own facts of the old summary (address, trajectory, outcome,
firmware, the demo's model figures) and redraws the plots from the CSV tables.

``compare_runs(a, b, out_png)`` puts two summaries side by side with their differences and
draws one figure with both paths (and the reference of each) and both tracking errors.
Failures raise ReportError (a ValueError) naming the directory or file.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

__all__ = ["ReportError", "read_log", "rebuild_summary", "rebuild_report", "load_summary",
           "compare_runs", "Comparison", "COMPARED"]

HOST_SYSTEM_ID = 255  # mecanum.sitl.MavClient's source system: frames from it are the host's


class ReportError(ValueError):
    """A run directory cannot be reported; the message names what is missing or bad."""


def _run_dir(run_dir: str | Path) -> Path:
    d = Path(run_dir)
    if not d.is_dir():
        raise ReportError(f"run directory {d} not found")
    if not (d / "run.tlog").is_file():
        raise ReportError(f"{d} is not a run directory: it has no run.tlog (docs/runs.md)")
    return d


def iter_tlog(tlog: str | Path) -> Iterator[Any]:
    """Every message of a telemetry log, in order, as pymavlink decodes it with the mecanum
    dialect (undecodable bytes come as BAD_DATA messages); the file is closed at the end."""
    from pymavlink import mavutil

    from ..link.mavlink import dialect

    c = mavutil.mavlink_connection(str(tlog))
    c.mav = dialect().MAVLink(c)
    c.mav.robust_parsing = True
    c.first_byte = False  # keep the dialect's parser (see mecanum.sitl.client)
    try:
        while True:
            m = c.recv_match()
            if m is None:
                return
            yield m
    finally:
        c.close()


def read_log(tlog: str | Path) -> list[tuple[float, str, dict, int]]:
    """(host time [s since the epoch], message name, fields, source system) of every frame of a
    telemetry log, in order, decoded with the mecanum dialect. ReportError on undecodable bytes."""
    out = []
    bad = 0
    for m in iter_tlog(tlog):
        if m.get_type() == "BAD_DATA":
            bad += 1
            continue
        d = m.to_dict()
        d.pop("mavpackettype", None)
        out.append((float(m._timestamp), m.get_type(), d, int(m.get_srcSystem())))
    if bad and not out:
        raise ReportError(f"{tlog} holds no MAVLink frames the mecanum dialect decodes")
    return out


def rebuild_summary(run_dir: str | Path) -> dict[str, Any]:
    """The summary of a run directory recomputed from its telemetry log (not written)."""
    from .stats import RunStats

    d = _run_dir(run_dir)
    log = read_log(d / "run.tlog")
    stats = RunStats()
    frames = 0
    for _, name, fields, src in log:
        frames += 1
        if src != HOST_SYSTEM_ID:
            stats.add(name, fields)
    old: dict[str, Any] = {}
    if (d / "summary.json").is_file():
        try:
            old = json.loads((d / "summary.json").read_text())
        except json.JSONDecodeError:
            old = {}  # a summary cut mid-write is rebuilt from the log alone
    s = {k: v for k, v in old.items() if k not in stats.summary()}
    if "trajectory" not in s and (d / "trajectory.json").is_file():
        try:
            tj = json.loads((d / "trajectory.json").read_text())
            s.update(trajectory=tj.get("name"), trajectory_duration_s=tj.get("duration_s"))
        except (json.JSONDecodeError, AttributeError):
            pass
    s.setdefault("outcome", "unknown")
    s.update(stats.summary())
    s["frames_logged"] = frames
    s["complete"] = bool(old.get("complete", False))
    s["rebuilt_from_log"] = True
    return s


def rebuild_report(run_dir: str | Path) -> tuple[dict[str, Any], list[Path]]:
    """Rewrites summary.json from the log and redraws the plots. Returns (summary, plots)."""
    from .. import traj as T
    from .report import write_report

    d = _run_dir(run_dir)
    s = rebuild_summary(d)
    ref = None
    model_path = None
    if (d / "trajectory.json").is_file():
        try:
            ref = T.read(d / "trajectory.json").segmented.trajectory()
        except ValueError as exc:
            raise ReportError(f"{d / 'trajectory.json'} does not read as a trajectory file: {exc}") from None
        if isinstance(s.get("model"), dict) and s.get("profile"):
            from ..demo import model_prediction

            model_path = model_prediction(s["profile"], ref)["path_m"]
    tmp = d / "summary.json.tmp"
    tmp.write_text(json.dumps(s, indent=1) + "\n")
    tmp.replace(d / "summary.json")
    plots = write_report(d, ref, model_path=model_path)
    return s, plots


def load_summary(run_dir: str | Path) -> dict[str, Any]:
    """summary.json of a run directory, or the one rebuilt from its log when it has none."""
    d = _run_dir(run_dir)
    p = d / "summary.json"
    if p.is_file():
        try:
            return json.loads(p.read_text())
        except json.JSONDecodeError:
            pass
    return rebuild_summary(d)


#: Summary figures compared, with their display unit and scale from the summary's SI unit.
COMPARED: tuple[tuple[str, str, str, float], ...] = (
    ("duration_s", "duration", "s", 1.0),
    ("tracking_error_rms_m", "tracking error RMS", "mm", 1e3),
    ("tracking_error_max_m", "tracking error max", "mm", 1e3),
    ("heading_error_max_rad", "heading error max", "mrad", 1e3),
    ("sum_u2_dt_v2s", "energy proxy sum U^2 dt", "V^2 s", 1.0),
    ("peak_voltage_v", "peak voltage", "V", 1.0),
    ("saturation_events", "saturation events", "", 1.0),
    ("slip_events", "slip events", "", 1.0),
    ("tracking_samples", "tracking samples", "", 1.0),
)


@dataclass
class Comparison:
    """Rows (label, unit, a, b, b - a) of two summaries; a value is None when a run lacks it."""

    a: Path
    b: Path
    rows: list[tuple[str, str, float | None, float | None, float | None]]
    text_rows: list[tuple[str, str, str]]
    plot: Path | None

    def lines(self) -> list[str]:
        w = max([len(r[0]) + len(r[1]) + 3 for r in self.rows] + [len(r[0]) for r in self.text_rows] + [10])

        def num(v):
            return "n/a" if v is None else f"{v:.6g}"

        out = [f"A = {self.a}", f"B = {self.b}", f"{'':<{w}}  {'A':>12}  {'B':>12}  {'B - A':>12}"]
        for label, unit, va, vb, dv in self.rows:
            name = f"{label} [{unit}]" if unit else label
            out.append(f"{name:<{w}}  {num(va):>12}  {num(vb):>12}  {num(dv):>12}")
        for label, ta, tb in self.text_rows:
            verdict = "same" if ta == tb else "differs"
            if max(len(ta), len(tb)) > 12:  # a long text gets lines of its own
                out.append(f"{label:<{w}}  {verdict:>40}")
                out.append(f"  A: {ta}")
                if ta != tb:
                    out.append(f"  B: {tb}")
            else:
                out.append(f"{label:<{w}}  {ta:>12}  {tb:>12}  {verdict:>12}")
        return out


def _num(s: dict, key: str, scale: float) -> float | None:
    v = s.get(key)
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v) * scale


def compare_runs(a: str | Path, b: str | Path, out_png: str | Path | None = None) -> Comparison:
    """Compares run directories a and b; with out_png, draws their paths and tracking errors."""
    da, db = _run_dir(a), _run_dir(b)
    sa, sb = load_summary(da), load_summary(db)
    rows = []
    for key, label, unit, scale in COMPARED:
        va, vb = _num(sa, key, scale), _num(sb, key, scale)
        rows.append((label, unit, va, vb, None if va is None or vb is None else vb - va))
    text_rows = []
    for key in ("trajectory", "outcome", "firmware_version"):
        text_rows.append((key.replace("_", " "), str(sa.get(key, "n/a")), str(sb.get(key, "n/a"))))
    fa = ", ".join(sa.get("faults_latched") or []) or "none"
    fb = ", ".join(sb.get("faults_latched") or []) or "none"
    text_rows.append(("faults latched", fa, fb))
    plot = None
    if out_png is not None:
        plot = _overlay(da, db, Path(out_png))
    return Comparison(da, db, rows, text_rows, plot)


def _overlay(da: Path, db: Path, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import traj as T
    from .report import read_table

    def table(d: Path, name: str):
        p = d / "csv" / f"{name}.csv"
        if not p.is_file():
            return None
        t = read_table(p)
        keep = ~np.isnan(t["traj_time_s"])
        return {k: v[keep] for k, v in t.items()} if keep.any() else None

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    for d, tag, color in ((da, "A", "C0"), (db, "B", "C3")):
        if (d / "trajectory.json").is_file():
            try:
                ref = T.read(d / "trajectory.json").segmented.trajectory()
                r = ref(np.linspace(0.0, ref.duration_s, 800))
                ax1.plot(r.pose[:, 0], r.pose[:, 1], "--", color=color, lw=1, alpha=0.6,
                         label=f"{tag} reference")
            except ValueError:
                pass
        pose = table(d, "MEC_POSE")
        if pose is not None:
            ax1.plot(pose["x_mm [mm]"] / 1000, pose["y_mm [mm]"] / 1000, color=color, lw=1.2,
                     label=f"{tag}: {d.name} (odometry)")
        err = table(d, "MEC_TRACKING_ERROR")
        if err is not None:
            ax2.plot(err["traj_time_s"], np.hypot(err["ex_mm [mm]"], err["ey_mm [mm]"]), color=color,
                     lw=1, label=f"{tag}: {d.name}")
    ax1.set(xlabel="x [m]", ylabel="y [m]", title="Path of the body centre", aspect="equal")
    ax1.legend(fontsize=8)
    ax2.set(xlabel="trajectory time [s]", ylabel="position error [mm]",
            title="Tracking error (reference - odometry)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=90)
    except OSError as exc:
        raise ReportError(f"cannot write {out}: {exc.strerror}") from None
    finally:
        plt.close(fig)
    return out
