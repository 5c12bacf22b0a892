"""Kinematics of the robot pulling a trailer (thesis section 2.6), derived from the geometry.

The trailer is a rigid axle with two wheels (5 on the left, 6 on the right, at lateral offsets
+p and -p from its centre T) and heading theta.  A rod of length l joins T to the robot's centre
of mass G and is free to turn at G; its direction beta is that of the vector from T to G:

    T = G - l (cos beta, sin beta)
    O_5 = T + p (-sin theta, cos theta),    O_6 = T - p (-sin theta, cos theta)

Four scenarios (thesis Table 2.2):

=====================  ==================  ==================================================
scenario               trailer wheels      rod-trailer joint
=====================  ==================  ==================================================
``CONVENTIONAL_FREE``  conventional        free: beta and theta independent  (thesis 1st)
``CONVENTIONAL_FIXED`` conventional        fixed: beta = theta + alpha       (thesis 2nd)
``MECANUM_FREE``       Mecanum             free                              (thesis 3rd)
``MECANUM_FIXED``      Mecanum             fixed: beta = theta + alpha       (thesis 4th)
=====================  ==================  ==================================================

The thesis fixes alpha = 0 (the rod along the trailer's centre line, at 90 degrees to the
axle); ``Trailer.fixed_angle_rad`` allows any fixed angle.

Generalized coordinates ``q`` (positions; their rates are the velocities solved for):

- free joint:  ``(x_G, y_G, psi, beta, theta, phi_1 .. phi_6)``  (11)
- fixed joint: ``(x_G, y_G, psi, theta, phi_1 .. phi_6)``        (10)

Constraints (all homogeneous in the rates, ``C(q) q_dot = 0``):

- each robot wheel: no slip along its roller axis (docs/conventions.md), written in the
  thesis's world-frame scaling ``sin(psi+d_i) x_dot - cos(psi+d_i) y_dot - c_i psi_dot
  - R sin(d_i) phi_i_dot = 0``;
- conventional trailer wheels: rolling ``e_1 . v_O = R_t phi_dot`` for each wheel and a single
  no-side-slip row ``e_2 . v_O = 0`` (the two wheels share the axle direction e_2 and their
  side-slip rows are identical, so only one is independent);
- Mecanum trailer wheels: ``s_i . v_O = R_t sin(d_i) phi_i_dot`` with the roller direction
  ``s_i = (sin(theta+d_i), -cos(theta+d_i))``.

Degrees of freedom = number of coordinates - number of constraints: 4, 3, 5, 4 for the four
scenarios.  A *choice* of known wheel rates (as many as there are degrees of freedom) is
*regular* at a state when the remaining rates and the body velocities follow uniquely;
otherwise it is *singular*, either at every state (structurally, e.g. the four robot wheels in
scenario 1, or for particular parameters, e.g. scenario 4 with wheels 1, 2, 3, 6 known when
``l cos(delta_6) + p sin(delta_6) = 0``) or only at particular states (e.g. scenario 1 with
wheels 1, 2, 3, 5 known when the rod is perpendicular to the trailer's centre line,
``cos(beta - theta) = 0``; docs/errata.md E26 lists them all for the thesis robot).
:func:`TrailerSystem.choices` enumerates them all; :func:`TrailerSystem.solve` refuses a
singular choice with a :class:`TrailerError` that names the wheels and says why.

The rows are computed from wheel-centre Jacobians (``s . dO/dq``), not typed in from the
thesis; tests/host/thesis/test_thesis_trailer.py checks them against a symbolic differentiation of
the positions above and records where the thesis's printed equations differ (docs/errata.md).
"""

from __future__ import annotations

import enum
import itertools
import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from .errors import ModelError

__all__ = [
    "Scenario",
    "Trailer",
    "RobotWheels",
    "TrailerError",
    "TrailerSystem",
    "ChoiceReport",
    "TrailerTrajectory",
]

