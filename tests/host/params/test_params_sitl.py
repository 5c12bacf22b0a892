"""``mecanum params`` and mecanum.params against SITL: the standard parameter protocol, every
parameter of both firmware tables, refusals with the robot's reason, files saved, loaded and
compared, and the failures a user meets, each one sentence on stderr with exit code 2."""

from __future__ import annotations

import pytest
import yaml

from mecanum.cli import run
from mecanum.link import definitions
from mecanum.params import ParamClient, ParamRefused, ParamsError, param_specs
from mecanum.sitl import MavClient, find_free_port


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_request_list_yields_every_parameter_with_its_count_and_index(sitl):
    """PARAM_REQUEST_LIST, read raw: one PARAM_VALUE per parameter of both tables, in index
    order, each with the total count: what MAVProxy and QGroundControl rely on."""
    specs = list(param_specs().values())
    c = MavClient(sitl.address)
    try:
        c.conn.mav.param_request_list_send(1, 1)
        got = []
        while len(got) < len(specs):
            r = c.recv("PARAM_VALUE", 2.0)
            assert r is not None, f"list stopped after {len(got)} of {len(specs)}"
            got.append(r[1])
        assert c.recv("PARAM_VALUE", 0.3) is None  # nothing more
    finally:
        c.close()
    assert [(f["param_id"], f["param_index"], f["param_count"], f["param_type"]) for f in got] == \
        [(s.name, s.index, len(specs), 6) for s in specs]
    # the robot's defaults are the table's (SITL without a profile runs the table's defaults)
    assert [f["param_value"] for f in got] == [float(s.default) for s in specs]
    assert {s.table for s in specs} == {"robot", "application"}


def test_client_lists_gets_and_sets_with_read_back(sitl):
    with ParamClient(sitl.address) as p:
        values = p.list()
        assert list(values) == list(param_specs())
        assert p.get("WDG_TIMEOUT_MS") == values["WDG_TIMEOUT_MS"] == 500
        assert p.set("WDG_TIMEOUT_MS", 1234) == 1234
        assert p.get("WDG_TIMEOUT_MS") == 1234
        assert p.set("ROLLER1_MDEG", 44000) == 44000           # a robot (core) parameter
        with pytest.raises(ParamRefused) as exc:
            p.set("WDG_TIMEOUT_MS", 5)
        assert exc.value.code == 303 and exc.value.kept == 1234
        assert p.get("WDG_TIMEOUT_MS") == 1234
        with pytest.raises(ParamsError, match="unknown parameter WDG_TIMEOUT"):
            p.get("WDG_TIMEOUT")
        with pytest.raises(ParamsError, match="cannot travel exactly"):
            p.set("J_BODY_GCM2", 2**24 + 1)
        with pytest.raises(ParamsError, match="name must be"):
            p.get("X" * 17)
        with pytest.raises(ParamsError, match="must be an integer"):
            p.set("WDG_TIMEOUT_MS", 1.5)


