"""Hardware in the loop: one set of scenarios on SITL, on the STM32F405 image in QEMU closed
over its serial link by a host-side plant, or on a real robot (docs/hil.md).

``plant``: firmware/sim's C plant through cffi; ``qemu``: the image in lockstep with it, reached
like SITL (``python -m mecanum.hil.qemu``); ``target``: the targets behind one interface;
``scenario``: scenario steps over MAVLink or CAN (the target's client) and the telemetry of a run; ``measures``: bounds and
energies from the robot's parameters; ``pytest_plugin``: the ``--target`` option.
"""

from .errors import HilError, TargetUnavailable

__all__ = ["HilError", "TargetUnavailable"]
