"""The period's two calls (mec_control.h): mec_control_tick, then mec_control_odometry on the same
counts; mec_control_cycle makes both.

Random sequences of the three calls, in any order, against a model of the contract:

- an odometry step with no tick since the last one returns MEC_ERR_STATE and changes nothing;
- a tick whose last period had no odometry step returns MEC_ERR_STATE, commands zero and flags
  MEC_CTL_FLAG_ODOM_FAULT, with the integrators held;
- otherwise every call returns MEC_OK, and the pose is, bit for bit, that of a bare odometry
  (mec_odom_update) given the counts of every odometry step that ran: no count delta is lost
  however the calls are misordered.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fwcross import CORE, FFI, LIB, profile_params
from mecanum.fw import params as fwp

PROPS = settings(max_examples=60, deadline=None, derandomize=True, database=None)
OPS = ("tick", "odometry", "cycle")


def _running_controller(params: dict, counts: list[int]):
    """A controller on a straight 1 m, 2 s segment from rest (the voltages are not zero)."""
    ps = fwp.params_struct(CORE, params)
    ctl = FFI.new("mec_ctl_t *")
    pose = FFI.new("mec_pose_t *")
    c = FFI.new("uint32_t[4]", counts)
    assert LIB.mec_control_init(ctl, ps, pose, c) == LIB.MEC_OK
    start = FFI.new("mec_traj_point_t *")
    segs = FFI.new("mec_traj_segment_t[1]")
    segs[0].duration_us = 2_000_000
    segs[0].end.x_um = 1_000_000
    bad = FFI.new("uint32_t *")
    assert LIB.mec_control_start(ctl, start, segs, 1, bad) == LIB.MEC_OK
    odom = FFI.new("mec_odom_t *")
    assert LIB.mec_odom_configure(odom, ps, FFI.addressof(ctl.geom)) == LIB.MEC_OK
    assert LIB.mec_odom_reset(odom, pose, c) == LIB.MEC_OK
    return ctl, odom, (start, segs)  # the segment buffer must outlive the run


def _pose(o) -> tuple[int, int, int]:
    return (o.pose.x_q32_m, o.pose.y_q32_m, o.pose.heading)


@pytest.mark.parametrize("bits", [16, 32])
@PROPS
@given(steps=st.lists(st.tuples(st.sampled_from(OPS), st.lists(st.integers(-40, 40), min_size=4, max_size=4)),
                      min_size=1, max_size=40))
def test_any_order_of_the_two_calls_keeps_the_contract(bits: int, steps) -> None:
    params = profile_params("kit-100mm", encoder_bits=bits)
    mask = (1 << bits) - 1
    counts = [123, 40_000 & mask, 7, 65_000 & mask]
    ctl, ref, _keep = _running_controller(params, counts)
    inp = FFI.new("mec_ctl_input_t *")
    out = FFI.new("mec_ctl_output_t *")
    pending = False  # a tick has run since the last odometry step
    ref_counts = FFI.new("uint32_t[4]")
    for op, deltas in steps:
        counts = [(c + d) & mask for c, d in zip(counts, deltas)]
        inp.enc_counts[0:4] = counts
        if op in ("tick", "cycle"):
            integ = list(ctl.integ_q24)
            st_ = LIB.mec_control_tick(ctl, inp, out)
            if pending:
                assert st_ == LIB.MEC_ERR_STATE
                assert out.status == LIB.MEC_ERR_STATE
                assert out.flags & LIB.MEC_CTL_FLAG_ODOM_FAULT
                assert list(out.volt_q16) == [0, 0, 0, 0]
                assert list(ctl.integ_q24) == integ
            else:
                assert st_ == LIB.MEC_OK, fwp.error_name(CORE, st_)
                assert not out.flags & LIB.MEC_CTL_FLAG_ODOM_FAULT
            pending = True
            if op == "tick":
                continue
        before = bytes(FFI.buffer(ctl))
        ost = LIB.mec_control_odometry(ctl, inp, out)
        if not pending:
            assert ost == LIB.MEC_ERR_STATE
            assert bytes(FFI.buffer(ctl)) == before
            continue
        assert ost == LIB.MEC_OK, fwp.error_name(CORE, ost)
        ref_counts[0:4] = counts
        assert LIB.mec_odom_update(ref, ref_counts) == LIB.MEC_OK
        pending = False
        assert _pose(ctl.odom) == _pose(ref)
        assert list(ctl.odom.last_counts) == list(ref.last_counts)
    assert ctl.odom_faults == 0


def test_cycle_is_tick_then_odometry() -> None:
    """mec_control_cycle against the two calls on a copy of the same controller: the same
    outputs and state, bit for bit, period after period (and the tick's voltages are final)."""
    params = profile_params("kit-100mm")
    a, _, keep_a = _running_controller(params, [0, 0, 0, 0])
    b = FFI.new("mec_ctl_t *")
    FFI.memmove(b, a, FFI.sizeof("mec_ctl_t"))
    inp = FFI.new("mec_ctl_input_t *")
    oa, ob = FFI.new("mec_ctl_output_t *"), FFI.new("mec_ctl_output_t *")
    counts = [0, 0, 0, 0]
    moving = 0
    for k in range(600):
        counts = [(c + ((k * 7 + 3 * i) % 23)) & 0xFFFF for i, c in enumerate(counts)]
        inp.enc_counts[0:4] = counts
        assert LIB.mec_control_cycle(a, inp, oa) == LIB.MEC_OK
        assert LIB.mec_control_tick(b, inp, ob) == LIB.MEC_OK
        volts = list(ob.volt_q16)
        assert LIB.mec_control_odometry(b, inp, ob) == LIB.MEC_OK
        assert list(ob.volt_q16) == volts
        assert bytes(FFI.buffer(oa)) == bytes(FFI.buffer(ob))
        assert bytes(FFI.buffer(a)) == bytes(FFI.buffer(b))
        moving += any(volts)
    assert moving > 500
