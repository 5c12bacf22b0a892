"""The segments cut here, loaded and evaluated by the firmware core (host build, cffi): the
core accepts every one and runs the same quintic Hermite the host reconstructs."""

import numpy as np
import pytest

from mecanum.fw import core as fwcore
from mecanum.fw.q import bangle_to_rad
from mecanum.traj import cut, figure_eight, lemniscate, ramped, rotation, strafing_polygon

CORE = fwcore.load()
FFI, LIB = CORE.ffi, CORE.lib
FIELDS = ("x_um", "y_um", "psi_urad", "vx_um_s", "vy_um_s", "omega_urad_s",
          "ax_um_s2", "ay_um_s2", "alpha_urad_s2")


def _load(records):
    start = FFI.new("mec_traj_point_t *")
    for f, v in zip(FIELDS, records[0, 1:]):
        setattr(start, f, int(v))
    segs = FFI.new("mec_traj_segment_t[]", len(records) - 1)
    for i, r in enumerate(records[1:]):
        segs[i].duration_us = int(r[0])
        for f, v in zip(FIELDS, r[1:]):
            setattr(segs[i].end, f, int(v))
    traj = FFI.new("mec_traj_t *")
    bad = FFI.new("uint32_t *")
    status = LIB.mec_traj_load(traj, start, segs, len(records) - 1, bad)
    return status, traj, segs, bad[0]


@pytest.mark.parametrize("src", [
    ramped(figure_eight(2.0, 1.0, 12.0), 2.0),
    lemniscate(1.0, 15.0),
    strafing_polygon(4, 1.0, 3.0, psi_rad=0.5),
    rotation(9.0, 4.0),
], ids=["eight", "lemniscate", "polygon", "rotation"])
def test_core_runs_the_host_reconstruction(src):
    seg = cut(src)
    status, traj, _segs, bad = _load(seg.records)
    assert status == LIB.MEC_OK, (status, bad)
    host = seg.trajectory()
    t_us = np.linspace(0, round(seg.duration_s * 1e6), 301).astype(np.int64)
    ref = FFI.new("mec_traj_ref_t *")
    got = []
    for t in t_us:
        LIB.mec_traj_seek(traj, int(t))
        LIB.mec_traj_eval(traj, ref)
        got.append([ref.x_q32_m / 2 ** 32, ref.y_q32_m / 2 ** 32, bangle_to_rad(ref.psi),
                    ref.vx_q24_m_s / 2 ** 24, ref.vy_q24_m_s / 2 ** 24, ref.omega_q24_rad_s / 2 ** 24,
                    ref.ax_q20_m_s2 / 2 ** 20, ref.ay_q20_m_s2 / 2 ** 20,
                    ref.alpha_q20_rad_s2 / 2 ** 20])
    got = np.array(got)
    s = host(t_us / 1e6)
    # heading: the core gives a binary angle (wrapped); compare on the circle
    dpsi = (got[:, 2] - s.pose[:, 2] + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(got[:, :2] - s.pose[:, :2]).max() < 1e-5
    assert np.abs(dpsi).max() < 1e-6
    assert np.abs(got[:, 3:6] - s.velocity).max() < 2e-6
    assert np.abs(got[:, 6:9] - s.acceleration).max() < 2e-4
