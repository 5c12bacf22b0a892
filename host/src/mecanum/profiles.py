"""Robot and motor profiles: YAML data in the repository's ``shared/profiles/``.

Every physical value is written ``{value: <number>, unit: <unit>, source: <text>}`` and is
converted to SI here from the explicit table ``UNITS``; a unit of the wrong kind for its field
is refused like an unknown one. A robot profile gives its geometry either as the thesis's
``l1, l2, d1, d2`` or as explicit wheel positions ``a_1..a_4, b_1..b_4``, and names its motor
file (``shared/profiles/motors/<motor>.yaml``). The schema is documented in
``shared/profiles/README.md``.

Every problem raises ``ProfileError`` (a ``ValueError``) naming the file and the field.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .model.errors import ModelError
from .model.geometry import Robot
from .model.motor import Motor

__all__ = ["ProfileError", "UNITS", "PROFILE_DIR", "profile_path", "read_values", "load_motor",
           "load_robot", "robot_profiles", "available_profiles", "RobotProfile", "load_robot_profile"]


class ProfileError(ValueError):
    """A profile file is missing, malformed, or describes an impossible robot."""


def _default_dir() -> Path:
    env = os.environ.get("MECANUM_PROFILE_DIR")
    if env:
        return Path(env)
    # host/src/mecanum/profiles.py -> repository root / shared / profiles
    return Path(__file__).resolve().parents[3] / "shared" / "profiles"


#: Directory searched for profiles given by name (``$MECANUM_PROFILE_DIR`` overrides it).
PROFILE_DIR = _default_dir()

#: unit -> (kind, factor to SI). The only units a profile may use.
UNITS: dict[str, tuple[str, float]] = {
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0),
    "kg": ("mass", 1.0), "g": ("mass", 1e-3),
    "kg m^2": ("inertia", 1.0), "kg cm^2": ("inertia", 1e-4), "kg mm^2": ("inertia", 1e-6),
    "g cm^2": ("inertia", 1e-7), "g mm^2": ("inertia", 1e-9),
    "N m": ("torque", 1.0), "mN m": ("torque", 1e-3), "N mm": ("torque", 1e-3),
    "V": ("voltage", 1.0), "mV": ("voltage", 1e-3),
    "rad/s": ("angular velocity", 1.0), "rpm": ("angular velocity", 2.0 * math.pi / 60.0),
    "rev/s": ("angular velocity", 2.0 * math.pi),
    "Hz": ("frequency", 1.0), "kHz": ("frequency", 1e3),
    "count": ("count", 1.0),
    "1": ("ratio", 1.0),
}

_ROBOT_FIELDS = {
    "inertia.m_G": "mass", "inertia.m_w": "mass", "inertia.J_Gzz": "inertia",
    "inertia.J_w22": "inertia", "inertia.J_w33": "inertia",
    "geometry.wheel_radius": "length",
    **{f"geometry.delta_{i}": "angle" for i in range(1, 5)},
    "drive.gear_ratio": "ratio", "drive.supply_voltage_limit": "voltage",
    "drive.encoder_counts_per_rev": "count", "drive.control_rate": "frequency",
}
_DIMENSIONS = {f"geometry.{k}": "length" for k in ("l1", "l2", "d1", "d2")}
_POSITIONS = {f"geometry.{k}_{i}": "length" for k in ("a", "b") for i in range(1, 5)}
_MOTOR_FIELDS = {"nominal_voltage": "voltage", "nominal_torque": "torque",
                 "nominal_speed": "angular velocity", "stall_torque": "torque"}


def profile_path(name_or_path: str | os.PathLike, subdir: str = "") -> Path:
    """Resolve a profile name (``"kit-100mm"``) or a path to an existing file.

    Raises:
        ProfileError: no such file.
    """
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.parent != Path("."):
        candidates = [p]
    else:
        candidates = [PROFILE_DIR / subdir / f"{p.name}.yaml"]
    for c in candidates:
        if c.is_file():
            return c
    raise ProfileError(f"profile {str(name_or_path)!r} not found (looked for {candidates[0]})")


def _load_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ProfileError(f"{path}: not valid YAML: {exc}") from exc
    except OSError as exc:
        raise ProfileError(f"{path}: cannot read: {exc}") from exc
    if not isinstance(data, dict):
        raise ProfileError(f"{path}: top level must be a mapping")
    return data


def _get(path: Path, data: dict, dotted: str) -> Any:
    node: Any = data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ProfileError(f"{path}: missing field {dotted}")
        node = node[part]
    return node


def _quantity(path: Path, data: dict, dotted: str, kind: str) -> float:
    node = _get(path, data, dotted)
    if not isinstance(node, dict):
        raise ProfileError(f"{path}: field {dotted} must be {{value, unit, source}}, got {node!r}")
    for key in ("value", "unit", "source"):
        if key not in node:
            raise ProfileError(f"{path}: missing field {dotted}.{key}")
    extra = set(node) - {"value", "unit", "source", "note"}
    if extra:
        raise ProfileError(f"{path}: field {dotted} has unknown keys {sorted(extra)}")
    value, unit, source = node["value"], str(node["unit"]), node["source"]
    if not isinstance(source, str) or not source.strip():
        raise ProfileError(f"{path}: field {dotted}.source must be a non-empty text")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProfileError(f"{path}: field {dotted}.value = {value!r} is not a number")
    if not math.isfinite(float(value)):
        raise ProfileError(f"{path}: field {dotted}.value = {value} is not finite")
    if unit not in UNITS:
        known = ", ".join(u for u, (k, _) in UNITS.items() if k == kind)
        raise ProfileError(f"{path}: field {dotted}: unknown unit {unit!r} (units for {kind}: {known})")
    ukind, factor = UNITS[unit]
    if ukind != kind:
        known = ", ".join(u for u, (k, _) in UNITS.items() if k == kind)
        raise ProfileError(f"{path}: field {dotted}: unit {unit!r} is a {ukind}, but {dotted} is a "
                           f"{kind} ({known})")
    if kind == "count" and (float(value) != int(value) or value < 0):
        raise ProfileError(f"{path}: field {dotted}.value = {value} must be a whole number >= 0")
    return float(value) * factor


def read_values(name_or_path: str | os.PathLike) -> dict[str, float]:
    """All quantities of a robot profile in SI, keyed by dotted field name (for generators)."""
    path = profile_path(name_or_path)
    data = _load_yaml(path)
    fields = dict(_ROBOT_FIELDS)
    geo = data.get("geometry") if isinstance(data.get("geometry"), dict) else {}
    has_dims = any(k in geo for k in ("l1", "l2", "d1", "d2"))
    has_pos = any(k.startswith(("a_", "b_")) for k in geo)
    if has_dims and has_pos:
        raise ProfileError(f"{path}: field geometry: give either l1, l2, d1, d2 or a_1..a_4, b_1..b_4, not both")
    fields.update(_POSITIONS if has_pos else _DIMENSIONS)
    return {k: _quantity(path, data, k, kind) for k, kind in fields.items()}


def load_motor(name_or_path: str | os.PathLike) -> Motor:
    """Load ``shared/profiles/motors/<name>.yaml`` (or a path) as a ``Motor``."""
    path = profile_path(name_or_path, subdir="motors")
    data = _load_yaml(path)
    v = {k: _quantity(path, data, k, kind) for k, kind in _MOTOR_FIELDS.items()}
    name = data.get("name", path.stem)
    try:
        return Motor(name=str(name), U_n_v=v["nominal_voltage"], M_n_n_m=v["nominal_torque"],
                     omega_n_rad_s=v["nominal_speed"], M_stall_n_m=v["stall_torque"])
    except ModelError as exc:
        raise ProfileError(f"{path}: {exc}") from exc


@dataclass(frozen=True)
class RobotProfile:
    """A loaded robot profile: the ``Robot``, its SI values and where it came from."""

    path: Path
    robot: Robot
    values: dict[str, float]
    motor_path: Path


def _motor_file(profile: Path, ref: str) -> Path:
    """A motor reference is a file name relative to the profile (``motors/x.yaml``) or a
    motor name looked up in ``<profile dir>/motors/`` and then ``PROFILE_DIR/motors/``."""
    r = Path(ref)
    if r.suffix in (".yaml", ".yml"):
        candidates = [r if r.is_absolute() else profile.parent / r]
    else:
        candidates = [profile.parent / "motors" / f"{ref}.yaml", PROFILE_DIR / "motors" / f"{ref}.yaml"]
    for c in candidates:
        if c.is_file():
            return c
    raise ProfileError(f"{profile}: field drive.motor: motor file for {ref!r} not found "
                       f"(looked for {', '.join(str(c) for c in candidates)})")


def load_robot_profile(name_or_path: str | os.PathLike) -> RobotProfile:
    """Load and validate a robot profile and its motor.

    Raises:
        ProfileError: missing file or field, unknown or wrong-kind unit, bad value, or a
            geometry the model refuses (the message then carries the model's reason).
    """
    path = profile_path(name_or_path)
    data = _load_yaml(path)
    values = read_values(path)
    motor_ref = _get(path, data, "drive.motor")
    if not isinstance(motor_ref, str) or not motor_ref:
        raise ProfileError(f"{path}: field drive.motor must name a motor file, got {motor_ref!r}")
    motor_path = _motor_file(path, motor_ref)
    motor = load_motor(motor_path)
    g = values
    common = dict(
        R_m=g["geometry.wheel_radius"], delta_rad=[g[f"geometry.delta_{i}"] for i in range(1, 5)],
        m_G_kg=g["inertia.m_G"], m_w_kg=g["inertia.m_w"], J_Gzz_kg_m2=g["inertia.J_Gzz"],
        J_w22_kg_m2=g["inertia.J_w22"], J_w33_kg_m2=g["inertia.J_w33"], motor=motor,
        gear_ratio=g["drive.gear_ratio"], supply_voltage_limit_v=g["drive.supply_voltage_limit"],
        encoder_counts_per_rev=int(g["drive.encoder_counts_per_rev"]),
        control_rate_hz=g["drive.control_rate"], name=str(data.get("name", path.stem)))
    try:
        if "geometry.l1" in g:
            robot = Robot.from_dimensions(g["geometry.l1"], g["geometry.l2"], g["geometry.d1"],
                                          g["geometry.d2"], **common)
        else:
            robot = Robot.from_wheel_positions([g[f"geometry.a_{i}"] for i in range(1, 5)],
                                               [g[f"geometry.b_{i}"] for i in range(1, 5)], **common)
    except ModelError as exc:
        raise ProfileError(f"{path}: {exc}") from exc
    return RobotProfile(path=path, robot=robot, values=values, motor_path=motor_path)


def load_robot(name_or_path: str | os.PathLike) -> Robot:
    """The validated ``Robot`` of a profile name (``"thesis-sim"``, ``"kit-100mm"``) or path."""
    return load_robot_profile(name_or_path).robot


def robot_profiles() -> list[str]:
    """Names of the robot profiles in ``PROFILE_DIR``."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


#: The name the command line uses.
available_profiles = robot_profiles
