"""The command line, exercised in-process through mecanum.cli.run."""

from mecanum.cli import run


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
