"""The robot's parameters from the host: the standard MAVLink parameter protocol
(``ParamClient``), the table of units and ranges read from the firmware (``param_specs``), and
parameter files (``save``, ``load``, ``diff``). docs/host-tools.md describes the commands
(``mecanum params ...``) built on them.

    from mecanum.params import ParamClient
    with ParamClient("tcp:127.0.0.1:5760") as p:
        p.set("TLM_POSE_HZ", 20)
        values = p.list()
"""

from .client import ParamClient, float_carries
from .errors import ParamFileError, ParamRefused, ParamsError
from .files import Difference, LoadResult, check_entries, diff, load, read_file, save
from .table import ParamSpec, param_specs

__all__ = ["ParamClient", "float_carries", "ParamsError", "ParamRefused", "ParamFileError",
           "ParamSpec", "param_specs", "save", "load", "diff", "read_file", "check_entries",
           "Difference", "LoadResult"]
