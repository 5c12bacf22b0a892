"""The host side of the cross-checks itself: cdef generation, conversions, parameters, vectors."""

from __future__ import annotations

import math
from pathlib import Path

import cffi
import numpy as np
import pytest

from fwcross import CORE, FFI, LIB, profile_params
from mecanum.fw import _cdef, vectors
from mecanum.fw import core as fwcore
from mecanum.fw import params as fwp
from mecanum.fw import q
from mecanum.profiles import load_robot


def test_missing_library_says_how_to_build_it(tmp_path):
    with pytest.raises(fwcore.CoreLibraryMissing, match="make fw-lib"):
        fwcore.load(tmp_path / "libmeccore.so")


def test_clean_for_cffi_drops_what_cffi_cannot_parse(tmp_path):
    inc = tmp_path / "inc"
    (inc / "mecanum").mkdir(parents=True)
    (inc / "mecanum" / "a.h").write_text(
        "#include <stdint.h>\n#include <stdbool.h>\n"
        "#define A_SHIFT 16\n#define A_ONE ((int32_t)1 << A_SHIFT)\n#define A_ALL ((uint32_t)-1)\n"
        "typedef struct { int32_t k[4][3]; bool ok; } a_t;\n"
        "enum a_err { A_OK = 0, A_BAD = -(1 << 3) };\n"
        "_Static_assert(sizeof(a_t) == 52, \"size\");\n"
        "static inline int32_t a_mul(int32_t x, int32_t y) { if (x) { return x * y; } return 0; }\n"
        "static const int32_t a_tab[3] = {1, 2, 3};\n"
        "int32_t a_set(a_t *restrict p) __attribute__((warn_unused_result));\n")
    text = _cdef.header_cdef(inc)
    assert "a_mul" not in text and "_Static_assert" not in text and "__attribute__" not in text
    ffi = cffi.FFI()
    ffi.cdef(text)
    assert ffi.sizeof("a_t") == 52
    assert ffi.typeof("enum a_err").relements["A_BAD"] == -8
    assert _cdef.header_macros(inc) == {"A_SHIFT": 16, "A_ONE": 65536, "A_ALL": 2**32 - 1}


def test_the_binding_sees_the_headers_layout():
    # Sizes the headers state in prose, and the enum constants, come through the binding.
    assert FFI.sizeof("mec_traj_segment_t") == 40
    assert FFI.sizeof("mec_robot_params_t") == 4 * LIB.MEC_PARAM_COUNT
    assert LIB.MEC_OK == 0 and LIB.MEC_ERR_GEOM_RANK == -202
    assert CORE.const("MEC_PARAM_COUNT") == LIB.MEC_PARAM_COUNT
    with pytest.raises(KeyError):
        CORE.const("MEC_NO_SUCH_CONSTANT")


def test_q_conversions_round_and_refuse_out_of_range():
    vel = q.fmt("vel")
    assert vel.frac_bits == LIB.MEC_FRAC_VEL and vel.bits == 32
    assert q.fmt("pos").bits == 64 and q.fmt("pos").frac_bits == LIB.MEC_FRAC_POS
    assert q.to_q(1.5, "vel") == 3 * 2**23
    assert q.from_q(3 * 2**23, "vel") == 1.5
    arr = q.to_q(np.array([0.25, -0.5]), "rate")
    assert arr.dtype == np.int64 and list(arr) == [2**14, -(2**15)]
    with pytest.raises(q.QRangeError, match="speed_m_s"):
        q.to_q(200.0, "vel", what="speed_m_s")
    with pytest.raises(ValueError, match="not finite"):
        q.to_q(math.nan, "rate")
    with pytest.raises(ValueError, match="unknown fixed-point format"):
        q.fmt("furlongs")
    assert q.rad_to_bangle(-math.pi / 2) == 3 * 2**30
    assert q.rad_to_bangle(5 * math.pi) == 2**31
    assert q.bangle_to_rad(2**31) == -math.pi


@pytest.mark.parametrize("name", ["kit-100mm", "thesis-sim"])
def test_robot_to_params_round_trip(name):
    robot = load_robot(name)
    params = fwp.robot_to_params(CORE, robot)
    back = fwp.params_to_robot(CORE, params)
    np.testing.assert_allclose(back.K, robot.K, rtol=1e-9)
    assert back.cu_n_m_per_v == pytest.approx(robot.cu_n_m_per_v, rel=1e-9)
    assert back.cv_n_m_s_per_rad == pytest.approx(robot.cv_n_m_s_per_rad, rel=1e-9)
    assert back.I_z_kg_m2 == pytest.approx(robot.I_z_kg_m2, rel=1e-9)
    # Values the profile does not hold take the table's defaults.
    defaults = fwp.default_params(CORE)
    for field in ("rate_kp_uv_per_rad_s", "rate_ki_uv_per_rad", "slip_threshold_mrad_s"):
        assert params[field] == defaults[field]
    by_name = fwp.params_by_name(CORE, params)
    assert list(by_name) == [r.name for r in fwp.param_table(CORE)]


