"""The QEMU image in lockstep with the host-side plant, reached like SITL (MAVLink on TCP).

    python -m mecanum.hil.qemu [--tcp PORT] [--elf PATH] [--record FILE] [--realtime]
                               [--trailer-length M [--hitch X Y]]

Starts ``qemu-system-arm -M netduinoplus2`` with the QEMU variant of the STM32F405 image
(``build/stm32f4/qemu/mec_qemu.elf``), its USART1 on a pipe, and serves one TCP client on
``127.0.0.1:PORT`` as ``mecanum-sitl`` does. Every control tick k:

    host -> image   MEC_PLANT_COUNTS(k, the plant's counters)      (mecanum.hil.plant)
    image -> host   MEC_PLANT_DRIVE(k, duties, armed, mode)        after exactly one tick
    host            the plant holds that drive for one control period

The client's frames go to the image whole, between two ticks (never inside a plant frame),
from the image's first answer on (earlier ones wait: the image may still be booting); the
image's frames other than MEC_PLANT_DRIVE go to the client. Time follows SITL's
``--lockstep``: while the image reports RUNNING the ticks follow each other as fast as QEMU
answers; in every other mode simulated time keeps pace with the wall clock, so the host's
upload timeouts and the command watchdog keep their meaning (``--realtime``: always paced).
A lost answer is asked for again with the same tick number after 0.2 s; the image answers a
repeated tick again without running it twice.

``--record FILE`` writes, at exit, one row per tick (numpy ``.npz``): tick, counts, duties,
armed, mode, the plant's pose and the voltages and torques of its step; with
``--trailer-length M`` the plant pulls its passive trailer (rod M metres, hitched at ``--hitch X
Y`` in body axes from G, default G) and the record adds trailer_theta_rad, hitch_rad,
trailer_x_m, trailer_y_m after each step. It prints
``hil-qemu: tcp PORT ...`` once listening, ``hil-qemu: linked ...`` once the image has answered
its first tick, and on exit (SIGINT, SIGTERM, QEMU gone) ``hil-qemu: ticks N sim_s S wall_s W
tps T run_tps R resends N`` (run_tps: ticks per wall second while unpaced).
"""

from __future__ import annotations

import argparse
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Sequence

from .errors import HilError
from .plant import Plant

__all__ = ["FrameSplitter", "LockstepServer", "elf_path", "main", "run"]

_ROOT = Path(__file__).resolve().parents[4]
MODE_RUNNING = 2
RESEND_S = 0.2


def elf_path() -> Path:
    """``$MECANUM_QEMU_ELF``, else the repository's ``build/stm32f4/qemu/mec_qemu.elf``."""
    env = os.environ.get("MECANUM_QEMU_ELF")
    return Path(env) if env else _ROOT / "build" / "stm32f4" / "qemu" / "mec_qemu.elf"


