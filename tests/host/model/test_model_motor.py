"""DC motor constants from the datasheet values, in SI units, through a gearbox."""

import numpy as np
import pytest

from mecanum.model import MotorError, motor_constants, voltage_for_torque, wheel_torque
from mecanum.profiles import load_motor, load_robot


def test_motor_line_passes_through_the_datasheet_points():
    m = load_motor("maxon-dcmax16s")
    for N in (1.0, 19.0, 4.4):
        cu, cv = motor_constants(m, N)
        # at the nominal voltage: stall (no speed) and the nominal operating point
        assert wheel_torque(cu, cv, m.U_n_v, 0.0) == pytest.approx(N * m.M_stall_n_m, rel=1e-15)
        assert wheel_torque(cu, cv, m.U_n_v, m.omega_n_rad_s / N) == pytest.approx(N * m.M_n_n_m, rel=1e-12)
        # inverse law
        assert voltage_for_torque(cu, cv, N * m.M_n_n_m, m.omega_n_rad_s / N) == pytest.approx(m.U_n_v, rel=1e-12)
    # the same power at the shaft and at the wheel (efficiency 1)
    cu1, cv1 = motor_constants(m, 1.0)
    cu19, cv19 = motor_constants(m, 19.0)
    w = 300.0
    assert wheel_torque(cu19, cv19, 3.0, w / 19) * (w / 19) == pytest.approx(wheel_torque(cu1, cv1, 3.0, w) * w)


def test_section_2_5_constants_in_si_and_the_printed_ones():
    m = load_motor("maxon-dcmax16s")
    cu, cv = motor_constants(m, 1.0)
    assert cu == pytest.approx(m.M_stall_n_m / m.U_n_v)                         # N m / V
    assert cv == pytest.approx((m.M_stall_n_m - m.M_n_n_m) / m.omega_n_rad_s)   # N m s / rad
    # The thesis prints C_u = 1.75 N/V and C_v = 0.013 N s: the digits of the values in
    # mN m/V and mN m s/rad (factor 1000) with wrong units.
    assert cu * 1e3 == pytest.approx(1.75, rel=1e-12)
    assert cv * 1e3 == pytest.approx(0.013, rel=0.02)
    assert cu != pytest.approx(1.75) and cv != pytest.approx(0.013)


def test_robot_constants_include_the_gear_ratio():
    r = load_robot("kit-100mm")
    cu1, cv1 = motor_constants(r.motor, 1.0)
    assert r.cu_n_m_per_v == pytest.approx(r.gear_ratio * cu1)
    assert r.cv_n_m_s_per_rad == pytest.approx(r.gear_ratio ** 2 * cv1)
    # no-load wheel speed at the supply limit = motor no-load speed / N
    assert r.cu_n_m_per_v * r.supply_voltage_limit_v / r.cv_n_m_s_per_rad == pytest.approx(
        r.motor.no_load_speed_rad_s / r.gear_ratio)


def test_gear_ratio_refused():
    m = load_motor("maxon-dcmax16s")
    with pytest.raises(MotorError, match=r"motor parameter gear_ratio = -2.0 .* must be > 0"):
        motor_constants(m, -2.0)
    with pytest.raises(MotorError, match=r"gear_ratio = nan is not finite"):
        motor_constants(m, float("nan"))
    assert np.isfinite(motor_constants(m, 1.0)).all()
