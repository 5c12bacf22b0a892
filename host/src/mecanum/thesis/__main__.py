"""``python -m mecanum.thesis --out DIR``: regenerate the results of thesis chapter 2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from .chapter2 import reproduce


def run(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m mecanum.thesis",
        description="Regenerate figures 2.4-2.21 and Table 2.1 of thesis chapter 2 as PNG and CSV.",
    )
    parser.add_argument("--out", default="build/thesis", help="output directory (default: build/thesis)")
    args = parser.parse_args(argv)
    items = reproduce(Path(args.out))
    for item in items:
        print(item)
    print(f"{len(items)} results of thesis chapter 2 written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(run())
