"""The STM32F405 image in QEMU, closed over its USART by the host-side plant, against SITL on
the same scenario: the same telemetry, message for message and bit for bit, and the plant's
per-tick record matching SITL's per-tick wheel telemetry.

Runs whatever --target says (it is the QEMU scenario of the default run); skipped only when
qemu-system-arm is missing.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from mecanum import traj as T
from mecanum.hil import TargetUnavailable
from mecanum.hil.measures import (electrical_energy_plant, electrical_energy_telemetry, plant_deviation, robot_facts,
                                  tracking_bound)
from mecanum.hil.scenario import enum, run_trajectory
from mecanum.hil.target import QemuTarget, SitlTarget
from mecanum.sitl import MavClient

MODE = enum("MEC_MODE")


def _run(target, recs):
    try:
        target.start()
    except TargetUnavailable as exc:
        pytest.skip(str(exc))
    try:
        c = MavClient(target.address)
        try:
            return run_trajectory(c, 3, recs)
        finally:
            c.close()
    finally:
        target.stop()


def test_qemu_run_is_bit_identical_to_sitl():
    # ~2 s: upload, start, run a figure-eight started and ended at rest (24 segments)
    seg = T.cut(T.ramped(T.figure_eight(0.4, 0.2, 1.6, heading="sinusoid", psi_amplitude_rad=0.2), 0.4),
                knot_spacing_s=0.1)
    recs = seg.record_dicts()
    sitl = _run(SitlTarget(), recs)
    qemu_target = QemuTarget()
    qemu = _run(qemu_target, recs)
    rec = qemu_target.record
    assert rec is not None, qemu_target.summary

    # 1. every telemetry message of the run, in order: wheel voltages (mV) and rates, counts,
    #    slip, progress, tracking error, at 1 kHz (one sample per tick)
    n_ticks = int(round(seg.duration_s * 1000))
    assert len(sitl.messages) > 9 * n_ticks
    first = next((i for i, (a, b) in enumerate(zip(sitl.messages, qemu.messages)) if a != b), None)
    assert first is None and len(sitl.messages) == len(qemu.messages), (
        f"first difference at message {first}: SITL {sitl.messages[first] if first is not None else None}, "
        f"QEMU {qemu.messages[first] if first is not None else None}")

    # 2. the plant's per-tick record: the counts it served at each running tick are SITL's
    #    counts of the same tick (the first running tick is the first after START)
    ws = sitl.wheels()
    running = np.nonzero(rec["mode"] == MODE["MEC_MODE_RUNNING"])[0]
    k0 = int(running[0])
    counts = np.stack([rec[f"count_{i}"] for i in (1, 2, 3, 4)], -1)
    n = len(ws["counts"])
    assert k0 + n <= len(counts)
    assert np.array_equal(counts[k0:k0 + n], ws["counts"]), "plant counts differ from SITL's per-tick counts"
    assert np.all(np.ptp(ws["counts"], axis=0) > 100)  # the wheels turned

    # 3. the duties the image drove each tick are the voltages both report (duty = U/supply,
    #    truncated; telemetry in whole mV)
    facts = robot_facts()
    duty = np.stack([rec[f"duty_{i}"] for i in (1, 2, 3, 4)], -1)[k0:k0 + n]
    volt_mv = duty * facts.supply_v * 1000 / 65536
    assert np.abs(volt_mv - ws["voltage_mv"]).max() <= 1.0 + facts.supply_v * 1000 / 65536
    assert np.abs(duty).max() > 1000

    # 4. ground truth, which only a host-side plant has: the plant's pose against the reference
    #    at the same simulated time (tick k0 reports trajectory time T: trajectory time j T is
    #    the plant's state after step k0 - 2 + j), within the tracking bound of the robot's
    #    own account (mecanum.hil.measures), here resolved in micrometres
    dev = plant_deviation(facts, rec, seg.records)
    pos_mm, psi_mrad = tracking_bound(facts, recs)
    assert dev[0] * 1e3 <= pos_mm and dev[1] * 1e3 <= pos_mm and dev[2] * 1e3 <= psi_mrad, dev

    # 5. energy: the telemetry's account against the plant's exact one
    rows = np.arange(k0, k0 + n)
    e_plant = electrical_energy_plant(facts, rec, rows)
    e_tlm = electrical_energy_telemetry(facts, ws["voltage_mv"], ws["rate_mrad_s"], 1e-3)
    tps = re.search(r"run_tps (\d+)", qemu_target.summary)
    print(f"QEMU vs SITL: {len(qemu.messages)} telemetry messages identical over {n} ticks; "
          f"plant pose vs reference x {dev[0] * 1e6:.0f} um, y {dev[1] * 1e6:.0f} um, heading "
          f"{dev[2] * 1e6:.0f} urad (bounds {pos_mm} mm, {psi_mrad} mrad); "
          f"energy plant {e_plant:.4f} J, telemetry {e_tlm:.4f} J; {qemu_target.summary}")
    assert abs(e_tlm - e_plant) <= 0.05 * abs(e_plant)
    assert tps is not None and int(tps.group(1)) > 0


def test_emergency_stop_on_the_qemu_image():
    """The emergency stop on the image itself, whatever --target says: besides what the robot
    reports, the board's outputs, from the plant's side (hil_support.emergency_stop)."""
    from hil_support import emergency_stop

    target = QemuTarget()
    try:
        target.start()
    except TargetUnavailable as exc:
        pytest.skip(str(exc))
    c = MavClient(target.address)
    try:
        emergency_stop(target, c, robot_facts())
    finally:
        c.close()
        target.stop()
