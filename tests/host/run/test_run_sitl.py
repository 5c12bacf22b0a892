"""``mecanum run`` against SITL in lockstep, in-process through cli_run's functions."""

from __future__ import annotations

import json

import pytest

from mecanum.cli_run import cmd_run
from mecanum.run import RunError, execute_run, read_table
from mecanum.sitl import SitlProcess, find_free_port

from run_helpers import needs_sitl, read_tlog, run_parser


def _run(argv):
    args = run_parser().parse_args(argv)
    return args.func(args)


def test_run_writes_a_complete_run_directory(tmp_path, traj_file, capsys):
    needs_sitl()
    out = tmp_path / "run"
    with SitlProcess(lockstep=True) as s:
        assert _run(["run", str(traj_file), "--connect", s.address, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "protocol matches" in text and "records accepted" in text and str(out) in text
    s = json.loads((out / "summary.json").read_text())
    traj = json.loads(traj_file.read_text())
    assert s["complete"] is True and s["outcome"] == "completed"
    assert s["duration_s"] == pytest.approx(traj["duration_s"], abs=0.021)
    assert s["tracking_samples"] > 0.9 * 50 * traj["duration_s"]
    assert s["tracking_error_max_m"] <= 0.03
    assert s["faults_latched"] == []
    assert s["sum_u2_dt_v2s"] > 0
    # the log holds the whole conversation, both ways, and matches the tables
    log = read_tlog(out / "run.tlog")
    names = [n for _, n, _ in log]
    assert "BAD_DATA" not in names
    for sent in ("MEC_COMMAND", "PARAM_REQUEST_LIST", "MEC_TRAJ_BEGIN", "MEC_TRAJ_SEGMENT", "MEC_TRAJ_END"):
        assert sent in names, sent
    assert names.count("MEC_TRAJ_SEGMENT") >= len(traj["segments"]) + 1
    pose = read_table(out / "csv" / "MEC_POSE.csv")
    assert names.count("MEC_POSE") == len(pose["x_mm [mm]"])
    assert [f["x_mm"] for _, n, f in log if n == "MEC_POSE"] == list(pose["x_mm [mm]"].astype(int))
    assert json.loads((out / "trajectory.json").read_text()) == traj
    params = json.loads((out / "params.json").read_text())
    assert "WDG_TIMEOUT_MS" in params and len(params) > 10
    for name in ("path", "wheel_rates", "voltages", "tracking_error"):
        assert (out / "plots" / f"{name}.png").stat().st_size > 1000, name


def test_nothing_listening_is_one_sentence_and_exit_2(tmp_path, traj_file, capsys):
    port = find_free_port()
    assert _run(["run", str(traj_file), "--connect", f"tcp:127.0.0.1:{port}", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mecanum run: no robot answers at tcp:127.0.0.1:{port}")


def test_bad_inputs_are_refused(tmp_path, traj_file):
    with pytest.raises(ValueError, match="not found"):
        execute_run("tcp:127.0.0.1:1", tmp_path / "missing.json", tmp_path)
    with pytest.raises(RunError, match="telemetry_hz"):
        execute_run("tcp:127.0.0.1:1", traj_file, tmp_path, telemetry_hz=0)
    with pytest.raises(RunError, match="tcp:HOST:PORT"):
        execute_run("tcp:localhost", traj_file, tmp_path)


def test_another_protocol_is_refused_with_what_to_upgrade(tmp_path, traj_file):
    needs_sitl()
    from mecanum.link import definitions

    with SitlProcess(lockstep=True) as s:
        with pytest.raises(RunError) as exc:
            execute_run(s.address, traj_file, tmp_path, print_fn=lambda line: None,
                        host_hash32=definitions.protocol_hash32() ^ 1)
    msg = str(exc.value)
    assert "upgrade" in msg and msg.count(". ") == 0 and "\n" not in msg
    log = read_tlog(tmp_path / "run.tlog")
    assert not any(n == "MEC_TRAJ_BEGIN" for _, n, _ in log)  # refused before anything moved


def test_ctrl_c_stops_the_robot_and_closes_the_log(tmp_path, traj_file, monkeypatch, capsys):
    """A Ctrl-C while following (raised from the first status line) tells the robot to stop."""
    needs_sitl()
    import mecanum.cli_run as cli_run

    def printer():
        def p(line):
            if line.startswith("\rt "):
                raise KeyboardInterrupt
        return p

    monkeypatch.setattr(cli_run, "_printer", printer)
    out = tmp_path / "run"
    with SitlProcess(speedup=1.0) as s:
        assert cmd_run(run_parser().parse_args(["run", str(traj_file), "--connect", s.address,
                                                "--out", str(out)])) == 130
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is True and s["outcome"] == "interrupted"
    stop = [f for _, n, f in read_tlog(out / "run.tlog") if n == "MEC_COMMAND" and f["command"] == 6]
    assert stop, "no MEC_CMD_STOP sent"
    acks = read_table(out / "csv" / "MEC_COMMAND_ACK.csv")
    assert 6.0 in list(acks["command"])
