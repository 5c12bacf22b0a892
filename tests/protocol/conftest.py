"""Fixtures of the protocol tests (helpers live in proto_support.py)."""

from __future__ import annotations

import pytest

from proto_support import make_echo


@pytest.fixture(scope="session")
def echo():
    return make_echo()
