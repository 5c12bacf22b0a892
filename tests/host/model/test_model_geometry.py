"""Robot construction and every refusal of the model, each with its message."""

import math

import numpy as np
import pytest

from mecanum.model import GeometryError, InputError, Motor, MotorError, Robot
from mecanum.model.kinematics import forward_kinematics_exact

D45 = np.radians([45.0, -45.0, -45.0, 45.0])


def thesis_robot(**kw):
    args = dict(l1_m=0.1, l2_m=0.1, d1_m=0.05, d2_m=0.05, delta_rad=D45, R_m=0.01)
    args.update(kw)
    return Robot.from_dimensions(**args)


def test_from_dimensions_places_wheels_as_fig_2_3():
    r = Robot.from_dimensions(0.12, 0.08, 0.06, 0.04, D45, 0.05)
    np.testing.assert_array_equal(r.a_m, [0.12, 0.12, -0.08, -0.08])
    np.testing.assert_array_equal(r.b_m, [0.06, -0.04, 0.06, -0.04])
    assert r.l1_l2_d1_d2_m == (0.12, 0.08, 0.06, 0.04)
    same = Robot.from_wheel_positions(r.a_m, r.b_m, D45, 0.05)
    np.testing.assert_array_equal(same.K, r.K)


def test_robot_is_immutable():
    r = thesis_robot()
    with pytest.raises(AttributeError):
        r.R_m = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        r.a_m[0] = 1.0
    with pytest.raises(ValueError):
        r.K[0, 0] = 1.0


def test_shifted_centre_of_mass_moves_wheels_relative_to_g():
    r = thesis_robot().shifted_centre_of_mass(0.01, -0.02)
    np.testing.assert_allclose(r.a_m, [0.09, 0.09, -0.11, -0.11])
    np.testing.assert_allclose(r.b_m, [0.07, -0.03, 0.07, -0.03])
    np.testing.assert_allclose(r.first_moment_kg_m, [r.m_w_kg * -0.04, r.m_w_kg * 0.08])


@pytest.mark.parametrize("wheel", [1, 2, 3, 4])
def test_refuses_zero_roller_angle(wheel):
    d = D45.copy()
    d[wheel - 1] = 0.0
    with pytest.raises(GeometryError, match=rf"wheel {wheel} roller angle delta_{wheel} = 0 deg makes "
                                            rf"sin\(delta_{wheel}\) = 0"):
        thesis_robot(delta_rad=d)


def test_refuses_180_deg_roller_angle():
    d = D45.copy()
    d[2] = math.pi
    with pytest.raises(GeometryError, match=r"wheel 3 roller angle delta_3 = 180 deg makes sin\(delta_3\) = 0"):
        thesis_robot(delta_rad=d)


@pytest.mark.parametrize("R", [0.0, -0.01])
def test_refuses_non_positive_radius(R):
    with pytest.raises(GeometryError, match=r"wheel radius R_m = .* m must be > 0"):
        thesis_robot(R_m=R)


@pytest.mark.parametrize("field,value,msg", [
    ("R_m", math.nan, r"wheel radius R_m = nan is not finite"),
    ("l1_m", math.inf, r"l1_m = inf is not finite"),
    ("m_G_kg", math.nan, r"m_G_kg = nan is not finite"),
    ("J_w33_kg_m2", "heavy", r"J_w33_kg_m2 = 'heavy' is not a number"),
])
def test_refuses_non_finite(field, value, msg):
    with pytest.raises(GeometryError, match=msg):
        thesis_robot(**{field: value})


def test_refuses_non_finite_wheel_position():
    with pytest.raises(GeometryError, match=r"a_m \(wheel x position\)\[wheel 3\] = nan is not finite"):
        Robot.from_wheel_positions([0.1, 0.1, math.nan, -0.1], [0.05, -0.05, 0.05, -0.05], D45, 0.01)


def test_refuses_wrong_number_of_wheels():
    with pytest.raises(GeometryError, match=r"delta_rad \(roller angle\) must have 4 entries"):
        Robot.from_dimensions(0.1, 0.1, 0.05, 0.05, [0.7, -0.7, 0.7], 0.01)


@pytest.mark.parametrize("field", ["m_G_kg", "m_w_kg", "J_Gzz_kg_m2", "J_w22_kg_m2", "J_w33_kg_m2"])
def test_refuses_negative_mass_or_inertia(field):
    with pytest.raises(GeometryError, match=rf"{field} = -0.5 must be >= 0"):
        thesis_robot(**{field: -0.5})


