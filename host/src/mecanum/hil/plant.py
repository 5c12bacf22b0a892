"""The host-side plant of the QEMU image's plant link: firmware/sim's C plant (double precision),
configured and stepped as SITL steps its own, loaded through cffi from
``build/hil/libmecqemuplant.so`` (``make hil-plant``). No copy of the plant exists in Python.
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path

from .errors import HilError

__all__ = ["Plant", "library_path"]

_ROOT = Path(__file__).resolve().parents[4]
_HEADERS = (_ROOT / "firmware" / "sim" / "plant.h", _ROOT / "firmware" / "boards" / "stm32f4" / "hil" / "qemu_plant.h")
WHEELS = 4


def library_path() -> Path:
    """``$MECANUM_QEMU_PLANT_LIB``, else the repository's ``build/hil/libmecqemuplant.so``."""
    env = os.environ.get("MECANUM_QEMU_PLANT_LIB")
    return Path(env) if env else _ROOT / "build" / "hil" / "libmecqemuplant.so"


def _cdef(text: str) -> str:
    """The declarations of a header itself (comments, preprocessor lines, the C++ guard and the
    include of plant.h removed), so that the binding cannot drift from the header."""
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r"#ifdef __cplusplus.*?#endif", "", text, flags=re.S)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


@lru_cache(maxsize=1)
def _lib():
    import cffi

    path = library_path()
    if not path.is_file():
        raise HilError(f"no plant library at {path}: build it with 'make hil-plant'")
    ffi = cffi.FFI()
    ffi.cdef("\n".join(_cdef(h.read_text()) for h in _HEADERS))
    return ffi, ffi.dlopen(str(path))


class Plant:
    """One plant of the firmware's default robot, at rest at the origin.

    ``counts()`` gives the encoder counters of now (what MEC_PLANT_COUNTS carries);
    ``tick(duty_q16, armed)`` holds the drive of MEC_PLANT_DRIVE for one control period.
    ``trailer_length_m`` (> 0) adds the plant's passive trailer (plant.h: kinematic, no force
    on the robot) hitched at ``hitch_m`` (body axes from G), straight behind the robot;
    ``trailer_state()`` reads it.
    """

    def __init__(self, trailer_length_m: float | None = None, hitch_m: tuple[float, float] = (0.0, 0.0)) -> None:
        self.ffi, self.lib = _lib()
        self._p = self.ffi.new("plant_t *")
        period = self.ffi.new("uint32_t *")
        st = self.lib.qemu_plant_init_defaults(self._p, period)
        if st != self.lib.PLANT_OK:
            raise HilError(f"the plant refused the firmware's default parameters (status {st})")
        self.period_us = int(period[0])
        self.has_trailer = trailer_length_m is not None
        if self.has_trailer:
            cfg = self.ffi.new("plant_config_t *", self._p.cfg)
            try:
                cfg.trailer_length_m = float(trailer_length_m)
                cfg.hitch_x_m, cfg.hitch_y_m = (float(v) for v in hitch_m)
            except (TypeError, ValueError):
                raise HilError(f"trailer_length_m and hitch_m must be numbers, got {trailer_length_m!r}, "
                               f"{hitch_m!r}") from None
            cfg.trailer_enable = 1
            st = self.lib.plant_init(self._p, cfg)
            if st != self.lib.PLANT_OK:
                raise HilError(f"the plant refused the trailer (trailer_length_m {trailer_length_m!r}, "
                               f"hitch_m {hitch_m!r}): status {st}")
        self._counts = self.ffi.new("uint32_t[4]")
        self._duty = self.ffi.new("int32_t[4]")

    def counts(self) -> tuple[int, int, int, int]:
        self.lib.plant_counts(self._p, self._counts)
        return tuple(int(c) for c in self._counts)  # type: ignore[return-value]

    def tick(self, duty_q16, armed: bool) -> None:
        if len(duty_q16) != WHEELS:
            raise HilError(f"duty_q16 must have {WHEELS} values, got {len(duty_q16)}")
        for i, d in enumerate(duty_q16):
            if isinstance(d, bool) or not isinstance(d, int) or not -(1 << 31) <= d < (1 << 31):
                raise HilError(f"duty_q16[{i}] must be an int32, got {d!r}")
            self._duty[i] = d
        st = self.lib.qemu_plant_tick(self._p, self._duty, 1 if armed else 0)
        if st != self.lib.PLANT_OK:
            raise HilError(f"plant step failed (status {st})")

    @property
    def steps(self) -> int:
        return int(self._p.steps)

    @property
    def pose(self) -> tuple[float, float, float]:
        s = self._p.state
        return float(s[0]), float(s[1]), float(s[2])

    @property
    def volt_v(self) -> tuple[float, ...]:
        """Voltages applied over the last step."""
        return tuple(float(v) for v in self._p.volt)

    @property
    def torque_n_m(self) -> tuple[float, ...]:
        """Motor torques at the start of the last step."""
        return tuple(float(t) for t in self._p.torque)

    def wheel_rates_rad_s(self) -> tuple[float, ...]:
        out = self.ffi.new("double[4]")
        self.lib.plant_wheel_rates(self._p, out)
        return tuple(float(r) for r in out)

    def trailer_state(self) -> tuple[float, float, float, float]:
        """(theta rad, hitch angle rad, T_x m, T_y m): the trailer's heading (world), the hitch
        angle theta - psi wrapped to [-pi, pi), its axle centre. HilError without a trailer."""
        if not self.has_trailer:
            raise HilError("this plant has no trailer (Plant(trailer_length_m=...))")
        th, hitch, c = self.ffi.new("double *"), self.ffi.new("double *"), self.ffi.new("double[2]")
        self.lib.plant_trailer_state(self._p, th, hitch, c)
        return float(th[0]), float(hitch[0]), float(c[0]), float(c[1])

    @property
    def config(self):
        """The plant's configuration (a cffi plant_config_t: R_m, cu_n_m_per_v, supply_v, ...)."""
        return self._p.cfg
