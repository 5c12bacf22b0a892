"""Fixtures of the run tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def traj_file(tmp_path_factory):
    """A short figure-eight for the kit robot, made and written by the trajectory tools."""
    from mecanum import traj as T
    from mecanum.demo import make_figure_eight

    tf, _ = make_figure_eight("kit-100mm", 3.0, width_m=0.6, height_m=0.3, ramp_s=0.5)
    p = tmp_path_factory.mktemp("traj") / "f8.json"
    T.write(p, tf)
    return p
