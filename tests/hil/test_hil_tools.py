"""The HIL tools themselves: target specs and their refusals, the frame splitter of the lockstep
server, and the host-side plant against SITL's own plant build."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import cffi
import pytest

from mecanum.hil import HilError, TargetUnavailable
from mecanum.hil.plant import Plant
from mecanum.hil.qemu import FrameSplitter, LockstepServer, msgid
from mecanum.hil.target import CanTarget, QemuTarget, SerialTarget, SitlCanTarget, SitlTarget, parse_target

ROOT = Path(__file__).resolve().parents[2]


def test_target_specs():
    assert isinstance(parse_target("sitl"), SitlTarget)
    sc = parse_target("sitl-can")
    assert isinstance(sc, SitlCanTarget) and sc.transport == "can" and sc.wheel_hz == 100
    assert parse_target("sitl").transport == "mavlink" and parse_target("sitl").wheel_hz == 1000
    assert isinstance(parse_target("qemu"), QemuTarget)
    s = parse_target("serial:/dev/ttyACM0,921600")
    assert isinstance(s, SerialTarget) and (s.device, s.baud) == ("/dev/ttyACM0", 921600)
    assert s.address == "/dev/ttyACM0,921600"
    assert parse_target("serial:/dev/ttyUSB3").baud == 921600
    c = parse_target("can:socketcan:can0")
    assert isinstance(c, CanTarget) and c.bus_kwargs == {"interface": "socketcan", "channel": "can0"}
    assert c.node_id == 1 and c.transport == "can"
    c = parse_target("can:interface=slcan,channel=socket://127.0.0.1:5770,bitrate=500000,node=3")
    assert c.bus_kwargs == {"interface": "slcan", "channel": "socket://127.0.0.1:5770", "bitrate": 500000}
    assert c.node_id == 3
    assert parse_target("can:").bus_kwargs == {}  # python-can's own configuration
    for bad in ("", "bogus", "sitl:x", "sitl-can:1", "qemu:1", "serial:", "serial:/dev/x,fast", "can:socketcan",
                "can:socketcan:", "can:interface", "can:a=1,a=2", "can:node=0", "can:node=128", "can:node=x", "can"):
        with pytest.raises(HilError, match="target|node"):
            parse_target(bad)
    with pytest.raises(ValueError, match="baud"):
        SerialTarget("/dev/ttyACM0", 10)
    with pytest.raises(ValueError, match="baud"):
        parse_target("serial:/dev/ttyACM0,99999999")
    with pytest.raises(HilError, match="bus_kwargs"):
        CanTarget("socketcan")
    # the CAN targets have no MAVLink address: their client is connect()'s
    for t in (sc, c):
        with pytest.raises(HilError, match="reached on CAN"):
            t.address


def test_missing_hardware_is_a_sentence():
    with pytest.raises(TargetUnavailable, match="no serial port /dev/mecanum-none"):
        SerialTarget("/dev/mecanum-none").start()
    with pytest.raises(TargetUnavailable, match="cannot open the CAN bus interface=no-such-interface,channel=can0"):
        parse_target("can:no-such-interface:can0").start()
    # a bus that opens (python-can's in-process virtual bus) with no robot on it: the robot is named
    with pytest.raises(TargetUnavailable, match="opens, but no robot of node 1 answers"):
        CanTarget({"interface": "virtual", "channel": "hil-test"}, identity_timeout_s=0.3).start()


def test_can_client_refuses_what_can_does_not_carry():
    """mecanum.link.canclient on python-can's virtual bus: MAVLink-only messages, unknown
    parameters and non-int32 values are refused with the name of what is wrong."""
    from mecanum.link.canclient import CanClient, CanClientError
    from mecanum.params import param_specs

    with CanClient(interface="virtual", channel="hil-client") as c:
        for name in ("HEARTBEAT", "PARAM_VALUE", ["MEC_STATUS", "COMMAND_ACK"]):
            with pytest.raises(CanClientError, match="no CAN counterpart"):
                c.recv(name, 0.01)
        assert c.recv("MEC_STATUS", 0.01) is None  # a DBC message: waited for, nothing came
        with pytest.raises(CanClientError, match="'NO_SUCH_PARAM' is not a parameter"):
            c.param_set("NO_SUCH_PARAM", 1)
        with pytest.raises(CanClientError, match="WDG_TIMEOUT_MS must be an int32"):
            c.param_set("WDG_TIMEOUT_MS", 1.5)
        with pytest.raises(CanClientError, match="WDG_TIMEOUT_MS must be an int32"):
            c.param_set("WDG_TIMEOUT_MS", 1 << 31)
        assert c.param_index("WDG_TIMEOUT_MS") == param_specs()["WDG_TIMEOUT_MS"].index
        with pytest.raises(TimeoutError, match="MEC_PARAM_VALUE for WDG_TIMEOUT_MS"):
            c.param_read("WDG_TIMEOUT_MS", 0.05)
        with pytest.raises(TimeoutError, match="MEC_COMMAND_ACK"):
            c.command(1, timeout_s=0.05)


def test_can_target_drives_a_robot_on_a_python_can_bus():
    """can:SPEC against SITL's slcan adapter, as against any python-can bus: the identity is
    checked at start, parameters by name travel by index (the host's table), a refusal keeps the
    value and names its reason, commands are acknowledged; a wrong node id is a sentence."""
    from mecanum.hil.scenario import enum, set_param
    from mecanum.params import param_specs
    from mecanum.sitl import SitlProcess, find_free_port

    err = enum("MEC_ERROR")
    port = find_free_port()
    with SitlProcess(extra_args=["--can-slcan", str(port)]):
        spec = f"can:interface=slcan,channel=socket://127.0.0.1:{port},bitrate=500000"
        with pytest.raises(TargetUnavailable, match="no robot of node 5 answers"):
            CanTarget(parse_target(spec).bus_kwargs, 5, identity_timeout_s=0.5).start()
        t = parse_target(spec + ",node=1").start()
        assert t.identity is not None
        c = t.connect()
        try:
            spec_wdg = param_specs()["WDG_TIMEOUT_MS"]
            assert c.param_read("WDG_TIMEOUT_MS") == spec_wdg.default
            assert set_param(c, "WDG_TIMEOUT_MS", 450) == 450 and c.last_param_error == 0
            assert c.param_read("WDG_TIMEOUT_MS") == 450
            # below the table's range: unchanged, and the reason kept
            assert set_param(c, "WDG_TIMEOUT_MS", spec_wdg.min - 1) == 450
            assert c.last_param_error == err["MEC_ERROR_PARAM_RANGE"]
            ack = c.command(enum("MEC_CMD")["MEC_CMD_ARM"])
            assert ack["error"] == 0 and ack["mode"] == enum("MEC_MODE")["MEC_MODE_IDLE"]
        finally:
            c.close()
            t.stop()


def test_target_option_falls_back_to_the_environment(monkeypatch):
    from mecanum.hil.pytest_plugin import target_spec

    class Config:
        def getoption(self, name):
            raise ValueError(name)

    monkeypatch.delenv("MECANUM_HIL_TARGET", raising=False)
    assert target_spec(Config()) == "sitl"
    monkeypatch.setenv("MECANUM_HIL_TARGET", "qemu")
    assert target_spec(Config()) == "qemu"


def test_frame_splitter_cuts_whole_frames():
    from mecanum.link.mavlink import MavlinkCodec, dialect

    codec = MavlinkCodec()
    a = codec.encode("MEC_COMMAND", {"command": 1, "traj_id": 0, "target_system": 1, "target_component": 1})
    b = codec.encode("MEC_PLANT_COUNTS", {"target_system": 1, "target_component": 1, "tick": 7, "count_1": 1,
                                          "count_2": 2, "count_3": 3, "count_4": 65535})
    signed = MavlinkCodec(secret_key=bytes(range(32))).encode("MEC_TELEOP", {"vx_mm_s": 1, "vy_mm_s": 0,
                                                                             "omega_mrad_s": 0,
                                                                             "target_system": 1,
                                                                             "target_component": 1})
    v1 = bytes(dialect().MAVLink_heartbeat_message(10, 0, 0, 0, 3, 3).pack(_v1()))
    stream = b"\x00junk" + a + signed + v1 + b
    sp = FrameSplitter()
    got = []
    for i in range(0, len(stream), 7):  # cut anywhere
        got += sp.feed(stream[i:i + 7])
    assert got == [a, signed, v1, b]
    assert sp.dropped == 5
    assert [msgid(f) for f in got] == [44000, 44001, 0, 44050]


def _v1():
    from mecanum.link.mavlink import dialect

    m = dialect().MAVLink(None, 1, 1)
    m.WIRE_PROTOCOL_VERSION = "1.0"
    return m


def _sitl_plant_lib():
    lib = ROOT / "build" / "sitl" / "libmecplant.so"
    if not lib.is_file():
        pytest.fail(f"{lib} is missing: build it with 'make sitl-plant' (the top Makefile's py-test does)")
    text = (ROOT / "firmware" / "sim" / "plant.h").read_text()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r"#ifdef __cplusplus.*?#endif", "", text, flags=re.S)
    ffi = cffi.FFI()
    ffi.cdef("\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#")))
    return ffi, ffi.dlopen(str(lib))


def test_host_plant_steps_as_sitl_steps_its_plant():
    """The QEMU run's plant (build/hil/libmecqemuplant.so) against SITL's plant build
    (build/sitl/libmecplant.so) configured alike and driven with the voltages SITL's HAL
    computes from the same duties: every state bit for bit over 3000 steps, duties beyond full
    scale clamped, disarmed steps at 0 V."""
    import numpy as np

    ffi, lib = _sitl_plant_lib()
    host = Plant()
    ref = ffi.new("plant_t *")
    cfg = ffi.new("plant_config_t *")
    src = host.config
    for name in ("R_m", "m_G_kg", "m_w_kg", "J_Gzz_kg_m2", "J_w22_kg_m2", "J_w33_kg_m2", "cu_n_m_per_v",
                 "cv_n_m_s_per_rad", "supply_v", "counts_per_rev", "encoder_gear", "counter_bits", "count_noise",
                 "seed", "traction_n", "dt_s", "substeps"):
        setattr(cfg, name, getattr(src, name))
    for i in range(4):
        cfg.a_m[i], cfg.b_m[i], cfg.delta_rad[i] = src.a_m[i], src.b_m[i], src.delta_rad[i]
    assert lib.plant_init(ref, cfg) == 0
    rng = np.random.default_rng(5)
    volt = ffi.new("double[4]")
    counts = ffi.new("uint32_t[4]")
    for k in range(3000):
        duty = [int(d) for d in rng.integers(-80000, 80000, 4)]
        armed = k % 500 < 450
        host.tick(duty, armed)
        for i in range(4):
            d = max(-65536, min(65536, duty[i]))
            volt[i] = cfg.supply_v * float(d) / 65536.0 if armed else 0.0
        assert lib.plant_step(ref, volt) == 0
        if k % 100 == 99:
            lib.plant_counts(ref, counts)
            assert tuple(counts) == host.counts()
    assert [ref.state[i] for i in range(14)] == [host._p.state[i] for i in range(14)]
    assert host.steps == 3000 and host.period_us == 1000


def test_host_plant_refuses_bad_drive():
    p = Plant()
    with pytest.raises(HilError, match="duty_q16 must have 4"):
        p.tick([0, 0, 0], True)
    with pytest.raises(HilError, match=r"duty_q16\[2\] must be an int32"):
        p.tick([0, 0, 1.5, 0], True)
    with pytest.raises(HilError, match=r"duty_q16\[0\] must be an int32"):
        p.tick([1 << 31, 0, 0, 0], True)


def test_lockstep_server_refusals(tmp_path, monkeypatch):
    with pytest.raises(HilError, match="tcp_port"):
        LockstepServer(0)
    with pytest.raises(HilError, match="make firmware"):
        LockstepServer(5760, elf=tmp_path / "none.elf")
    elf = tmp_path / "image.elf"
    elf.write_bytes(b"\x7fELF")
    monkeypatch.setattr("mecanum.hil.qemu.shutil.which", lambda name: None)
    with pytest.raises(HilError, match="qemu-system-arm is not installed"):
        LockstepServer(5760, elf=elf)
    monkeypatch.undo()
    r = subprocess.run([sys.executable, "-m", "mecanum.hil.qemu", "--tcp", "5760", "--elf", str(tmp_path / "x")],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "no QEMU image" in r.stderr


def test_measures_refuse_bad_input():
    import numpy as np

    from mecanum.hil.measures import (electrical_energy_telemetry, measured_turns, robot_facts, stop_duration_s,
                                      tracking_bound)

    facts = robot_facts()
    # counter samples: the 16-bit wrap undone, either way round
    turns = measured_turns(facts, np.array([[65534, 1, 0, 5], [1, 65535, 0, 5], [3, 65534, 0, 4]]))
    assert turns["net"].tolist() == [5, -3, 0, -1] and turns["travel"].tolist() == [5, 3, 0, 1]
    with pytest.raises(HilError, match="counts must be"):
        measured_turns(facts, np.zeros((1, 4)))
    with pytest.raises(HilError, match="counts must be"):
        measured_turns(facts, np.zeros((5, 3)))
    with pytest.raises(HilError, match="voltage_mv and rate_mrad_s"):
        electrical_energy_telemetry(facts, np.zeros((5, 4)), np.zeros((5, 3)), 1e-3)
    with pytest.raises(HilError, match="records"):
        tracking_bound(facts, [])
    # the stop the application plans: 15/8 v / decel, the larger need
    assert stop_duration_s(0.3, 0.0, 2000, 8000) == pytest.approx(15 / 8 * 0.3 / 2.0)
    assert stop_duration_s(0.0, 4.0, 2000, 8000) == pytest.approx(15 / 8 * 4.0 / 8.0)
    with pytest.raises(HilError, match="dec_mm_s2"):
        stop_duration_s(0.3, 0.0, 0, 8000)


def test_serial_target_reaches_the_image_on_a_serial_device():
    """The serial target's address on a real serial device: the QEMU image's USART1 on a
    pseudo-terminal (no plant behind it, so nothing moves): heartbeat and identity arrive."""
    import select
    import shutil

    from mecanum.hil.qemu import elf_path
    from mecanum.link.identity import check_identity
    from mecanum.sitl import MavClient

    qemu = shutil.which("qemu-system-arm")
    if qemu is None:
        pytest.skip("qemu-system-arm is not installed")
    p = subprocess.Popen([qemu, "-M", "netduinoplus2", "-display", "none", "-monitor", "none", "-serial", "pty",
                          "-kernel", str(elf_path())], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        ready, _, _ = select.select([p.stdout], [], [], 10.0)
        line = p.stdout.readline() if ready else ""
        m = re.search(r"redirected to (/dev/pts/\d+)", line)
        assert m, line
        t = parse_target(f"serial:{m.group(1)},115200").start()
        c = MavClient(t.address)
        try:
            assert c.recv("HEARTBEAT", 10.0) is not None
            c.send("MEC_COMMAND", {"command": 9, "traj_id": 0})  # MEC_CMD_IDENTIFY
            ident = c.recv("MEC_IDENTITY", 5.0)
            assert ident is not None and check_identity(ident[1])
        finally:
            c.close()
            t.stop()
    finally:
        p.kill()
        p.wait(timeout=5)


def test_plant_library_refuses_null_pointers():
    p = Plant()
    ffi, lib = p.ffi, p.lib
    period = ffi.new("uint32_t *")
    duty = ffi.new("int32_t[4]")
    assert lib.qemu_plant_init_defaults(ffi.NULL, period) == lib.PLANT_ERR_NULL
    assert lib.qemu_plant_init_defaults(p._p, ffi.NULL) == lib.PLANT_ERR_NULL
    assert lib.qemu_plant_tick(ffi.NULL, duty, 1) == lib.PLANT_ERR_NULL
    assert lib.qemu_plant_tick(p._p, ffi.NULL, 1) == lib.PLANT_ERR_NULL
    assert p.steps == 0  # refused calls changed nothing