# A choice is called singular when the smallest singular value of the square system is below
# this fraction of the largest; the systems are scaled to O(1) rows so this is a relative test.
_SINGULAR_RTOL = 1e-9
# A choice singular at all of these random states is singular at every state: the determinant
# is an analytic function of the angles, so if it is not identically zero it vanishes only on
# a set of measure zero, which independent random samples miss with probability one.
_STRUCTURAL_SAMPLES = 6


class TrailerError(ModelError):
    """Bad trailer parameters, or a choice of known wheel rates that leaves the system singular."""


class Scenario(enum.Enum):
    """The four robot-trailer configurations of thesis section 2.6 (value = thesis number)."""

    CONVENTIONAL_FREE = 1
    CONVENTIONAL_FIXED = 2
    MECANUM_FREE = 3
    MECANUM_FIXED = 4

    @property
    def mecanum_trailer(self) -> bool:
        return self in (Scenario.MECANUM_FREE, Scenario.MECANUM_FIXED)

    @property
    def fixed_joint(self) -> bool:
        return self in (Scenario.CONVENTIONAL_FIXED, Scenario.MECANUM_FIXED)


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TrailerError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise TrailerError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class Trailer:
    """Trailer parameters (SI units).

    rod_length_m        l, from the trailer's centre T to the robot's centre of mass G (> 0)
    half_track_m        p, lateral offset of each trailer wheel from T (> 0)
    wheel_radius_m      R_t (> 0)
    roller_angle_5_rad  delta_5, roller angle of trailer wheel 5 (left); Mecanum scenarios only
    roller_angle_6_rad  delta_6, roller angle of trailer wheel 6 (right); Mecanum scenarios only
    fixed_angle_rad     alpha = beta - theta when the rod-trailer joint is fixed (thesis: 0)

    Raises TrailerError naming the parameter when a value is not finite or not positive.  The
    roller angles are checked (sin(delta) != 0) when a Mecanum scenario is built, because a
    conventional trailer does not use them.
    """

    rod_length_m: float
    half_track_m: float
    wheel_radius_m: float
    roller_angle_5_rad: float = math.pi / 4
    roller_angle_6_rad: float = -math.pi / 4
    fixed_angle_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("rod_length_m", "half_track_m", "wheel_radius_m"):
            v = _finite(name, getattr(self, name))
            if v <= 0.0:
                raise TrailerError(f"{name} must be > 0, got {v!r}")
            object.__setattr__(self, name, v)
        for name in ("roller_angle_5_rad", "roller_angle_6_rad", "fixed_angle_rad"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))

    def check_mecanum(self) -> None:
        """Raise TrailerError if a roller angle makes a Mecanum trailer wheel's constraint void."""
        for name in ("roller_angle_5_rad", "roller_angle_6_rad"):
            if abs(math.sin(getattr(self, name))) < 1e-9:
                raise TrailerError(
                    f"{name} = {getattr(self, name)!r}: sin(delta) = 0 puts the roller axis "
                    "along the wheel's rolling direction, so the wheel rate drops out of its "
                    "constraint"
                )


