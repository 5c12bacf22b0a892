"""The robot's parameter table as the host knows it: index, name, unit, range, default.

The firmware is the one source: the core's table is read from ``firmware/core/src/mec_params.c``
(its ``MEC_PARAM_ROW`` rows, symbolic limits resolved from the core's public headers) and the
application's from ``firmware/app/mec_app.c`` (``mec_app_param_table``, whose indices follow the
core's). Nothing is copied by hand; tests/host/params checks the result against what SITL lists
(names, indices, defaults) and against the C tables' row counts.

The firmware tree is found beside the host package (``$MECANUM_FIRMWARE_DIR`` overrides it).
"""

from __future__ import annotations

import ast
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .errors import ParamsError

__all__ = ["ParamSpec", "param_specs", "firmware_dir"]


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of the robot: ``index`` as the standard parameter protocol numbers it,
    ``unit`` the unit its integer value is in, ``min``/``max`` the range the robot accepts
    (a set may still be refused when the whole robot it makes is invalid), ``table`` "robot"
    (the core's robot parameters) or "application"."""

    index: int
    name: str
    unit: str
    min: int
    max: int
    default: int
    description: str
    table: str

    def check(self, value: int) -> str | None:
        """None when value is inside the range, else the reason as a phrase."""
        if not self.min <= value <= self.max:
            return f"{value} is outside the range [{self.min}, {self.max}] {self.unit}"
        return None


def firmware_dir() -> Path:
    env = os.environ.get("MECANUM_FIRMWARE_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[4] / "firmware"


_ROW = re.compile(r'MEC_PARAM_ROW\(\s*(\d+)u,\s*"(\w+)",\s*"([^"]*)",\s*"([^"]*)",\s*[\w\[\]]+,\s*'
                  r'([^,]+),\s*([^,]+),\s*([^)]+)\)', re.S)
_APP_ROW = re.compile(r'\{\s*"(\w+)",\s*([^,]+),\s*([^,]+),\s*([^,]+),\s*"([^"]*)"\s*\}')


def _constants(headers: list[Path]) -> dict[str, int]:
    out = {"INT32_MAX": 2**31 - 1, "INT32_MIN": -(2**31)}
    for h in headers:
        text = h.read_text()
        for name, value in re.findall(r"\b(MEC_\w+)\s*=\s*(-?\d+)", text):
            out[name] = int(value)
        for name, value in re.findall(r"#define\s+(MEC_\w+)\s+\(?(-?\d+)[uUlL]*\)?\s*$", text, re.M):
            out[name] = int(value)
    return out


def _value(expr: str, consts: dict[str, int], where: str) -> int:
    """An integer expression of the C tables: literals, known constants, + and -."""
    text = re.sub(r"\b(\d+)[uU]?[lL]*\b", r"\1", expr.strip())

    def ev(node: ast.AST) -> int:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, int):
            return node.value
        if isinstance(node, ast.Name) and node.id in consts:
            return consts[node.id]
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -ev(node.operand)
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
            a, b = ev(node.left), ev(node.right)
            return a + b if isinstance(node.op, ast.Add) else a - b
        raise ParamsError(f"{where}: cannot evaluate {expr.strip()!r} (an unknown constant?)")

    try:
        return ev(ast.parse(text, mode="eval"))
    except SyntaxError:
        raise ParamsError(f"{where}: cannot evaluate {expr.strip()!r}") from None


def _read(path: Path) -> str:
    try:
        return path.read_text()
    except OSError as exc:
        raise ParamsError(f"the parameter table is read from the firmware sources, and {path} "
                          f"cannot be read ({exc.strerror}); set MECANUM_FIRMWARE_DIR") from None


@lru_cache(maxsize=4)
def _specs(root: str) -> tuple[ParamSpec, ...]:
    fw = Path(root)
    core_src = fw / "core" / "src" / "mec_params.c"
    app_src = fw / "app" / "mec_app.c"
    headers = sorted((fw / "core" / "include" / "mecanum").glob("*.h")) + [fw / "app" / "mec_app.h"]
    consts = _constants([h for h in headers if h.is_file()])
    out: list[ParamSpec] = []
    core_text = _read(core_src)
    for m in _ROW.finditer(core_text):
        idx, name, unit, desc, lo, hi, dflt = m.groups()
        where = f"{core_src.name} row {name}"
        out.append(ParamSpec(int(idx), name, unit, _value(lo, consts, where), _value(hi, consts, where),
                             _value(dflt, consts, where), desc, "robot"))
    if not out or [s.index for s in out] != list(range(len(out))):
        raise ParamsError(f"{core_src}: the parameter rows are not numbered 0 .. N-1")
    app_text = _read(app_src)
    body = app_text.split("mec_app_param_table[MEC_APP_PARAM_COUNT] = {", 1)
    if len(body) != 2:
        raise ParamsError(f"{app_src}: no mec_app_param_table found")
    rows = body[1].split("};", 1)[0]
    base = len(out)
    for k, m in enumerate(_APP_ROW.finditer(rows)):
        name, lo, hi, dflt, unit = m.groups()
        where = f"{app_src.name} row {name}"
        out.append(ParamSpec(base + k, name, unit, _value(lo, consts, where), _value(hi, consts, where),
                             _value(dflt, consts, where), "", "application"))
    if len(out) == base:
        raise ParamsError(f"{app_src}: mec_app_param_table has no rows the host can read")
    return tuple(out)


def param_specs() -> dict[str, ParamSpec]:
    """Every parameter of the robot by name, in index order (core's table, then the
    application's). Raises ParamsError when the firmware sources cannot be read."""
    return {s.name: s for s in _specs(str(firmware_dir()))}
