"""The command line, exercised in-process through mecanum.cli.run."""

import json

from mecanum.cli import run


def test_demo_writes_run_directory_and_follows_reference(tmp_path, capsys):
    out = tmp_path / "demo"
    assert run(["demo", "--out", str(out), "--duration", "4"]) == 0
    for name in ("run.csv", "demo.png", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    # Open loop with minimum-energy voltages: the path is the reference up to integration error.
    assert summary["position_error_max_m"] < 1e-6
    assert summary["heading_error_max_rad"] < 1e-6
    # The null-space squeeze moves the robot the same way but costs more.
    assert summary["naive_sum_u2_dt_v2s"] > summary["sum_u2_dt_v2s"]
    assert str(out) in capsys.readouterr().out


def test_demo_unknown_profile_is_one_sentence_and_exit_2(tmp_path, capsys):
    assert run(["demo", "--out", str(tmp_path), "--profile", "no-such-robot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no-such-robot" in err[0]


def test_demo_refuses_non_positive_duration(tmp_path, capsys):
    assert run(["demo", "--out", str(tmp_path), "--duration", "0"]) == 2
    assert "duration" in capsys.readouterr().err


def test_profiles_lists_shipped_profiles(capsys):
    assert run(["profiles"]) == 0
    names = capsys.readouterr().out.split()
    assert "kit-100mm" in names and "thesis-sim" in names


def test_firmware_flash_without_tool_or_probe_is_one_clear_error(tmp_path, capsys, monkeypatch):
    """No flashing tool on PATH: exit 2, and the message shows the exact command it would run."""
    import pytest

    import mecanum.image as image

    from pathlib import Path

    elf = Path(__file__).resolve().parents[2] / "build" / "stm32f4" / "robot" / "mec_robot.elf"
    if not elf.exists():  # make test builds it first (PY_TEST_PREREQS); a bare pytest may not
        pytest.skip(f"{elf} not built: run make firmware")
    monkeypatch.setattr(image.shutil, "which", lambda name: None)
    assert run(["firmware", "flash", str(elf)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mecanum firmware: no flashing tool installed")
    assert f"pyocd flash --target stm32f405rg {elf}" in err


def test_firmware_info_refuses_a_file_that_is_not_an_image(tmp_path, capsys):
    bogus = tmp_path / "bogus.bin"
    bogus.write_bytes(b"\x00" * 1024)
    assert run(["firmware", "info", str(bogus)]) == 2
    assert "mecanum firmware:" in capsys.readouterr().err