def test_robot_outside_a_parameter_range_is_refused_by_name():
    big = load_robot("kit-100mm").replace(R_m=2.0)
    with pytest.raises(fwp.ParamError, match="WHEEL_R_UM"):
        fwp.robot_to_params(CORE, big)
    with pytest.raises(fwp.ParamError, match="unknown parameter field"):
        fwp.robot_to_params(CORE, load_robot("kit-100mm"), no_such_field=1)
    with pytest.raises(fwp.GeometryRefused) as exc:
        fwp.compute_geometry(CORE, profile_params("thesis-sim"))
    assert exc.value.code == LIB.MEC_ERR_GEOM_CONDITION and "MEC_ERR_GEOM_CONDITION" in str(exc.value)


def _parse_sections(text: str) -> list[tuple[str, int]]:
    out = []
    for line in text.splitlines():
        tok = line.split()
        if tok and tok[0] in ("ROBOT", "IK", "FK", "FF", "SAT", "TRAJ", "EVAL", "ODOM"):
            out.append((tok[0], int(tok[-1])))
    return out


def test_vectors_are_reproducible_and_well_formed():
    a = vectors.kinematics_vectors(CORE, n=20)
    assert a == vectors.kinematics_vectors(CORE, n=20)
    lines = a.splitlines()
    assert lines[0] == "MECVEC 1 kinematics" and lines[-1] == "END"
    secs = _parse_sections(a)
    assert [s for s, _ in secs].count("ROBOT") == 4
    assert all(n == 20 for s, n in secs if s in ("IK", "FK"))
    # Every IK record: 3 integers, 4 expected rates, 1 tolerance.
    ik = lines.index("IK 20")
    assert all(len(lines[ik + 1 + k].split()) == 8 for k in range(20))
    t = vectors.traj_vectors(CORE, n_traj=2, n_eval=5)
    assert t == vectors.traj_vectors(CORE, n_traj=2, n_eval=5)
    assert [s for s, _ in _parse_sections(t)] == ["TRAJ", "EVAL", "TRAJ", "EVAL"]


def test_vector_cli_writes_the_files(tmp_path: Path, monkeypatch):
    # The command line end to end, on small counts (the full set is made by `make vectors`).
    monkeypatch.setattr(vectors, "kinematics_vectors", lambda core: "MECVEC 1 kinematics\nEND\n")
    monkeypatch.setattr(vectors, "alloc_vectors", lambda core: "MECVEC 1 alloc\nEND\n")
    monkeypatch.setattr(vectors, "odometry_vectors", lambda core: "MECVEC 1 odometry\nEND\n")
    monkeypatch.setattr(vectors, "traj_vectors", lambda core: "MECVEC 1 traj\nEND\n")
    assert vectors.main(["--out", str(tmp_path / "v")]) == 0
    assert sorted(p.name for p in (tmp_path / "v").iterdir()) == [
        "alloc.vec", "kinematics.vec", "odometry.vec", "traj.vec"]


def test_every_declared_function_is_in_the_library():
    """Each function of the public headers is exported by the host build (a declaration
    without a definition would be a promise the core does not keep)."""
    import pycparser
    from pycparser import c_ast

    text = _cdef.header_cdef()
    # pycparser needs the fixed-width types that cffi knows natively.
    prelude = "".join(f"typedef int {t};\n" for t in (
        "int8_t", "int16_t", "int32_t", "int64_t", "uint8_t", "uint16_t", "uint32_t", "uint64_t",
        "size_t", "bool"))
    ast = pycparser.CParser().parse(prelude + text)
    names = [n.name for n in ast.ext
             if isinstance(n, c_ast.Decl) and isinstance(n.type, c_ast.FuncDecl)]
    assert len(names) > 50
    missing = [n for n in names if not _has_symbol(n)]
    assert not missing, f"declared in the headers but not in {fwcore.library_path()}: {missing}"


def _has_symbol(name: str) -> bool:
    try:
        getattr(LIB, name)
    except AttributeError:
        return False
    return True
