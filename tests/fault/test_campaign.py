"""The upload fault campaign, 100 sessions (``make fault-campaign`` runs 1,000): randomised
trajectories over a link with random drop, corruption, duplication, reordering, delay, cuts and
records changed before framing (valid MAVLink checksum, wrong content), seeded. Every session
must be verified correct (the robot's READY copy has the host's count and CRC-32) or cleanly
refused (a documented MEC_ERROR, nothing READY on the robot)."""

from __future__ import annotations

import json

import pytest

from mecanum.sitl.faults import FaultError, campaign, figures, main, random_trajectory


def test_campaign_every_session_verified_or_refused():
    res = campaign(100, seed=1)
    assert len(res.sessions) == 100
    assert not res.failures, [(s.index, s.outcome, s.error) for s in res.failures]
    counts = res.counts()
    assert counts["verified"] >= 50 and counts["refused"] >= 1
    # Both transports, and uploads verified over each.
    assert {s.transport for s in res.sessions if s.outcome == "verified"} == {"mavlink", "can"}
    # Infeasible trajectories are refused by the robot's segment check, never accepted.
    assert all(s.outcome.startswith("refused") for s in res.sessions if not s.feasible)
    assert any(s.error in (400, 401) for s in res.sessions if not s.feasible)
    # Records damaged before framing got through the link's checksum and were caught by the CRC-32.
    assert sum(s.crc_restarts for s in res.sessions) > 0
    # The link was damaged: far more record transmissions than records.
    assert sum(s.records_sent for s in res.sessions) > 1.5 * sum(s.segments + 1 for s in res.sessions)
    assert res.wall_s < 60


def test_campaign_is_repeatable_and_writes_figures(tmp_path, capsys):
    a = campaign(5, seed=3)
    b = campaign(5, seed=3)
    assert [(s.outcome, s.error, s.records_sent) for s in a.sessions] == \
           [(s.outcome, s.error, s.records_sent) for s in b.sessions]
    out = tmp_path / "faults.json"
    assert main(["--sessions", "3", "--seed", "2", "--out", str(out)]) == 0
    figs = json.loads(out.read_text())
    assert all(set(f) == {"name", "value", "unit", "command"} for f in figs)
    assert figs[0]["value"] == 3
    assert figures(a, "x")[0]["value"] == 5


def test_random_trajectories_are_exact_and_seeded():
    import random

    recs, feasible = random_trajectory(random.Random(5))
    assert recs[0]["duration_us"] == 0 and len(recs) >= 2
    assert random_trajectory(random.Random(5)) == (recs, feasible)


def test_campaign_refuses_bad_arguments():
    with pytest.raises(FaultError, match="sessions"):
        campaign(0)
    with pytest.raises(FaultError, match="seed"):
        campaign(1, seed="x")


def test_campaign_without_its_robot_program_says_how_to_build_it(tmp_path):
    with pytest.raises(FaultError, match="is missing: build it with `make proto-robot`"):
        campaign(1, robot_path=tmp_path / "mec_link_robot")


def test_campaign_robot_program_that_dies_is_a_fault(tmp_path):
    dead = tmp_path / "mec_link_robot"
    dead.write_text("#!/bin/sh\nexit 3\n")
    dead.chmod(0o755)
    with pytest.raises(FaultError, match="exit status 3"):
        campaign(1, robot_path=dead)
