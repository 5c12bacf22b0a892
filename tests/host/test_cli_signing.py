"""`mecanum params` and `mecanum run` with --signing-key-file against a SITL robot started with
a MAVLink 2 signing key (docs/protocol.md "Message signing"): the keyed host changes a
parameter, an unkeyed one is refused (reads stay open), and a bad key file is one sentence."""

from __future__ import annotations

import pytest

from mecanum.cli import run
from mecanum.sitl import SitlProcess

KEY = bytes(range(7, 39))


@pytest.fixture(scope="module")
def keyed_robot():
    with SitlProcess(speedup=1.0, extra_args=["--signing-key", KEY.hex()]) as s:
        yield s.address


def test_keyed_host_sets_and_unkeyed_host_is_refused(keyed_robot, tmp_path, capsys):
    key_file = tmp_path / "robot.key"
    key_file.write_text(KEY.hex() + "\n")
    assert run(["params", "set", "WDG_TIMEOUT_MS", "650", "--connect", keyed_robot,
                "--signing-key-file", str(key_file)]) == 0
    capsys.readouterr()
    # an unkeyed host may read (the allow-list) ...
    assert run(["params", "get", "WDG_TIMEOUT_MS", "--connect", keyed_robot]) == 0
    assert "650" in capsys.readouterr().out
    # ... but not change anything
    assert run(["params", "set", "WDG_TIMEOUT_MS", "700", "--connect", keyed_robot]) != 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has a MAVLink signing key" in err and "--signing-key-file" in err, err
    assert run(["params", "get", "WDG_TIMEOUT_MS", "--connect", keyed_robot,
                "--signing-key-file", str(key_file)]) == 0
    assert "650" in capsys.readouterr().out


@pytest.mark.parametrize("content, says", [
    ("abc\n", "must hold exactly 64 hex digits"),
    ("zz" * 32, "must hold exactly 64 hex digits"),
    (None, "cannot be read"),
])
def test_bad_key_files(tmp_path, capsys, content, says):
    key_file = tmp_path / "robot.key"
    if content is not None:
        key_file.write_text(content)
    for argv in (["params", "list", "--connect", "tcp:127.0.0.1:1"],
                 ["run", str(tmp_path / "t.json"), "--connect", "tcp:127.0.0.1:1"]):
        assert run(argv + ["--signing-key-file", str(key_file)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and says in err, err
