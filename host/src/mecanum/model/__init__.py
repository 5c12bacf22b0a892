"""Double-precision reference model of the four-Mecanum-wheel robot (docs/model.md).

The oracle every firmware test compares against. Modules:

- ``geometry``: the validated, immutable ``Robot``;
- ``kinematics``: ``K``, world-frame ``K_w(psi)``, inverse and forward kinematics, slip residual;
- ``dynamics``: closed-form body-frame dynamics, forward and inverse;
- ``derivation``: the same dynamics derived symbolically by Lagrange with multipliers (sympy);
- ``motor``: the DC motor law with datasheet constants;
- ``allocation``: minimum-energy torques and voltages for any geometry;
- ``reference``: smooth analytic reference trajectories;
- ``simulate``: kinematic and dynamic simulation (RK4 and scipy's solve_ivp).

``derivation`` imports sympy and is not imported here; import it explicitly.
"""

from .allocation import (Feedforward, exceeds_supply_limit, feedforward, min_energy_torques,
                         min_energy_voltages, voltage_ratio)
from .dynamics import (InverseDynamics, bias_body, forward_dynamics_body, forward_dynamics_world,
                       generalized_force_body, inverse_dynamics)
from .errors import GeometryError, InputError, ModelError, MotorError
from .geometry import Robot
from .kinematics import (ExactFK, LeastSquaresFK, body_acceleration, body_jacobian, body_to_world,
                         forward_kinematics, forward_kinematics_exact, forward_kinematics_world,
                         inverse_kinematics_body, inverse_kinematics_world, left_null_vector, rot,
                         slip_residual, thesis_constraint_matrix, world_jacobian, world_to_body)
from .motor import Motor, motor_constants, voltage_for_torque, wheel_torque
from .reference import (Trajectory, TrajectorySample, circle, figure_eight, from_callables,
                        from_sympy, line, smoothstep7)
from .simulate import (DynamicResult, KinematicResult, initial_state, integrate, open_loop_torques,
                       open_loop_voltages, rk4, simulate_dynamic, simulate_kinematic,
                       wheel_angles_along)

__all__ = [
    "Robot", "Motor", "ModelError", "GeometryError", "MotorError", "InputError",
    "motor_constants", "wheel_torque", "voltage_for_torque",
    "rot", "world_to_body", "body_to_world", "body_acceleration", "body_jacobian", "world_jacobian",
    "thesis_constraint_matrix", "inverse_kinematics_body", "inverse_kinematics_world",
    "left_null_vector", "slip_residual", "LeastSquaresFK", "forward_kinematics",
    "forward_kinematics_world", "ExactFK", "forward_kinematics_exact",
    "bias_body", "generalized_force_body", "forward_dynamics_body", "forward_dynamics_world",
    "InverseDynamics", "inverse_dynamics",
    "min_energy_torques", "min_energy_voltages", "voltage_ratio", "exceeds_supply_limit",
    "Feedforward", "feedforward",
    "Trajectory", "TrajectorySample", "line", "circle", "figure_eight", "from_callables",
    "from_sympy", "smoothstep7",
    "rk4", "integrate", "simulate_kinematic", "KinematicResult", "wheel_angles_along",
    "simulate_dynamic", "DynamicResult", "initial_state", "open_loop_voltages", "open_loop_torques",
]
