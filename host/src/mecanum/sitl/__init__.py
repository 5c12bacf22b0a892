"""Software in the loop: the firmware built as a Linux process (``build/sitl/mecanum-sitl``).

``SitlProcess`` starts and stops one SITL process on a free TCP port and waits until it
listens; ``MavClient`` reaches it with pymavlink (``tcp:127.0.0.1:PORT``) and the mecanum
dialect, exactly as a host reaches a robot. docs/sitl.md describes the process and its options.
"""

from .client import MavClient, trajectory_records, upload
from .process import SitlError, SitlProcess, binary_path, find_free_port, wait_listening

__all__ = ["SitlProcess", "SitlError", "binary_path", "find_free_port", "wait_listening", "MavClient", "trajectory_records", "upload"]