def test_cli_set_and_get(sitl, capsys):
    a = ["--connect", sitl.address]
    assert run(["params", "set", "TLM_HB_HZ", "5", *a]) == 0
    assert capsys.readouterr().out.strip() == "TLM_HB_HZ = 5 (was 2)"
    assert run(["params", "get", "TLM_HB_HZ", *a]) == 0
    assert capsys.readouterr().out.strip() == "5"
    assert run(["params", "list", *a]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == f"{len(param_specs())} parameters"
    row = next(line for line in out if line.startswith("WHEEL_R_UM "))
    assert row.split() == ["WHEEL_R_UM", "10000", "um", "[2000,", "1000000]"]


@pytest.mark.parametrize("argv, expected", [
    (["set", "WDG_TIMEOUT_MS", "5"],
     "the robot refused WDG_TIMEOUT_MS = 5 and keeps 500: MEC_ERROR_PARAM_RANGE"),
    (["set", "ROLLER1_MDEG", "0"],
     "the robot refused ROLLER1_MDEG = 0 and keeps 45000: MEC_ERROR_GEOM_ROLLER_ANGLE"),
    (["set", "WDG_TIMEOUT", "300"], "unknown parameter WDG_TIMEOUT: the robot answers MEC_ERROR_PARAM_NAME"),
    (["get", "NO_SUCH_PARAM"], "unknown parameter NO_SUCH_PARAM"),
    (["set", "WDG_TIMEOUT_MS", "3e2"], "VALUE must be an integer"),
])
def test_cli_refusals_are_one_sentence(sitl, capsys, argv, expected):
    assert run(["params", *argv, "--connect", sitl.address]) == 2
    line = _one_line(capsys)
    assert line.startswith("mecanum params: " + expected), line


def test_nothing_listening_is_one_sentence(capsys):
    port = find_free_port()
    assert run(["params", "list", "--connect", f"tcp:127.0.0.1:{port}"]) == 2
    assert _one_line(capsys).startswith(f"mecanum params: no robot answers at tcp:127.0.0.1:{port}: "
                                        "nothing accepts connections there")


def test_another_protocol_is_refused_with_what_to_upgrade(sitl, capsys, monkeypatch):
    real = definitions.protocol_hash32()
    monkeypatch.setattr(definitions, "protocol_hash32", lambda *a: real ^ 1)
    assert run(["params", "list", "--connect", sitl.address]) == 2
    line = _one_line(capsys)
    assert f"speaks protocol {real:08x}, this host speaks {real ^ 1:08x}" in line and "upgrade" in line


def test_save_diff_load_round_trip(sitl, tmp_path, capsys, monkeypatch):
    a = ["--connect", sitl.address]
    f = tmp_path / "robot.yaml"
    assert run(["params", "save", str(f), *a]) == 0
    doc = yaml.safe_load(f.read_text())["parameters"]
    specs = param_specs()
    assert [e["name"] for e in doc] == list(specs)
    for e in doc:
        s = specs[e["name"]]
        assert (e["value"], e["unit"], e["range"]) == (s.default, s.unit, [s.min, s.max])
    assert run(["params", "diff", str(f), *a]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"0 differences between {f} and the robot"
    # two changes, one of which needs the other first (nominal torque must stay below stall)
    for e in doc:
        if e["name"] == "MOT_M_NOM_UNM":
            e["value"] = 12000
        if e["name"] == "MOT_M_STALL_UNM":
            e["value"] = 20000
        if e["name"] == "TLM_WHEEL_HZ":
            e["value"] = 10
    f.write_text(yaml.safe_dump({"parameters": doc}, sort_keys=False))
    assert run(["params", "diff", str(f), *a]) == 1
    assert capsys.readouterr().out.splitlines() == [
        "MOT_M_STALL_UNM: file 20000, robot 10500", "MOT_M_NOM_UNM: file 12000, robot 4040",
        "TLM_WHEEL_HZ: file 10, robot 20", f"3 differences between {f} and the robot"]
    sent = []
    real_set = ParamClient.set
    monkeypatch.setattr(ParamClient, "set", lambda self, n, v: sent.append((n, v)) or real_set(self, n, v))
    assert run(["params", "load", str(f), *a]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == f"set 3 parameters, {len(specs) - 3} already equal"
    assert sent == [("MOT_M_STALL_UNM", 20000), ("MOT_M_NOM_UNM", 12000), ("TLM_WHEEL_HZ", 10)]
    assert run(["params", "diff", str(f), *a]) == 0
    capsys.readouterr()
    # a partial file: diff names what it lacks; a set the geometry refuses until a later entry
    # is in is retried after it (nominal torque must stay below the stall torque)
    part = tmp_path / "part.yaml"
    part.write_text("parameters:\n- {name: MOT_M_NOM_UNM, value: 25000}\n"
                    "- {name: MOT_M_STALL_UNM, value: 30000}\n")
    assert run(["params", "diff", str(part), *a]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[:2] == ["MOT_M_NOM_UNM: file 25000, robot 12000", "MOT_M_STALL_UNM: file 30000, robot 20000"]
    assert out[-1] == f"{len(specs)} differences between {part} and the robot"
    assert "TLM_WHEEL_HZ: robot 10, not in the file" in out
    sent.clear()
    assert run(["params", "load", str(part), *a]) == 0
    assert sent == [("MOT_M_NOM_UNM", 25000), ("MOT_M_STALL_UNM", 30000), ("MOT_M_NOM_UNM", 25000)]
    assert capsys.readouterr().out.splitlines()[-1] == "set 2 parameters, 0 already equal"
    with ParamClient(sitl.address) as p:
        assert (p.get("MOT_M_NOM_UNM"), p.get("MOT_M_STALL_UNM")) == (25000, 30000)


def test_load_refuses_the_whole_file_before_sending_anything(sitl, tmp_path, capsys, monkeypatch):
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump({"parameters": [
        {"name": "TLM_HB_HZ", "value": 7},                               # fine on its own
        {"name": "WDG_TIMEOUT_MS", "value": 70000},                      # above 60000
        {"name": "NO_SUCH_PARAM", "value": 1},
        {"name": "WHEEL_R_UM", "value": 10000, "unit": "mm"},            # another unit
        {"name": "SUPPLY_MV", "value": "12 V"},
    ]}, sort_keys=False))
    sent = []
    monkeypatch.setattr(ParamClient, "set", lambda self, n, v: sent.append((n, v)))
    assert run(["params", "load", str(f), "--connect", sitl.address]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"mecanum params: {f}: 4 bad entries, nothing was sent: ")
    for part in ("entry 2 (WDG_TIMEOUT_MS): 70000 is outside the range [10, 60000] ms",
                 "entry 3 (NO_SUCH_PARAM): the robot has no such parameter",
                 "entry 4 (WHEEL_R_UM): unit 'mm' but the robot's is 'um'",
                 "entry 5 (SUPPLY_MV): value must be an integer, got '12 V'"):
        assert part in line
    assert sent == []
    with ParamClient(sitl.address) as p:
        assert p.get("TLM_HB_HZ") == 2
