"""Reading the text of a trajectory or waypoint file, with the package's error sentences."""

from __future__ import annotations

import os


def read_text(path: str | os.PathLike, what: str, error: type[ValueError]) -> str:
    """The whole UTF-8 text of the file at ``path``.

    ``what`` names the kind of file in the messages ("trajectory file", "waypoint file"); a
    missing file raises ``error("<what> <path> not found")``, a file that is not UTF-8 raises
    ``error("<what> <path> is not UTF-8 text")``. Other OSErrors (a folder, no permission)
    propagate unchanged, as the open itself raises them.
    """
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        raise error(f"{what} {path} not found") from None
    except UnicodeDecodeError:
        raise error(f"{what} {path} is not UTF-8 text") from None
