"""Software in the loop: the firmware built as a Linux process (``build/sitl/mecanum-sitl``).

``SitlProcess`` starts and stops one SITL process on a free TCP port and waits until it
listens; ``MavClient`` reaches it with pymavlink (``tcp:127.0.0.1:PORT``) and the mecanum
dialect, exactly as a host reaches a robot. ``SitlProcess(profile=..., flash=...)`` makes it the
robot of a profile with parameters kept in an emulated flash file; ``mecanum.sitl.faults`` has
the link proxy, the fault schedule's helpers and the upload campaign. docs/sitl.md describes the
process and its options.
"""

from .client import MavClient, trajectory_records, upload

_PROCESS_NAMES = ("SitlProcess", "SitlError", "binary_path", "find_free_port", "wait_listening")


def __getattr__(name: str):
    # Imported on first use, so that ``python -m mecanum.sitl.process`` (the mecanum-sitl
    # command) runs the module once, as __main__.
    if name in _PROCESS_NAMES:
        from . import process

        return getattr(process, name)
    raise AttributeError(f"module 'mecanum.sitl' has no attribute {name!r}")

__all__ = ["SitlProcess", "SitlError", "binary_path", "find_free_port", "wait_listening", "MavClient", "trajectory_records", "upload"]
