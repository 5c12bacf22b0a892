"""Options for every test under tests/: the HIL suite's --target (tests/hil, docs/hil.md).

pytest reads command-line options only from the conftest files it loads before collection, so
the option is registered here, at the top of the test tree, for `pytest tests --target qemu`.
"""
from mecanum.hil.pytest_plugin import pytest_addoption  # noqa: F401
