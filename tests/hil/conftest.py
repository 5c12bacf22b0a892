"""Fixtures of the HIL suite: the target (--target, docs/hil.md) and the client it takes (MAVLink
or CAN, Target.connect)."""

from __future__ import annotations

import pytest

from mecanum.hil.pytest_plugin import pytest_addoption, target_spec  # noqa: F401  (the option)
from mecanum.hil.target import parse_target
from mecanum.hil import TargetUnavailable


@pytest.fixture(scope="session")
def target_name(pytestconfig) -> str:
    return target_spec(pytestconfig)


def start_target(spec: str):
    """A started target, or a skip with the sentence saying what the machine lacks."""
    t = parse_target(spec)
    try:
        return t.start()
    except TargetUnavailable as exc:
        pytest.skip(str(exc))


@pytest.fixture
def robot(target_name):
    """(target, client): a fresh robot per test on the chosen target, and the target's client on
    it (mecanum.sitl.MavClient, or mecanum.link.canclient.CanClient on sitl-can and can:)."""
    t = start_target(target_name)
    try:
        c = t.connect()
    except BaseException:
        t.stop()
        raise
    try:
        yield t, c
    finally:
        c.close()
        t.stop()
