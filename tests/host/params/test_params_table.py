"""The host's parameter table (read from the firmware sources) and parameter files, without a
robot: every row of both C tables, in order; file errors named by file, line and entry."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import pytest

from mecanum.cli import run
from mecanum.params import ParamFileError, ParamsError, check_entries, float_carries, param_specs, read_file
from mecanum.params.table import firmware_dir

FW = Path(__file__).resolve().parents[3] / "firmware"


def test_table_has_every_row_of_both_firmware_tables_in_index_order():
    specs = list(param_specs().values())
    core_rows = re.findall(r'MEC_PARAM_ROW\((\d+)u, "(\w+)"', (FW / "core" / "src" / "mec_params.c").read_text())
    app_count = int(re.search(r"MEC_APP_PARAM_COUNT = (\d+)", (FW / "app" / "mec_app.h").read_text()).group(1))
    assert len(core_rows) > 10 and app_count > 10
    assert len(specs) == len(core_rows) + app_count
    assert [(s.index, s.name) for s in specs[: len(core_rows)]] == [(int(i), n) for i, n in core_rows]
    assert [s.index for s in specs] == list(range(len(specs)))
    assert all(s.table == "application" for s in specs[len(core_rows):])
    for s in specs:
        assert s.min <= s.default <= s.max, s
        assert s.unit and len(s.name) <= 16, s
    # symbolic limits resolved from the headers (MEC_GEOM_POS_MAX_UM = 5 m, INT32_MAX)
    by = param_specs()
    assert (by["WHEEL1_X_UM"].min, by["WHEEL1_X_UM"].max) == (-5_000_000, 5_000_000)
    assert by["J_BODY_GCM2"].max == 2**31 - 1
    assert (by["START_TOL_MM"].unit, by["START_TOL_MRAD"].unit, by["TLM_POSE_HZ"].unit) == ("mm", "mrad", "Hz")


def test_firmware_sources_missing_is_one_sentence(tmp_path, monkeypatch):
    monkeypatch.setenv("MECANUM_FIRMWARE_DIR", str(tmp_path))
    with pytest.raises(ParamsError, match="MECANUM_FIRMWARE_DIR"):
        param_specs()
    assert firmware_dir() == tmp_path


def test_float_carries_agrees_with_ieee754_singles():
    for v in (0, 1, -1, 2**24, -(2**24), 2**24 + 2, 2**31 - 128, -(2**31)):
        assert float_carries(v), v
    for v in (2**24 + 1, 2**31 - 1, -(2**24) - 1, 123456789):
        assert not float_carries(v), v
        assert struct.unpack("<f", struct.pack("<f", float(v)))[0] != v


@pytest.mark.parametrize("text, expected", [
    ("parameters: [ {name: A, value: 1\n", "does not parse as YAML at line 2"),
    ("- 1\n- 2\n", "is not a parameter file: it needs a top-level 'parameters' list"),
    ("parameters:\n- {name: A}\n", "entry 1 must be a mapping with 'name' and 'value'"),
    ("parameters:\n- {name: 3, value: 1}\n", "entry 1: name must be a string"),
    ("parameters:\n- {name: A, value: 1}\n- {name: A, value: 2}\n", "entry 2: A appears twice"),
    ("parameters:\n- {name: A, value: 1, colour: red}\n", "entry 1 (A): unknown keys ['colour']"),
])
def test_bad_files_are_named_with_the_entry(tmp_path, text, expected):
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(ParamFileError) as exc:
        read_file(f)
    assert expected in str(exc.value) and str(f) in str(exc.value)


def test_load_and_diff_of_a_file_that_does_not_parse_fail_before_connecting(tmp_path, capsys):
    f = tmp_path / "p.yaml"
    f.write_text("parameters: [\n")
    for action in ("load", "diff"):
        # no robot at this address: the file's error must come first
        assert run(["params", action, str(f), "--connect", "tcp:127.0.0.1:1"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "does not parse as YAML" in err[0], err
    assert run(["params", "load", str(tmp_path / "missing.yaml"), "--connect", "tcp:127.0.0.1:1"]) == 2
    assert "not found" in capsys.readouterr().err


def test_entries_are_checked_against_robot_and_table():
    robot = {"J_BODY_GCM2": 80000, "TLM_HB_HZ": 2}
    entries = {"J_BODY_GCM2": {"value": 2**24 + 1, "entry": 1}, "TLM_HB_HZ": {"value": True, "entry": 2}}
    with pytest.raises(ParamFileError) as exc:
        check_entries("f.yaml", entries, robot)
    msg = str(exc.value)
    assert "2 bad entries" in msg and "cannot travel exactly" in msg and "must be an integer, got True" in msg
    assert check_entries("f.yaml", {"TLM_HB_HZ": {"value": 9, "entry": 1, "unit": "Hz"}}, robot) == {"TLM_HB_HZ": 9}


def test_a_robot_that_accepts_but_never_answers_is_one_sentence():
    import socket
    import threading

    from mecanum.params import ParamClient

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    port = srv.getsockname()[1]
    held = []
    threading.Thread(target=lambda: [held.append(srv.accept()) for _ in range(3)], daemon=True).start()
    try:
        with pytest.raises(ParamsError) as exc:
            ParamClient(f"tcp:127.0.0.1:{port}", timeout_s=0.1, retries=1)
        assert str(exc.value).startswith(f"no robot answers at tcp:127.0.0.1:{port}: it accepts connections "
                                         "but sends no MEC_IDENTITY within 0.")
        assert str(exc.value).endswith(" s (3 requests)")
    finally:
        srv.close()
        for conn, _ in held:
            conn.close()


def test_client_arguments_are_checked():
    from mecanum.params import ParamClient

    for kwargs, word in (({"address": ""}, "address"), ({"address": "tcp:127.0.0.1:1", "timeout_s": 0}, "timeout_s"),
                         ({"address": "tcp:127.0.0.1:1", "retries": -1}, "retries"),
                         ({"address": "tcp:localhost"}, "tcp:HOST:PORT")):
        with pytest.raises(ParamsError, match=word):
            ParamClient(**kwargs)
