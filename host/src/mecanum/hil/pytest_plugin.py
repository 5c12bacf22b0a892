"""The ``--target`` option of the HIL tests (tests/hil/), for any conftest that pytest reads
before parsing the command line (the rootdir's, or one beside the paths given)::

    from mecanum.hil.pytest_plugin import pytest_addoption  # noqa: F401

Adding the option twice (two such conftests) is harmless. Without the option (a conftest that
pytest read too late), ``$MECANUM_HIL_TARGET`` names the target; the default is ``sitl``.
"""

from __future__ import annotations

import os

from .target import TARGET_HELP

__all__ = ["pytest_addoption", "target_spec"]


def pytest_addoption(parser) -> None:
    try:
        parser.addoption("--target", action="store", default=None, help=TARGET_HELP)
    except ValueError:  # already added by another conftest
        pass


def target_spec(config) -> str:
    """The target the run asked for: --target, else $MECANUM_HIL_TARGET, else sitl."""
    try:
        opt = config.getoption("--target")
    except ValueError:
        opt = None
    return opt or os.environ.get("MECANUM_HIL_TARGET") or "sitl"