@dataclass(frozen=True)
class RobotWheels:
    """The part of the robot geometry the trailer kinematics needs.

    positions_m       4x2 body-frame wheel-centre positions (a_i, b_i) relative to G
    roller_angles_rad delta_1 .. delta_4
    wheel_radius_m    R
    """

    positions_m: tuple[tuple[float, float], ...]
    roller_angles_rad: tuple[float, ...]
    wheel_radius_m: float

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions_m, dtype=float)
        if pos.shape != (4, 2) or not np.all(np.isfinite(pos)):
            raise TrailerError(f"positions_m must be 4 finite (a_i, b_i) pairs, got {self.positions_m!r}")
        ang = np.asarray(self.roller_angles_rad, dtype=float)
        if ang.shape != (4,) or not np.all(np.isfinite(ang)):
            raise TrailerError(
                f"roller_angles_rad must be 4 finite angles, got {self.roller_angles_rad!r}"
            )
        for i, d in enumerate(ang, start=1):
            if abs(math.sin(d)) < 1e-9:
                raise TrailerError(
                    f"delta_{i} = {float(d)!r}: sin(delta_{i}) = 0 puts the roller axis along the "
                    f"rolling direction, so wheel {i}'s rate drops out of its constraint"
                )
        r = _finite("wheel_radius_m", self.wheel_radius_m)
        if r <= 0.0:
            raise TrailerError(f"wheel_radius_m must be > 0, got {r!r}")
        object.__setattr__(self, "positions_m", tuple(map(tuple, pos.tolist())))
        object.__setattr__(self, "roller_angles_rad", tuple(ang.tolist()))
        object.__setattr__(self, "wheel_radius_m", r)

    @classmethod
    def thesis(cls, l1: float, l2: float, d1: float, d2: float, deltas: Sequence[float], radius_m: float) -> "RobotWheels":
        """Wheels at (l1, d1), (l1, -d2), (-l2, d1), (-l2, -d2) as in thesis Fig. 2.3."""
        return cls(((l1, d1), (l1, -d2), (-l2, d1), (-l2, -d2)), tuple(deltas), radius_m)


def robot_wheels(robot: object) -> RobotWheels:
    """Adapt a robot description to :class:`RobotWheels`.

    Accepts a RobotWheels or the reference model's ``geometry.Robot`` (attributes ``a_m``,
    ``b_m``, ``delta_rad``, ``R_m``).  This is the one place that knows how the rest of the
    model names them.
    """
    if isinstance(robot, RobotWheels):
        return robot
    if all(hasattr(robot, n) for n in ("a_m", "b_m", "delta_rad", "R_m")):
        a = np.asarray(getattr(robot, "a_m"), dtype=float)
        b = np.asarray(getattr(robot, "b_m"), dtype=float)
        return RobotWheels(
            tuple(zip(a.tolist(), b.tolist())),
            tuple(np.asarray(getattr(robot, "delta_rad"), dtype=float).tolist()),
            float(getattr(robot, "R_m")),
        )
    raise TrailerError(
        f"robot: {type(robot).__name__} is neither a RobotWheels nor a Robot "
        "(no a_m, b_m, delta_rad, R_m)"
    )


@dataclass(frozen=True)
class ChoiceReport:
    """One choice of known wheel rates and whether it determines the rest.

    known                 the wheels whose rates are given (1..6), sorted
    singular_everywhere   singular at every state (structural or due to the parameters)
    singular_here         singular at the state the enumeration was asked about
    reason                why it is singular ("" when regular)
    """

    known: tuple[int, ...]
    singular_everywhere: bool
    singular_here: bool
    reason: str

    @property
    def regular(self) -> bool:
        return not self.singular_here


