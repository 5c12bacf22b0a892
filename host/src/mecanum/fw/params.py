"""A model ``Robot`` as the core's parameters (``mec_robot_params_t``), and back.

The core keeps every robot parameter as an ``int32_t`` in a decimal SI-prefixed unit, and
describes each in its parameter table (``mec_params.h``: name, unit, range, default, byte
offset in the struct). Everything here is driven by that table, read through the binding:

- :func:`param_table` lists the parameters with the struct field (and wheel) each one is;
- the factor from SI to a parameter's unit comes from the table's unit string
  (:data:`UNIT_SCALE`), the range check from its ``min``/``max`` and the values the robot
  does not determine (gains, encoder width, odometry mode) from its defaults.

The one hand-written piece is :func:`_si_values`: which ``Robot`` quantity a struct field
means. A field of the table without an entry there is an error, never a silent default.

:func:`robot_to_params` rounds a ``Robot`` to the parameters' resolution;
:func:`params_to_robot` builds the ``Robot`` that has exactly the parameters' values. Tests
compare the core with the model robot of the *same* parameters, so the rounding of the
geometry to micrometres is not mistaken for an error of the core.

A parameter set is a dict keyed by struct field (``{"wheel_x_um": [4 ints], ...}``);
:func:`params_by_name` gives the same values keyed by table name (``"WHEEL1_X_UM"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from mecanum.model.geometry import Robot
from mecanum.model.motor import Motor

__all__ = ["ParamError", "ParamInfo", "UNIT_SCALE", "param_table", "robot_to_params",
           "params_to_robot", "params_struct", "struct_to_dict", "params_by_name",
           "default_params", "GeometryRefused", "error_name", "compute_geometry"]


class ParamError(ValueError):
    """A robot cannot be expressed in the core's parameters (names the parameter)."""


#: Unit string of the parameter table -> size of one unit in SI (radians for angles).
UNIT_SCALE: dict[str, float] = {
    "um": 1e-6,                        # m
    "mg": 1e-6,                        # kg
    "mdeg": math.pi / 180.0 / 1000.0,  # rad
    "g cm^2": 1e-7,                    # kg m^2
    "g mm^2": 1e-9,                    # kg m^2
    "mV": 1e-3,                        # V
    "uN m": 1e-6,                      # N m
    "mrad/s": 1e-3,                    # rad/s
    "milli": 1e-3,                     # ratio
    "us": 1e-6,                        # s
    "uV/(rad/s)": 1e-6,                # V per rad/s
    "uV/rad": 1e-6,                    # V per rad
    "count": 1.0,
    "bit": 1.0,
    "enum": 1.0,
}


@dataclass(frozen=True)
class ParamInfo:
    """One row of ``mec_param_table`` and the struct field it is."""

    index: int
    name: str
    unit: str
    description: str
    min: int
    max: int
    default: int
    field: str          # mec_robot_params_t field
    element: int | None  # wheel index 0..3 for per-wheel arrays, else None

    @property
    def scale(self) -> float:
        """SI size of one unit."""
        try:
            return UNIT_SCALE[self.unit]
        except KeyError:
            raise ParamError(f"parameter {self.name}: unit {self.unit!r} has no SI factor "
                             f"(known: {sorted(UNIT_SCALE)})") from None


def param_table(core) -> list[ParamInfo]:
    """``mec_param_table`` through the binding, in index order."""
    ffi, lib = core.ffi, core.lib
    fields = []
    for name, fld in ffi.typeof("mec_robot_params_t").fields:
        n = fld.type.length if fld.type.kind == "array" else None
        fields.append((fld.offset, name, n))
    rows = []
    for i in range(lib.MEC_PARAM_COUNT):
        d = lib.mec_param_info(i)
        field, element = None, None
        for off, name, n in fields:
            if n is None and d.offset == off:
                field = name
            elif n is not None and off <= d.offset < off + 4 * n:
                field, element = name, (d.offset - off) // 4
        if field is None:
            raise ParamError(f"parameter {ffi.string(d.name).decode()}: offset {d.offset} is no "
                             f"field of mec_robot_params_t")
        rows.append(ParamInfo(index=int(d.index), name=ffi.string(d.name).decode(),
                              unit=ffi.string(d.unit).decode(),
                              description=ffi.string(d.description).decode(), min=int(d.min),
                              max=int(d.max), default=int(d.default_value), field=field,
                              element=element))
    return rows


