"""Runs on a robot and their run directories (docs/runs.md).

- ``writer``: RunWriter, the run directory written incrementally (telemetry log, CSV tables,
  summary);
- ``stats``: the summary's running figures (tracking error, energy proxy, events, faults);
- ``follow``: execute_run, one run on a robot (identity, arm, upload, start, follow, stop);
- ``report``: the plots of a run directory.
"""

from .follow import CanLoggedLink, LoggedLink, RunError, RunResult, execute_run
from .report import read_table, write_report
from .stats import RunStats, fault_names
from .writer import RunWriter, RunWriterError, message_units

__all__ = ["RunWriter", "RunWriterError", "message_units", "RunStats", "fault_names", "LoggedLink", "CanLoggedLink",
           "RunError", "RunResult", "execute_run", "read_table", "write_report"]
