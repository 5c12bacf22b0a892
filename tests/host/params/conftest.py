"""Fixtures of the parameter tests: a SITL process in real time (parameters are set while the
robot stands still, so no lockstep is needed)."""

from __future__ import annotations

import pytest

from mecanum.sitl import SitlProcess, binary_path


@pytest.fixture
def sitl():
    if not binary_path().is_file():  # make test builds it first (PY_TEST_PREREQS has sitl-bin)
        pytest.skip(f"{binary_path()} not built: run make sitl-bin")
    with SitlProcess(speedup=1.0) as s:
        yield s