@dataclass
class TrailerTrajectory:
    """A kinematic simulation of the robot-trailer system.

    t_s       sample times
    q         generalized coordinates at each sample (rows), in ``TrailerSystem.coordinates`` order
    q_dot     their rates
    trailer_xy_m  the trailer centre T, integrated from its own velocity (not computed from G and
                  beta), so that the rod length |G - T| is an independent rigid-body check
    """

    system: "TrailerSystem"
    t_s: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    trailer_xy_m: np.ndarray
    known: tuple[int, ...] = field(default=())

    def column(self, name: str) -> np.ndarray:
        return self.q[:, self.system.index(name)]

    def rate(self, name: str) -> np.ndarray:
        return self.q_dot[:, self.system.index(name)]

    def rod_length_m(self) -> np.ndarray:
        g = self.q[:, :2]
        return np.hypot(*(g - self.trailer_xy_m).T)

    def hitch_angle_rad(self) -> np.ndarray:
        return np.array([self.system.hitch_angle_rad(qi) for qi in self.q])


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class TrailerSystem:
    """The robot-trailer system of one scenario: coordinates, constraints, solver, simulation.

    Construction raises TrailerError for bad parameters (naming them).  All methods are pure
    functions of their arguments; nothing is cached that depends on the state.
    """

    def __init__(self, scenario: Scenario, trailer: Trailer, robot: object) -> None:
        if not isinstance(scenario, Scenario):
            try:
                scenario = Scenario(scenario)
            except ValueError:
                raise TrailerError(f"scenario must be 1..4 or a Scenario, got {scenario!r}") from None
        if not isinstance(trailer, Trailer):
            raise TrailerError(f"trailer must be a Trailer, got {type(trailer).__name__}")
        if scenario.mecanum_trailer:
            trailer.check_mecanum()
        self.scenario = scenario
        self.trailer = trailer
        self.robot = robot_wheels(robot)
        angles = ("x_G", "y_G", "psi") + (("theta",) if scenario.fixed_joint else ("beta", "theta"))
        self.coordinates: tuple[str, ...] = angles + tuple(f"phi_{i}" for i in range(1, 7))
        self.n_constraints = 4 + (2 if scenario.mecanum_trailer else 3)
        self.dof = len(self.coordinates) - self.n_constraints

    # ---- coordinates -------------------------------------------------------------------
    def index(self, name: str) -> int:
        try:
            return self.coordinates.index(name)
        except ValueError:
            raise TrailerError(f"no coordinate {name!r} in scenario {self.scenario.value}") from None

    def wheel_column(self, wheel: int) -> int:
        return self.index(f"phi_{wheel}")

    def _check_q(self, q: Sequence[float]) -> np.ndarray:
        qa = np.asarray(q, dtype=float)
        if qa.shape != (len(self.coordinates),) or not np.all(np.isfinite(qa)):
            raise TrailerError(
                f"state q must be {len(self.coordinates)} finite values {self.coordinates}, "
                f"got shape {qa.shape}"
            )
        return qa

    def beta(self, q: Sequence[float]) -> float:
        """Rod direction beta (from T towards G) at state q."""
        qa = self._check_q(q)
        if self.scenario.fixed_joint:
            return float(qa[3] + self.trailer.fixed_angle_rad)
        return float(qa[3])

    def theta(self, q: Sequence[float]) -> float:
        return float(self._check_q(q)[self.index("theta")])

    def hitch_angle_rad(self, q: Sequence[float]) -> float:
        """Angle of the rod relative to the robot, wrapped to [-pi, pi): 0 with the trailer
        straight behind the robot (beta = psi).  The quantity the host's limit checks bound."""
        qa = self._check_q(q)
        return _wrap(self.beta(qa) - float(qa[2]))

    def rod_trailer_angle_rad(self, q: Sequence[float]) -> float:
        """beta - theta, wrapped; constant (alpha) for a fixed joint."""
        return _wrap(self.beta(q) - self.theta(q))

    def trailer_centre_m(self, q: Sequence[float]) -> np.ndarray:
        qa = self._check_q(q)
        b = self.beta(qa)
        return qa[:2] - self.trailer.rod_length_m * np.array([math.cos(b), math.sin(b)])

    def wheel_centres_m(self, q: Sequence[float]) -> np.ndarray:
        """World positions of the six wheel centres O_1 .. O_6 (rows)."""
        qa = self._check_q(q)
        psi, th = qa[2], self.theta(qa)
        rot = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
        robot = qa[:2] + np.asarray(self.robot.positions_m) @ rot.T
        t = self.trailer_centre_m(qa)
        side = self.trailer.half_track_m * np.array([-math.sin(th), math.cos(th)])
        return np.vstack([robot, t + side, t - side])

    # ---- constraints -------------------------------------------------------------------
    def _centre_jacobians(self, qa: np.ndarray) -> list[np.ndarray]:
        """d O_k / d q (2 x n) for the six wheel centres, from the position formulas."""
        n = len(self.coordinates)
        psi, th, b = qa[2], self.theta(qa), self.beta(qa)
        i_th = self.index("theta")
        i_b = i_th if self.scenario.fixed_joint else self.index("beta")
        l, p = self.trailer.rod_length_m, self.trailer.half_track_m
        jac = []
        for a_i, b_i in self.robot.positions_m:
            j = np.zeros((2, n))
            j[:, 0] = (1.0, 0.0)
            j[:, 1] = (0.0, 1.0)
            # d/dpsi of Rot(psi) (a, b) = Rot(psi) (-b, a)
            j[:, 2] = (
                -a_i * math.sin(psi) - b_i * math.cos(psi),
                a_i * math.cos(psi) - b_i * math.sin(psi),
            )
            jac.append(j)
        for sign in (1.0, -1.0):  # wheel 5 at +p, wheel 6 at -p along (-sin th, cos th)
            j = np.zeros((2, n))
            j[:, 0] = (1.0, 0.0)
            j[:, 1] = (0.0, 1.0)
            # T = G - l (cos b, sin b); for a fixed joint b = theta + alpha, so the beta
            # derivative lands in the theta column (chain rule), added to the axle term.
            j[:, i_b] += (l * math.sin(b), -l * math.cos(b))
            j[:, i_th] += sign * p * np.array([-math.cos(th), -math.sin(th)])
            jac.append(j)
        return jac

    def constraint_matrix(self, q: Sequence[float]) -> np.ndarray:
        """C(q), n_constraints x n_coordinates, with C(q) q_dot = 0 for every admissible motion.

        Row order: robot wheels 1..4, then the trailer rows (conventional: rolling 5, rolling 6,
        side slip; Mecanum: wheel 5, wheel 6).
        """
        qa = self._check_q(q)
        jac = self._centre_jacobians(qa)
        psi, th = qa[2], self.theta(qa)
        rows = []
        r = self.robot.wheel_radius_m
        for i, d in enumerate(self.robot.roller_angles_rad):
            s = np.array([math.sin(psi + d), -math.cos(psi + d)])
            row = s @ jac[i]
            row[self.wheel_column(i + 1)] -= r * math.sin(d)
            rows.append(row)
        rt = self.trailer.wheel_radius_m
        if self.scenario.mecanum_trailer:
            for k, d in ((4, self.trailer.roller_angle_5_rad), (5, self.trailer.roller_angle_6_rad)):
                s = np.array([math.sin(th + d), -math.cos(th + d)])
                row = s @ jac[k]
                row[self.wheel_column(k + 1)] -= rt * math.sin(d)
                rows.append(row)
        else:
            e1 = np.array([math.cos(th), math.sin(th)])
            e2 = np.array([-math.sin(th), math.cos(th)])
            for k in (4, 5):
                row = e1 @ jac[k]
                row[self.wheel_column(k + 1)] -= rt
                rows.append(row)
            rows.append(e2 @ jac[4])  # identical to e2 @ jac[5]: one axle, one side-slip row
        return np.array(rows)

    # ---- choices of known wheel rates ----------------------------------------------------
    def _check_known(self, known: Sequence[int]) -> tuple[int, ...]:
        try:
            k = tuple(sorted(int(w) for w in known))
        except (TypeError, ValueError):
            raise TrailerError(f"known wheels must be wheel numbers 1..6, got {known!r}") from None
        if len(set(k)) != len(k) or any(w < 1 or w > 6 for w in k):
            raise TrailerError(f"known wheels must be distinct wheel numbers 1..6, got {known!r}")
        if len(k) != self.dof:
            raise TrailerError(
                f"scenario {self.scenario.value} has {self.dof} degrees of freedom: give exactly "
                f"{self.dof} known wheel rates, got {len(k)} ({_wheels(k)})"
            )
        return k

    def _singular(self, qa: np.ndarray, known: tuple[int, ...], c: np.ndarray | None = None
                  ) -> tuple[bool, np.ndarray, list[int]]:
        """(singular?, row-scaled square system, unknown columns) of a choice at state qa."""
        if c is None:
            c = self.constraint_matrix(qa)
        kcols = [self.wheel_column(w) for w in known]
        ucols = [j for j in range(len(self.coordinates)) if j not in kcols]
        cu = c[:, ucols]
        # Row scaling keeps the relative test meaningful whatever the units of l, p, R.
        norms = np.linalg.norm(cu, axis=1, keepdims=True)
        cu = cu / np.where(norms > 0.0, norms, 1.0)
        sv = np.linalg.svd(cu, compute_uv=False)
        return bool(sv[-1] <= _SINGULAR_RTOL * sv[0]), cu, ucols

    def _random_states(self) -> list[np.ndarray]:
        rng = np.random.default_rng(20160301)
        states = []
        for _ in range(_STRUCTURAL_SAMPLES):
            q = np.zeros(len(self.coordinates))
            q[:2] = rng.normal(size=2)
            q[2 : self.index("theta") + 1] = rng.uniform(-math.pi, math.pi, self.index("theta") - 1)
            q[self.index("theta") + 1 :] = rng.normal(size=6)
            states.append(q)
        return states

    def _reason(self, cu: np.ndarray, ucols: list[int], everywhere: bool) -> str:
        u, s, vt = np.linalg.svd(cu)
        null = vt[-1]
        undetermined = [self.coordinates[ucols[j]] + "_dot" for j in range(len(ucols)) if abs(null[j]) > 1e-6]
        left = u[:, -1]
        names = self._row_names()
        dependent = [names[i] for i in range(len(names)) if abs(left[i]) > 1e-6]
        where = "at every state" if everywhere else "at this state"
        return (
            f"{where} the constraint rows of {', '.join(dependent)} are linearly dependent in the "
            f"unknown rates, so the known rates must satisfy a compatibility condition and "
            f"{', '.join(undetermined)} {'is' if len(undetermined) == 1 else 'are'} not determined"
        )

    def _row_names(self) -> list[str]:
        names = [f"robot wheel {i}" for i in range(1, 5)]
        if self.scenario.mecanum_trailer:
            names += ["trailer wheel 5", "trailer wheel 6"]
        else:
            names += ["rolling of wheel 5", "rolling of wheel 6", "trailer side slip"]
        return names

    def singular_everywhere(self, known: Sequence[int]) -> bool:
        """True if this choice of known wheels is singular at every state."""
        k = self._check_known(known)
        return all(self._singular(q, k)[0] for q in self._random_states())

    def choices(self, q: Sequence[float] | None = None) -> list[ChoiceReport]:
        """Every choice of ``dof`` known wheel rates out of the six, and whether it is singular.

        With a state q, ``singular_here`` reports singularity at that state; without, it equals
        ``singular_everywhere``.
        """
        qa = None if q is None else self._check_q(q)
        out = []
        for combo in itertools.combinations(range(1, 7), self.dof):
            everywhere = self.singular_everywhere(combo)
            if qa is None:
                here = everywhere
                _, cu, ucols = self._singular(self._random_states()[0], combo)
            else:
                here, cu, ucols = self._singular(qa, combo)
                here = here or everywhere
            reason = self._reason(cu, ucols, everywhere) if here else ""
            out.append(ChoiceReport(combo, everywhere, here, reason))
        return out

    # ---- solver -------------------------------------------------------------------------
    def solve(self, q: Sequence[float], known_rates: Mapping[int, float]) -> np.ndarray:
        """All generalized rates q_dot at state q, given the rates of ``dof`` chosen wheels.

        known_rates maps wheel number (1..6) to its rate in rad/s.  Returns q_dot in
        ``coordinates`` order (known rates included).  Raises TrailerError when the number of
        known wheels differs from the degrees of freedom, or when the choice is singular at q
        (the message names the wheels and the dependent constraints).
        """
        qa = self._check_q(q)
        k = self._check_known(list(known_rates))
        rates = np.array([_finite(f"phi_{w}_dot", known_rates[w]) for w in k])
        c = self.constraint_matrix(qa)
        singular, cu_scaled, ucols = self._singular(qa, k, c)
        if singular:
            everywhere = self.singular_everywhere(k)
            raise TrailerError(
                f"known wheel rates {_wheels(k)} make scenario {self.scenario.value} singular: "
                + self._reason(cu_scaled, ucols, everywhere)
            )
        kcols = [self.wheel_column(w) for w in k]
        qd = np.zeros(len(self.coordinates))
        qd[kcols] = rates
        qd[ucols] = np.linalg.solve(c[:, ucols], -c[:, kcols] @ rates)
        return qd

    # ---- simulation ---------------------------------------------------------------------
    def simulate(
        self,
        q0: Sequence[float],
        known_rates: Mapping[int, Callable[[float], float]],
        duration_s: float,
        step_s: float,
    ) -> TrailerTrajectory:
        """Integrate the kinematics with fixed-step RK4 from q0 over [0, duration_s].

        known_rates maps each chosen wheel to a function of time returning its rate (rad/s).
        The trailer centre is integrated alongside from its own velocity dT/dt = dT/dq q_dot,
        an independent check of the rod length.  Raises TrailerError for a bad step, duration
        or initial state, and when the choice is singular at a state where the integrator
        evaluates it (with the time).  A fixed step can jump over a state singularity without
        landing on it; near one the rates grow without bound, so check ``choices(q)`` along the
        result (or the size of ``q_dot``) when the motion approaches one.
        """
        qa = self._check_q(q0)
        dur = _finite("duration_s", duration_s)
        h = _finite("step_s", step_s)
        if dur <= 0.0:
            raise TrailerError(f"duration_s must be > 0, got {duration_s!r}")
        if h <= 0.0 or h > dur:
            raise TrailerError(f"step_s must be in (0, duration_s], got {step_s!r}")
        k = self._check_known(list(known_rates))
        for w in k:
            if not callable(known_rates[w]):
                raise TrailerError(f"known_rates[{w}] must be a function of time")
        n_steps = int(round(dur / h))
        n = len(self.coordinates)

        def f(t: float, x: np.ndarray) -> np.ndarray:
            q = x[:n]
            try:
                qd = self.solve(q, {w: known_rates[w](t) for w in k})
            except TrailerError as exc:
                raise TrailerError(f"at t = {t:.6g} s: {exc}") from None
            b = self.beta(q)
            i_b = self.index("theta") if self.scenario.fixed_joint else self.index("beta")
            t_dot = qd[:2] + self.trailer.rod_length_m * qd[i_b] * np.array([math.sin(b), -math.cos(b)])
            return np.concatenate([qd, t_dot])

        x = np.concatenate([qa, self.trailer_centre_m(qa)])
        ts = np.linspace(0.0, n_steps * h, n_steps + 1)
        xs = np.empty((n_steps + 1, n + 2))
        xds = np.empty((n_steps + 1, n + 2))
        xs[0] = x
        for j in range(n_steps):
            t = ts[j]
            k1 = f(t, x)
            xds[j] = k1
            k2 = f(t + h / 2, x + h / 2 * k1)
            k3 = f(t + h / 2, x + h / 2 * k2)
            k4 = f(t + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            xs[j + 1] = x
        xds[-1] = f(ts[-1], x)
        return TrailerTrajectory(self, ts, xs[:, :n], xds[:, :n], xs[:, n:], k)


def _wheels(known: Sequence[int]) -> str:
    return "(" + ", ".join(f"phi_{w}" for w in known) + ")"
