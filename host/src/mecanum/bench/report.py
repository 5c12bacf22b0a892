"""Print every benchmark figure of a directory as one table.

Usage::

    python -m mecanum.bench.report build/bench [--strict]

Each ``*.json`` file in the directory holds a list of figures, each an object
with ``name``, ``value``, ``unit`` and ``command`` (the exact command line that
produced the value). A figure may also carry ``limit`` (the target it is held
to, same unit, "at most") and ``pass`` (whether it met it). The table is
printed and also written to ``report.md`` in the same directory. ``--strict``
makes the exit status 1 when any figure missed its target; without it, a miss
is reported in the table and the status is 0 (the figures are measurements).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

__all__ = ["Figure", "ReportError", "format_table", "load_figures", "main", "run"]

REQUIRED_KEYS = ("name", "value", "unit", "command")


class ReportError(ValueError):
    """A figures file is missing, malformed, or holds a malformed figure."""


@dataclass(frozen=True)
class Figure:
    source: str
    name: str
    value: float | int | str
    unit: str
    command: str
    limit: float | int | None = None
    passed: bool | None = None


def _figure(source: str, index: int, obj: Any) -> Figure:
    where = f"{source}[{index}]"
    if not isinstance(obj, dict):
        raise ReportError(f"{where}: a figure must be a JSON object, got {type(obj).__name__}")
    missing = [k for k in REQUIRED_KEYS if k not in obj]
    if missing:
        raise ReportError(f"{where}: figure is missing {', '.join(missing)}")
    for key in ("name", "unit", "command"):
        if not isinstance(obj[key], str) or (key != "unit" and not obj[key].strip()):
            raise ReportError(f"{where}: {key} must be a non-empty string")
    value = obj["value"]
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ReportError(f"{where}: value must be a number or a string, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ReportError(f"{where}: value must be finite, got {value!r}")
    limit = obj.get("limit")
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, (int, float))):
        raise ReportError(f"{where}: limit must be a number, got {limit!r}")
    passed = obj.get("pass")
    if passed is not None and not isinstance(passed, bool):
        raise ReportError(f"{where}: pass must be true or false, got {passed!r}")
    return Figure(source, obj["name"], value, obj["unit"], obj["command"], limit, passed)


def load_figures(directory: Path) -> list[Figure]:
    """Every figure of every ``*.json`` in ``directory``, files in name order."""
    if not directory.is_dir():
        raise ReportError(f"directory: {directory} is not a directory")
    files = sorted(directory.glob("*.json"))
    if not files:
        raise ReportError(f"directory: no *.json figures in {directory}")
    figures: list[Figure] = []
    for path in files:
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise ReportError(f"{path.name}: not valid JSON: {err}") from None
        if not isinstance(data, list):
            raise ReportError(f"{path.name}: must hold a JSON list of figures")
        figures.extend(_figure(path.name, i, obj) for i, obj in enumerate(data))
    if not figures:
        raise ReportError(f"directory: the *.json files in {directory} hold no figures")
    return figures


def _value_text(value: float | int | str) -> str:
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


def _rows(figures: Sequence[Figure]) -> list[list[str]]:
    rows = []
    for f in figures:
        if f.limit is None:
            target = ""
        else:
            verdict = "" if f.passed is None else (" pass" if f.passed else " FAIL")
            target = f"<= {_value_text(f.limit)}{verdict}"
        rows.append([f.source, f.name, _value_text(f.value), f.unit, target])
    return rows


HEADER = ["file", "figure", "value", "unit", "target"]


def format_table(figures: Sequence[Figure]) -> str:
    """The figures as a fixed-width text table."""
    rows = _rows(figures)
    widths = [max(len(r[i]) for r in [HEADER, *rows]) for i in range(len(HEADER))]
    numeric = {2}
    lines = []
    for r in [HEADER, *rows]:
        cells = [c.rjust(w) if i in numeric and r is not HEADER else c.ljust(w)
                 for i, (c, w) in enumerate(zip(r, widths))]
        lines.append("  ".join(cells).rstrip())
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def format_markdown(figures: Sequence[Figure]) -> str:
    """The figures as a Markdown table, with the command behind each one."""
    out = ["# Benchmark figures", "",
           "| file | figure | value | unit | target | command |",
           "|---|---|---:|---|---|---|"]
    for f, r in zip(figures, _rows(figures)):
        cmd = f.command.replace("|", "\\|")
        out.append(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]} | `{cmd}` |")
    return "\n".join(out) + "\n"


def run(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m mecanum.bench.report",
                                     description="Print the benchmark figures as one table.")
    parser.add_argument("directory", type=Path, help="folder of *.json figure files")
    parser.add_argument("--strict", action="store_true",
                        help="exit with status 1 when a figure missed its target")
    args = parser.parse_args(argv)
    try:
        figures = load_figures(args.directory)
    except ReportError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(format_table(figures))
    (args.directory / "report.md").write_text(format_markdown(figures))
    missed = [f for f in figures if f.passed is False]
    if missed:
        print(f"\n{len(missed)} figure(s) missed their target: "
              + ", ".join(f.name for f in missed))
    return 1 if missed and args.strict else 0


def main() -> None:
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