class FrameSplitter:
    """Cuts a byte stream into whole MAVLink frames (v2 with or without signature, v1); bytes
    outside a frame are dropped. ``feed(data)`` returns the frames completed by data."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.dropped = 0

    def feed(self, data: bytes) -> list[bytes]:
        self.buf += data
        out = []
        b = self.buf
        while b:
            if b[0] not in (0xFD, 0xFE):
                i = min((x for x in (b.find(0xFD), b.find(0xFE)) if x >= 0), default=len(b))
                self.dropped += i
                del b[:i]
                continue
            if len(b) < 3:
                break
            if b[0] == 0xFD:
                n = 12 + b[1] + (13 if b[2] & 1 else 0)
            else:
                n = 8 + b[1]
            if len(b) < n:
                break
            out.append(bytes(b[:n]))
            del b[:n]
        return out


def msgid(frame: bytes) -> int:
    if frame[0] == 0xFD:
        return frame[7] | frame[8] << 8 | frame[9] << 16
    return frame[5]


class LockstepServer:
    """The lockstep loop (module docstring). ``serve()`` runs until stop() or QEMU exits."""

    def __init__(self, tcp_port: int, elf: Path | None = None, realtime: bool = False,
                 qemu: str | None = None, record: bool = False, trailer_length_m: float | None = None,
                 hitch_m: tuple[float, float] = (0.0, 0.0)) -> None:
        if isinstance(tcp_port, bool) or not isinstance(tcp_port, int) or not 1 <= tcp_port <= 65535:
            raise HilError(f"tcp_port must be an int in [1, 65535], got {tcp_port!r}")
        self.elf = Path(elf) if elf is not None else elf_path()
        if not self.elf.is_file():
            raise HilError(f"no QEMU image at {self.elf}: build it with 'make firmware'")
        self.qemu = qemu or shutil.which("qemu-system-arm")
        if self.qemu is None:
            raise HilError("qemu-system-arm is not installed (Debian package qemu-system-arm)")
        from mecanum.link.mavlink import dialect

        self.mod = dialect()
        self.tx = self.mod.MAVLink(None, srcSystem=255, srcComponent=191)
        self.rx = self.mod.MAVLink(None)
        self.id_counts = self.mod.MAVLINK_MSG_ID_MEC_PLANT_COUNTS
        self.id_drive = self.mod.MAVLINK_MSG_ID_MEC_PLANT_DRIVE
        self.plant = Plant(trailer_length_m, hitch_m)
        self.realtime = realtime
        self.tcp_port = tcp_port
        self.record = record  # keep the per-tick rows (about 180 B a tick) for save()
        self.rows: list[tuple] = []
        self.tick = 0
        self.mode = 0
        self.resends = 0
        self._stop = False
        self.listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.listen.bind(("127.0.0.1", tcp_port))
        except OSError as exc:
            self.listen.close()
            raise HilError(f"cannot listen on tcp:127.0.0.1:{tcp_port}: {exc.strerror}") from None
        self.listen.listen(1)
        self.listen.setblocking(False)
        self.client: socket.socket | None = None
        self.proc = subprocess.Popen([self.qemu, "-M", "netduinoplus2", "-display", "none", "-monitor", "none",
                                      "-serial", "stdio", "-kernel", str(self.elf)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        self.q_in = self.proc.stdin.fileno()
        self.q_out = self.proc.stdout.fileno()
        self.run_wall = 0.0   # wall time and ticks spent unpaced (RUNNING): QEMU's own speed
        self.run_ticks = 0

    def stop(self) -> None:
        self._stop = True

    def _send_counts(self) -> None:
        c = self.plant.counts()
        m = self.mod.MAVLink_mec_plant_counts_message(1, 1, self.tick, *c)
        self._to_qemu(bytes(m.pack(self.tx)))
        self._counts_now = c

    def _to_qemu(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(self.q_in, view)
            view = view[n:]

    def _to_client(self, frame: bytes) -> None:
        if self.client is None:
            return
        try:
            self.client.sendall(frame)
        except OSError:
            self.client.close()
            self.client = None

    def _on_drive(self, frame: bytes) -> bool:
        msgs = self.rx.parse_buffer(frame) or []
        if len(msgs) != 1 or msgs[0].get_type() != "MEC_PLANT_DRIVE":
            return False
        d = msgs[0]
        if d.tick != self.tick:
            return False
        duty = (d.duty_1, d.duty_2, d.duty_3, d.duty_4)
        self.plant.tick(duty, bool(d.armed))
        if self.record:
            self.rows.append((self.tick, *self._counts_now, *duty, d.armed, d.mode, *self.plant.pose,
                              *self.plant.volt_v, *self.plant.torque_n_m,
                              *(self.plant.trailer_state() if self.plant.has_trailer else ())))
        self.tick += 1
        self.mode = d.mode
        return True

    def serve(self) -> None:
        qsplit = FrameSplitter()
        csplit = FrameSplitter()
        waiting = False
        sent_at = 0.0
        pace_wall0 = time.monotonic()
        pace_tick0 = 0
        paced = True
        run_t0, run_tick0 = 0.0, 0
        held: list[bytes] = []
        period_s = self.plant.period_us * 1e-6
        try:
            while not self._stop:
                now = time.monotonic()
                pace = self.realtime or self.mode != MODE_RUNNING
                if pace and not paced:
                    pace_wall0, pace_tick0 = now, self.tick
                    self.run_wall += now - run_t0
                    self.run_ticks += self.tick - run_tick0
                if not pace and paced:
                    run_t0, run_tick0 = now, self.tick
                paced = pace
                timeout = 0.05
                if not waiting:
                    due = pace_wall0 + (self.tick - pace_tick0) * period_s if pace else now
                    if now >= due:
                        self._send_counts()
                        waiting = True
                        sent_at = now
                        timeout = 0.0
                    else:
                        timeout = min(timeout, due - now)
                elif now - sent_at > RESEND_S:
                    self.resends += 1
                    self._to_qemu(self._resend_frame())
                    sent_at = now
                rlist = [self.listen, self.q_out] + ([self.client] if self.client is not None else [])
                ready, _, _ = select.select(rlist, [], [], max(0.0, timeout) if not waiting else 0.05)
                for r in ready:
                    if r is self.listen:
                        try:
                            c, _ = self.listen.accept()
                        except OSError:
                            continue
                        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                        if self.client is not None:
                            self.client.close()
                        self.client = c
                        csplit = FrameSplitter()
                    elif r is self.q_out:
                        data = os.read(self.q_out, 65536)
                        if not data:
                            return
                        for f in qsplit.feed(data):
                            if msgid(f) == self.id_drive:
                                if waiting and self._on_drive(f):
                                    waiting = False
                                    if self.tick == 1:
                                        print("hil-qemu: linked (the image answered tick 0)", flush=True)
                            else:
                                self._to_client(f)
                    elif r is self.client:  # (not a client this pass replaced)
                        try:
                            data = r.recv(65536)
                        except OSError:
                            data = b""
                        if not data:
                            r.close()
                            self.client = None
                            continue
                        # Whole frames only, so that none is cut by a plant frame; held until the
                        # image has answered its first tick (before, it may not be listening yet).
                        for f in csplit.feed(data):
                            if self.tick > 0:
                                self._to_qemu(f)
                            else:
                                held.append(f)
                if held and self.tick > 0:
                    for f in held:
                        self._to_qemu(f)
                    held.clear()
        finally:
            # a run stopped while still unpaced (RUNNING): its last stretch counts too, or
            # a stop that comes before the image reports the end of the run would leave
            # run_tps at 0
            if not paced:
                self.run_wall += time.monotonic() - run_t0
                self.run_ticks += self.tick - run_tick0

    def _resend_frame(self) -> bytes:
        m = self.mod.MAVLink_mec_plant_counts_message(1, 1, self.tick, *self._counts_now)
        return bytes(m.pack(self.tx))

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        self.listen.close()
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=5)

    def save(self, path: Path) -> None:
        import numpy as np

        cols = ["tick", "count_1", "count_2", "count_3", "count_4", "duty_1", "duty_2", "duty_3", "duty_4",
                "armed", "mode", "x_m", "y_m", "psi_rad", "volt_1", "volt_2", "volt_3", "volt_4",
                "torque_1", "torque_2", "torque_3", "torque_4"]
        if self.plant.has_trailer:
            cols += ["trailer_theta_rad", "hitch_rad", "trailer_x_m", "trailer_y_m"]
        arr = np.array(self.rows, dtype=float).reshape(-1, len(cols))
        ints = cols[:11]
        out = {c: arr[:, i].astype(np.int64) if c in ints else arr[:, i] for i, c in enumerate(cols)}
        out["period_us"] = np.array(self.plant.period_us)
        tmp = Path(str(path) + ".part.npz")
        np.savez(tmp, **out)
        os.replace(tmp, path)


def run(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m mecanum.hil.qemu", description=__doc__.splitlines()[0])
    ap.add_argument("--tcp", type=int, default=5760, help="TCP port of the client link (default 5760)")
    ap.add_argument("--elf", type=Path, default=None, help="the QEMU image (default: the build's)")
    ap.add_argument("--record", type=Path, default=None, help="write the per-tick record here at exit (.npz)")
    ap.add_argument("--realtime", action="store_true", help="pace every tick, also while RUNNING")
    ap.add_argument("--trailer-length", type=float, default=None, metavar="M",
                    help="the plant pulls a passive trailer with a rod of M metres")
    ap.add_argument("--hitch", type=float, nargs=2, default=(0.0, 0.0), metavar=("X", "Y"),
                    help="the trailer's hitch point, body axes from G, metres (default 0 0)")
    args = ap.parse_args(argv)
    try:
        srv = LockstepServer(args.tcp, args.elf, args.realtime, record=args.record is not None,
                             trailer_length_m=args.trailer_length, hitch_m=tuple(args.hitch))
    except HilError as exc:
        print(f"hil-qemu: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: srv.stop())
    signal.signal(signal.SIGINT, lambda *_: srv.stop())
    print(f"hil-qemu: tcp {args.tcp} elf {srv.elf}", flush=True)
    t0 = time.monotonic()
    try:
        srv.serve()
    finally:
        wall = time.monotonic() - t0
        srv.close()
        if args.record is not None:
            srv.save(args.record)
    sim = srv.tick * srv.plant.period_us * 1e-6
    print(f"hil-qemu: ticks {srv.tick} sim_s {sim:.3f} wall_s {wall:.3f} tps {srv.tick / wall if wall > 0 else 0:.0f}"
          f" run_tps {srv.run_ticks / srv.run_wall if srv.run_wall > 0 else 0:.0f} resends {srv.resends}", flush=True)
    return 0


def main() -> None:
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
