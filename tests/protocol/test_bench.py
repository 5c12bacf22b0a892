"""The upload benchmark's building blocks: CAN frame lengths within the bounds of the CAN
specification, and a short windowed upload against the C robot that beats the mission
protocol over the same link model; the benchmarks' command lines checked and recorded."""

from __future__ import annotations

import random

import pytest

from mecanum.link import bench


def test_can_frame_bits_within_specification_bounds():
    rng = random.Random(3)
    for _ in range(300):
        n = rng.randint(0, 8)
        data = bytes(rng.randrange(256) for _ in range(n))
        fid = rng.randrange(1 << 29)
        bits = bench.can_frame_bits(fid, data)
        # extended data frame: 64 + 8n bits unstuffed plus 3 of interframe space; stuffing adds
        # at most one bit per four after the first of the 54 + 8n stuffed bits
        assert 67 + 8 * n <= bits <= 67 + 8 * n + (54 + 8 * n - 1) // 4
    # all-recessive identifier and 0xFF data stuff heavily, zeros as well
    assert bench.can_frame_bits((1 << 29) - 1, b"\xff" * 8) > bench.can_frame_bits(0x155AAAA, b"\x55" * 8)


def test_windowed_upload_beats_mission_protocol_on_a_latent_link():
    link = bench.LINKS["serial"]
    w = bench.run_windowed(link, "mavlink", 60, 64)
    m = bench.run_mission(link, 60)
    assert w["time_s"] * 5 < m["time_s"]
    assert 0.6 < w["efficiency"] < 40 / 52
    c = bench.run_windowed(bench.LINKS["can"], "can", 60, 64)
    assert 0.3 < c["efficiency"] < 40 / (5 * 16 + 12)


def test_live_upload_to_sitl_beats_mission_protocol_over_the_same_latency():
    """The wall-clock version (mecanum.link.bench_live): SITL accepts the windowed upload (its
    CRC over the trajectory matched) and the mission protocol's far end got every byte, both
    through proxies that delay each frame by 10 ms."""
    from mecanum.link import bench_live

    w = bench_live.upload_windowed(40, 0.010)
    m = bench_live.upload_mission(40, 0.010)
    assert w["records"] == 41 and m["items"] == 82
    # every mission item costs a round trip (>= 20 ms): 82 of them
    assert m["time_s"] >= 82 * 0.020
    assert w["time_s"] * 5 < m["time_s"]


def test_benchmark_command_lines_are_checked_and_recorded(capsys):
    from mecanum.link import bench, bench_live

    for main, argv, message in (
            (bench.main, ["--segments", "0"], "--segments must be in [1, 2048] (the robot program's buffer)"),
            (bench_live.main, ["--segments", "2049"],
             "--segments must be in [1, 2048] (SITL's upload buffer holds 2,049 records)"),
            (bench_live.main, ["--latency-ms", "0"], "--latency-ms must be in (0, 1000]")):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        assert capsys.readouterr().err.endswith(f": error: {message}\n")
    _, args, command = bench.bench_arguments("mecanum.link.bench", "d", ["--window", "8", "--segments", "5"],
                                             lambda ap: ap.add_argument("--window", type=int), "note")
    assert (args.segments, args.window, args.out) == (5, 8, None)
    assert command == "python -m mecanum.link.bench --window 8 --segments 5"