def test_refuses_all_equal_roller_angles():
    with pytest.raises(GeometryError, match=r"rank\(K\) < 3: the roller angles are all equal \(delta_1 = 45 deg, "
                                            r"delta_2 = 45 deg, delta_3 = 45 deg, delta_4 = 45 deg\)"):
        thesis_robot(delta_rad=np.radians([45.0] * 4))


def test_refuses_concurrent_roller_axes():
    # Roller-axis lines through the wheel centres all pass through P = (0.3, 0.2): each
    # wheel's s_i = (sin d, -cos d) is parallel to a_i - P.
    P = np.array([0.3, 0.2])
    a = np.array([0.1, 0.1, -0.1, -0.1])
    b = np.array([0.05, -0.05, 0.05, -0.05])
    rel = np.column_stack([a, b]) - P
    delta = np.arctan2(rel[:, 0], -rel[:, 1])  # sin d = rx, -cos d = ry (up to scale)
    with pytest.raises(GeometryError, match=r"rank\(K\) < 3: .* the four roller axes pass through the one "
                                            r"point \(0\.3, 0\.2\) m of the body frame"):
        Robot.from_wheel_positions(a, b, delta, 0.02)


def test_refuses_singular_mass_matrix():
    with pytest.raises(GeometryError, match=r"mass matrix is singular"):
        thesis_robot(m_G_kg=0, m_w_kg=0, J_Gzz_kg_m2=0, J_w22_kg_m2=0, J_w33_kg_m2=0)


def test_refuses_bad_drive_fields():
    with pytest.raises(GeometryError, match=r"gear_ratio = 0.0 must be > 0"):
        thesis_robot(gear_ratio=0)
    with pytest.raises(GeometryError, match=r"supply_voltage_limit_v = -1.0 V must be > 0"):
        thesis_robot(supply_voltage_limit_v=-1)
    with pytest.raises(GeometryError, match=r"encoder_counts_per_rev = 10.5 must be an integer"):
        thesis_robot(encoder_counts_per_rev=10.5)
    with pytest.raises(GeometryError, match=r"control_rate_hz = -5.0 must be >= 0"):
        thesis_robot(control_rate_hz=-5)


def test_voltage_quantities_need_a_motor():
    with pytest.raises(GeometryError, match=r"robot robot has no motor"):
        _ = thesis_robot().cu_n_m_per_v


def test_refuses_three_wheels_that_do_not_determine_the_motion():
    # Wheels 1, 2, 3 have concurrent roller axes (through P); wheel 4 does not, so K has rank 3
    # but rows 1-3 are singular.
    P = np.array([0.0, 0.4])
    a = np.array([0.1, 0.1, -0.1, -0.1])
    b = np.array([0.05, -0.05, 0.05, -0.05])
    rel = np.column_stack([a, b]) - P
    delta = np.arctan2(rel[:, 0], -rel[:, 1])
    delta[3] = math.radians(45)
    r = Robot.from_wheel_positions(a, b, delta, 0.02)
    with pytest.raises(GeometryError, match=r"wheels 1, 2, 3 do not determine the motion: .* use a set "
                                            r"that includes wheel 4"):
        forward_kinematics_exact(r, [1.0, 2.0, 3.0], wheels=(1, 2, 3))
    forward_kinematics_exact(r, [1.0, 2.0, 3.0], wheels=(1, 2, 4))  # this choice works


@pytest.mark.parametrize("wheels", [(0, 1, 2), (1, 1, 2), (1, 2), (1, 2, 5), "abc"])
def test_refuses_bad_wheel_choice(wheels):
    with pytest.raises(InputError, match=r"wheels must be three"):
        forward_kinematics_exact(thesis_robot(), [1.0, 2.0, 3.0], wheels=wheels)


@pytest.mark.parametrize("field,value,msg", [
    ("U_n_v", 0.0, r"motor parameter U_n_v = 0.0 V must be > 0"),
    ("M_n_n_m", -1.0, r"motor parameter M_n_n_m = -1.0 N m must be > 0"),
    ("omega_n_rad_s", math.inf, r"motor parameter omega_n_rad_s = inf is not finite"),
    ("M_stall_n_m", 0.004, r"stall torque M_stall_n_m = 0.004 N m must exceed the nominal torque"),
])
def test_motor_refusals(field, value, msg):
    args = dict(name="m", U_n_v=6.0, M_n_n_m=0.00404, omega_n_rad_s=506.8, M_stall_n_m=0.0105)
    args[field] = value
    with pytest.raises(MotorError, match=msg):
        Motor(**args)
