"""Value limits of the messages, read from the DBC (the one place where they are written).

A MAVLink field and its CAN twin share one range: the [min, max] of the DBC signal with the
same message and field name; the record fields of MEC_TRAJ_SEGMENT take the ranges of the
MEC_TRAJ_SEG_* frames that carry them on CAN.
"""

from __future__ import annotations

from functools import lru_cache

from . import definitions

__all__ = ["signal_range", "dbc"]


@lru_cache(maxsize=1)
def dbc():
    import cantools

    return cantools.database.load_file(str(definitions.dbc_path()), strict=True)


@lru_cache(maxsize=1)
def _ranges() -> dict[tuple[str, str], tuple[int, int]]:
    out: dict[tuple[str, str], tuple[int, int]] = {}
    for m in dbc().messages:
        for s in m.signals:
            key_msg = "MEC_TRAJ_SEGMENT" if m.name.startswith("MEC_TRAJ_SEG_") else m.name
            if s.minimum is not None and s.maximum is not None:
                out[(key_msg, s.name)] = (int(s.minimum), int(s.maximum))
    return out


def signal_range(message: str, field: str) -> tuple[int, int] | None:
    return _ranges().get((message, field))
