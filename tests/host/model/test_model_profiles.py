"""Profiles: loading, unit conversion, and every refusal with its message."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mecanum.profiles import (PROFILE_DIR, UNITS, ProfileError, load_motor, load_robot,
                              load_robot_profile, read_values, robot_profiles)


def raw(name):
    return yaml.safe_load((PROFILE_DIR / f"{name}.yaml").read_text())


def test_shipped_profiles_load():
    assert {"thesis-sim", "kit-100mm"} <= set(robot_profiles())
    for name in robot_profiles():
        r = load_robot(name)
        assert r.name == name and r.motor is not None


def test_thesis_sim_values_are_section_2_2_in_si():
    data = raw("thesis-sim")
    r = load_robot("thesis-sim")
    g = data["geometry"]
    assert g["l1"]["unit"] == "mm" and g["delta_2"]["unit"] == "deg"
    np.testing.assert_allclose(r.a_m, np.array([g["l1"]["value"]] * 2 + [-g["l2"]["value"]] * 2) * 1e-3)
    np.testing.assert_allclose(r.b_m, np.array([g["d1"]["value"], -g["d2"]["value"]] * 2) * 1e-3)
    np.testing.assert_allclose(np.degrees(r.delta_rad), [g[f"delta_{i}"]["value"] for i in range(1, 5)])
    assert r.R_m == pytest.approx(g["wheel_radius"]["value"] * 1e-3)
    assert r.m_G_kg == r.m_w_kg == r.J_Gzz_kg_m2 == r.J_w22_kg_m2 == r.J_w33_kg_m2 == 1.0


def test_every_value_has_unit_and_source():
    for path in list(PROFILE_DIR.glob("*.yaml")) + list((PROFILE_DIR / "motors").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())

        def walk(node, where):
            if isinstance(node, dict) and "value" in node:
                assert set(node) >= {"value", "unit", "source"}, where
                assert node["unit"] in UNITS, where
                assert node["source"].strip(), where
            elif isinstance(node, dict):
                for k, v in node.items():
                    walk(v, f"{where}.{k}")
        walk(data, path.name)


def test_kit_inertia_estimates_follow_their_stated_formulas():
    v = read_values("kit-100mm")
    m_w, R = v["inertia.m_w"], v["geometry.wheel_radius"]
    assert v["inertia.J_w33"] == pytest.approx(m_w * R ** 2 / 2, rel=1e-6)
    assert v["inertia.J_w22"] == pytest.approx(m_w * (3 * R ** 2 + 0.04 ** 2) / 12, rel=1e-3)
    assert v["inertia.J_Gzz"] == pytest.approx(v["inertia.m_G"] * (0.30 ** 2 + 0.22 ** 2) / 12, rel=1e-3)
    assert v["drive.encoder_counts_per_rev"] == 4 * 512 * v["drive.gear_ratio"]


@pytest.mark.parametrize("unit,value,si", [
    ("mm", 250, 0.25), ("cm", 25, 0.25), ("m", 0.25, 0.25)])
def test_length_units_convert(tmp_path, unit, value, si):
    data = raw("kit-100mm")
    data["geometry"]["wheel_radius"] = {"value": value, "unit": unit, "source": "test"}
    p = write(tmp_path, data)
    assert load_robot(p).R_m == pytest.approx(si)


def test_other_units_convert(tmp_path):
    data = raw("kit-100mm")
    data["inertia"]["J_w33"] = {"value": 312.5, "unit": "kg cm^2", "source": "test"}
    data["inertia"]["m_w"] = {"value": 250, "unit": "g", "source": "test"}
    data["geometry"]["delta_1"] = {"value": math.pi / 4, "unit": "rad", "source": "test"}
    data["drive"]["control_rate"] = {"value": 2, "unit": "kHz", "source": "test"}
    r = load_robot(write(tmp_path, data))
    assert r.J_w33_kg_m2 == pytest.approx(0.03125)
    assert r.m_w_kg == pytest.approx(0.25)
    assert r.delta_rad[0] == pytest.approx(math.pi / 4)
    assert r.control_rate_hz == 2000
    mot = yaml.safe_load((PROFILE_DIR / "motors" / "maxon-dcmax16s.yaml").read_text())
    mot["nominal_speed"] = {"value": 4839.6, "unit": "rpm", "source": "test"}
    mp = tmp_path / "m.yaml"
    mp.write_text(yaml.safe_dump(mot))
    assert load_motor(mp).omega_n_rad_s == pytest.approx(4839.6 * 2 * math.pi / 60)


def test_explicit_wheel_positions_profile(tmp_path):
    data = raw("kit-100mm")
    ref = load_robot("kit-100mm")
    geo = {k: v for k, v in data["geometry"].items() if k not in ("l1", "l2", "d1", "d2")}
    for i in range(4):
        geo[f"a_{i + 1}"] = {"value": float(ref.a_m[i]) * 1000, "unit": "mm", "source": "test"}
        geo[f"b_{i + 1}"] = {"value": float(ref.b_m[i]), "unit": "m", "source": "test"}
    data["geometry"] = geo
    r = load_robot(write(tmp_path, data))
    np.testing.assert_allclose(r.K, ref.K, rtol=1e-12)


def write(tmp_path: Path, data, name="bad.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def mutate(section, key, value):
    def f(data):
        if value is None:
            del data[section][key]
        else:
            data[section][key] = value
    return f


@pytest.mark.parametrize("change,msg", [
    (mutate("geometry", "l1", None), r"bad.yaml: missing field geometry.l1"),
    (mutate("inertia", "m_w", {"value": 1, "unit": "furlong", "source": "x"}),
     r"bad.yaml: field inertia.m_w: unknown unit 'furlong' \(units for mass: kg, g\)"),
    (mutate("geometry", "d2", {"value": 1, "unit": "kg", "source": "x"}),
     r"bad.yaml: field geometry.d2: unit 'kg' is a mass, but geometry.d2 is a length"),
    (mutate("geometry", "d1", {"value": 1, "unit": "mm"}), r"bad.yaml: missing field geometry.d1.source"),
    (mutate("geometry", "d1", {"value": 1, "unit": "mm", "source": " "}),
     r"bad.yaml: field geometry.d1.source must be a non-empty text"),
    (mutate("geometry", "d1", {"value": "ten", "unit": "mm", "source": "x"}),
     r"bad.yaml: field geometry.d1.value = 'ten' is not a number"),
    (mutate("geometry", "d1", {"value": float("inf"), "unit": "mm", "source": "x"}),
     r"bad.yaml: field geometry.d1.value = inf is not finite"),
    (mutate("geometry", "d1", 5), r"bad.yaml: field geometry.d1 must be \{value, unit, source\}"),
    (mutate("geometry", "d1", {"value": 1, "unit": "mm", "source": "x", "tolerance": 2}),
     r"bad.yaml: field geometry.d1 has unknown keys \['tolerance'\]"),
    (mutate("drive", "encoder_counts_per_rev", {"value": 10.5, "unit": "count", "source": "x"}),
     r"bad.yaml: field drive.encoder_counts_per_rev.value = 10.5 must be a whole number"),
    (mutate("drive", "motor", "no-such-motor"),
     r"bad.yaml: field drive.motor: motor file for 'no-such-motor' not found"),
    (mutate("drive", "motor", None), r"bad.yaml: missing field drive.motor"),
    (mutate("geometry", "delta_3", {"value": 0, "unit": "deg", "source": "x"}),
     r"bad.yaml: wheel 3 roller angle delta_3 = 0 deg makes sin\(delta_3\) = 0"),
    (mutate("geometry", "wheel_radius", {"value": -5, "unit": "mm", "source": "x"}),
     r"bad.yaml: wheel radius R_m = -0.005 m must be > 0"),
    (mutate("inertia", "m_G", {"value": -1, "unit": "kg", "source": "x"}), r"bad.yaml: m_G_kg = -1.0 must be >= 0"),
    (mutate("geometry", "a_1", {"value": 1, "unit": "mm", "source": "x"}),
     r"bad.yaml: field geometry: give either l1, l2, d1, d2 or a_1..a_4, b_1..b_4, not both"),
])
def test_bad_robot_profiles_are_refused(tmp_path, change, msg):
    data = raw("kit-100mm")
    change(data)
    with pytest.raises(ProfileError, match=msg):
        load_robot(write(tmp_path, data))


def test_bad_files_are_refused(tmp_path):
    with pytest.raises(ProfileError, match=r"profile 'nonexistent' not found"):
        load_robot("nonexistent")
    p = tmp_path / "x.yaml"
    p.write_text("geometry: [1, 2\n")
    with pytest.raises(ProfileError, match=r"x.yaml: not valid YAML"):
        load_robot(p)
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ProfileError, match=r"x.yaml: top level must be a mapping"):
        load_robot(p)


def test_bad_motor_profile_is_refused(tmp_path):
    mot = yaml.safe_load((PROFILE_DIR / "motors" / "maxon-dcmax16s.yaml").read_text())
    mot["stall_torque"] = {"value": 3, "unit": "mN m", "source": "x"}
    (tmp_path / "motors").mkdir()
    (tmp_path / "motors" / "weak.yaml").write_text(yaml.safe_dump(mot))
    data = raw("kit-100mm")
    data["drive"]["motor"] = "weak"
    with pytest.raises(ProfileError, match=r"weak.yaml: motor maxon-dcmax16s: stall torque M_stall_n_m = 0.003 N m "
                                           r"must exceed the nominal torque"):
        load_robot(write(tmp_path, data))
    del mot["nominal_speed"]
    (tmp_path / "motors" / "weak.yaml").write_text(yaml.safe_dump(mot))
    with pytest.raises(ProfileError, match=r"weak.yaml: missing field nominal_speed"):
        load_robot(write(tmp_path, data))


def test_profile_records_its_motor_path():
    prof = load_robot_profile("kit-100mm")
    assert prof.motor_path.name == "maxon-dcmax16s.yaml"
    assert prof.values["drive.gear_ratio"] == prof.robot.gear_ratio