def default_params(core) -> dict[str, Any]:
    """The table's defaults as a parameter set (a valid robot, per mec_params.h)."""
    out: dict[str, Any] = {}
    for row in param_table(core):
        if row.element is None:
            out[row.field] = row.default
        else:
            out.setdefault(row.field, [0, 0, 0, 0])[row.element] = row.default
    return out


def _si_values(robot: Robot) -> dict[str, Any]:
    """Robot quantities in SI keyed by parameter field name (arrays for per-wheel fields)."""
    motor = robot.motor
    if motor is None:
        raise ParamError(f"robot {robot.name} has no motor: the core needs motor_* parameters")
    if not robot.control_rate_hz > 0:
        raise ParamError(f"robot {robot.name}: control_rate_hz = {robot.control_rate_hz} must be > 0 "
                         "to give control_period_us")
    if not math.isfinite(robot.supply_voltage_limit_v):
        raise ParamError(f"robot {robot.name}: supply_voltage_limit_v must be finite for supply_limit_mv")
    deg = np.degrees(np.asarray(robot.delta_rad, dtype=float))
    deg = np.where(deg <= -180.0, deg + 360.0, np.where(deg > 180.0, deg - 360.0, deg))
    return {
        "wheel_x_um": robot.a_m,
        "wheel_y_um": robot.b_m,
        "roller_angle_mdeg": np.radians(deg),
        "wheel_radius_um": robot.R_m,
        "mass_body_mg": robot.m_G_kg,
        "mass_wheel_mg": robot.m_w_kg,
        "inertia_body_gcm2": robot.J_Gzz_kg_m2,
        "inertia_wheel_z_gmm2": robot.J_w22_kg_m2,
        "inertia_wheel_spin_gmm2": robot.J_w33_kg_m2,
        "motor_voltage_nom_mv": motor.U_n_v,
        "motor_torque_stall_unm": motor.M_stall_n_m,
        "motor_torque_nom_unm": motor.M_n_n_m,
        "motor_speed_nom_mrad_s": motor.omega_n_rad_s,
        "gear_ratio_milli": robot.gear_ratio,
        "supply_limit_mv": robot.supply_voltage_limit_v,
        "encoder_cpr": robot.encoder_counts_per_rev,
        "control_period_us": 1.0 / robot.control_rate_hz,
    }


def robot_to_params(core, robot: Robot, **overrides: Any) -> dict[str, Any]:
    """The core's parameters of ``robot``, rounded to each parameter's unit.

    Fields the robot does not determine take the table's default; ``overrides`` set fields
    directly in their integer unit (``encoder_bits=16``, ``gear_ratio_milli=1000``, ...).

    Raises:
        ParamError: a value outside its table range (names the parameter and the range), or
            an unknown override.
    """
    si = _si_values(robot)
    out = default_params(core)
    for k in overrides:
        if k not in out:
            raise ParamError(f"unknown parameter field {k!r} (fields: {sorted(out)})")
    for row in param_table(core):
        if row.field in overrides:
            continue
        if row.field not in si:
            continue
        value = si[row.field] if row.element is None else np.asarray(si[row.field])[row.element]
        code = round(float(value) / row.scale)
        if not row.min <= code <= row.max:
            raise ParamError(f"parameter {row.name} = {code} {row.unit} (from robot {robot.name}) "
                             f"is outside its range [{row.min}, {row.max}]")
        if row.element is None:
            out[row.field] = int(code)
        else:
            out[row.field][row.element] = int(code)
    for k, v in overrides.items():
        out[k] = list(v) if np.ndim(v) else int(v)
    return out


