"""The run log benchmark's own proof of no loss, in small: full-rate telemetry from SITL
through the run's receive path, and everything received is read back from the telemetry log
and the CSV tables, with the robot's sequence numbers unbroken."""

from __future__ import annotations

from mecanum.run.bench import FULL_RATE_MSG_S, measure_link, measure_writer

from run_helpers import needs_sitl


def test_full_rate_telemetry_is_logged_without_loss():
    needs_sitl()
    m = measure_link(1.0, 0.5)
    assert m["offered_msg_s"] == FULL_RATE_MSG_S == 15000
    assert m["received"] > 2000        # half a second of a 15,000 msg/s stream, at least in part
    assert m["logged_frames"] == m["received"] == m["csv_rows"]
    assert m["gaps"] == 0 and m["lost"] == 0


def test_writer_alone_writes_every_message():
    w = measure_writer(3000)
    assert w["logged_frames"] == w["csv_rows"] == w["messages"] == 3000