def params_by_name(core, params: Mapping[str, Any]) -> dict[str, int]:
    """The values of a parameter set keyed by table name, in table order."""
    out = {}
    for row in param_table(core):
        v = params[row.field]
        out[row.name] = int(v if row.element is None else v[row.element])
    return out


def params_to_robot(core, params: Mapping[str, Any], name: str = "params") -> Robot:
    """The model ``Robot`` with exactly the values of ``params`` (SI doubles).

    Raises the model's GeometryError/MotorError (ValueError subclasses) for values the model
    refuses.
    """
    scales = {row.field: row.scale for row in param_table(core)}

    def si(field: str):
        v = params[field]
        scale = scales[field]
        return np.asarray(v, dtype=float) * scale if np.ndim(v) else float(v) * scale

    motor = Motor(name=f"{name}-motor", U_n_v=si("motor_voltage_nom_mv"),
                  M_n_n_m=si("motor_torque_nom_unm"), omega_n_rad_s=si("motor_speed_nom_mrad_s"),
                  M_stall_n_m=si("motor_torque_stall_unm"))
    return Robot(a_m=si("wheel_x_um"), b_m=si("wheel_y_um"), delta_rad=si("roller_angle_mdeg"),
                 R_m=si("wheel_radius_um"), m_G_kg=si("mass_body_mg"), m_w_kg=si("mass_wheel_mg"),
                 J_Gzz_kg_m2=si("inertia_body_gcm2"), J_w22_kg_m2=si("inertia_wheel_z_gmm2"),
                 J_w33_kg_m2=si("inertia_wheel_spin_gmm2"), motor=motor,
                 gear_ratio=si("gear_ratio_milli"), supply_voltage_limit_v=si("supply_limit_mv"),
                 encoder_counts_per_rev=int(params["encoder_cpr"]),
                 control_rate_hz=1.0 / si("control_period_us"), name=name)


def params_struct(core, params: Mapping[str, Any]):
    """A ``mec_robot_params_t *`` (cffi) filled from ``params``; every field must be given."""
    ffi = core.ffi
    p = ffi.new("mec_robot_params_t *")
    fields = [name for name, _ in ffi.typeof("mec_robot_params_t").fields]
    missing = [f for f in fields if f not in params]
    if missing:
        raise ParamError(f"parameters missing for fields {missing}")
    extra = [f for f in params if f not in fields]
    if extra:
        raise ParamError(f"unknown parameters {extra} (mec_robot_params_t has {fields})")
    for f in fields:
        v = params[f]
        if np.ndim(v):
            setattr(p, f, [int(x) for x in v])
        else:
            setattr(p, f, int(v))
    return p


def struct_to_dict(core, p) -> dict[str, int | list[int]]:
    """The fields of a ``mec_robot_params_t`` as a dict (lists for arrays)."""
    out: dict[str, int | list[int]] = {}
    for name, fld in core.ffi.typeof("mec_robot_params_t").fields:
        v = getattr(p, name)
        out[name] = list(v) if fld.type.kind == "array" else int(v)
    return out


class GeometryRefused(ValueError):
    """mec_geom_compute refused the parameters; ``code`` is the core's status."""

    def __init__(self, code: int, name: str, message: str):
        super().__init__(message)
        self.code = code
        self.name = name


def error_name(core, code: int) -> str:
    """The ``enum mec_error`` name of a status code (``"MEC_ERR_GEOM_RANK"``)."""
    names = core.ffi.typeof("enum mec_error").elements
    return names.get(int(code), f"unknown status {code}")


def compute_geometry(core, params: Mapping[str, Any]):
    """``mec_geom_compute`` of ``params``: the ``mec_geom_t *`` (cffi).

    Raises:
        GeometryRefused: the core returned an error; ``.code`` holds it.
    """
    ps = params_struct(core, params)
    geom = core.ffi.new("mec_geom_t *")
    st = core.lib.mec_geom_compute(ps, geom)
    if st != core.lib.MEC_OK:
        name = error_name(core, st)
        raise GeometryRefused(st, name, f"mec_geom_compute refused the parameters: {name} ({st})")
    return geom
