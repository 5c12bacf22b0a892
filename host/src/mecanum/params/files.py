"""Parameter files: save, load and diff (YAML).

A parameter file is YAML, one entry per parameter, as ``save`` writes it::

    # parameters of the robot at tcp:127.0.0.1:5760 (firmware 0.1.0), 2026-12-14 19:20:00 UTC
    parameters:
    - name: WHEEL_R_UM
      value: 10000
      unit: um
      range: [2000, 1000000]

``name`` and ``value`` are required; ``unit`` and ``range`` are written from the robot's
table (mecanum.params.table) and, when present in a file that is loaded, must agree with it,
so that a file written for other firmware is caught rather than half applied.

``load`` checks every entry before it sends anything: a file with one unknown name, one value
that is not an integer, outside its range or that cannot travel in PARAM_SET's float field,
is refused whole. It then sets only the parameters whose value differs from the robot's, in
file order; a set the robot refuses because the robot it would make is invalid for now (a
geometry error: two parameters that must change together) is retried after the others.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .client import ParamClient, float_carries
from .errors import ParamFileError, ParamRefused, ParamsError
from .table import ParamSpec, param_specs

__all__ = ["save", "read_file", "check_entries", "load", "diff", "Difference", "LoadResult",
           "file_document"]


def file_document(values: dict[str, int], specs: dict[str, ParamSpec] | None = None) -> dict[str, Any]:
    """The YAML document of a parameter set (unit and range where the table knows them)."""
    specs = param_specs() if specs is None else specs
    out = []
    for name, value in values.items():
        e: dict[str, Any] = {"name": name, "value": int(value)}
        s = specs.get(name)
        if s is not None:
            e["unit"] = s.unit
            e["range"] = [s.min, s.max]
        out.append(e)
    return {"parameters": out}


def _dump(doc: dict[str, Any], header: str) -> str:
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    def flow_list(dumper, data):
        return dumper.represent_sequence("tag:yaml.org,2002:seq", data,
                                         flow_style=all(isinstance(x, int) for x in data))

    Dumper.add_representer(list, flow_list)
    return header + yaml.dump(doc, Dumper=Dumper, sort_keys=False, default_flow_style=False)


def save(client: ParamClient, path: str | Path) -> dict[str, int]:
    """Reads every parameter of the robot and writes them to path. Returns the values."""
    values = client.list()
    stamp = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    header = (f"# parameters of the robot at {client.address}"
              + (f" (firmware {client.firmware_version})" if client.firmware_version else "")
              + f", {stamp}\n")
    text = _dump(file_document(values), header)
    p = Path(path)
    try:
        p.write_text(text)
    except OSError as exc:
        raise ParamsError(f"cannot write {p}: {exc.strerror}") from None
    return values


def read_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """The entries of a parameter file by name, in file order (each a dict with value and the
    optional unit and range). Raises ParamFileError naming the file, the line or the entry."""
    import yaml

    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise ParamFileError(f"parameter file {p} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamFileError(f"cannot read parameter file {p}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ParamFileError(f"{p} does not parse as YAML{where}: {problem}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("parameters"), list):
        raise ParamFileError(f"{p} is not a parameter file: it needs a top-level 'parameters' list "
                             "(as mecanum params save writes)")
    out: dict[str, dict[str, Any]] = {}
    for k, e in enumerate(doc["parameters"], start=1):
        if not isinstance(e, dict) or "name" not in e or "value" not in e:
            raise ParamFileError(f"{p}: entry {k} must be a mapping with 'name' and 'value'")
        name = e["name"]
        if not isinstance(name, str):
            raise ParamFileError(f"{p}: entry {k}: name must be a string, got {name!r}")
        extra = sorted(set(e) - {"name", "value", "unit", "range"})
        if extra:
            raise ParamFileError(f"{p}: entry {k} ({name}): unknown keys {extra}")
        if name in out:
            raise ParamFileError(f"{p}: entry {k}: {name} appears twice")
        out[name] = dict(e, entry=k)
    return out


def check_entries(path: str | Path, entries: dict[str, dict[str, Any]], robot: dict[str, int],
                  specs: dict[str, ParamSpec] | None = None) -> dict[str, int]:
    """The values of the file's entries after checking each against the robot's names and the
    table's types, units and ranges. Raises ParamFileError listing every bad entry."""
    specs = param_specs() if specs is None else specs
    problems: list[str] = []
    values: dict[str, int] = {}
    for name, e in entries.items():
        v = e["value"]
        s = specs.get(name)
        tag = f"entry {e['entry']} ({name})"
        if name not in robot:
            problems.append(f"{tag}: the robot has no such parameter")
            continue
        if isinstance(v, bool) or not isinstance(v, int):
            problems.append(f"{tag}: value must be an integer, got {v!r}")
            continue
        if not -(2**31) <= v < 2**31:
            problems.append(f"{tag}: {v} does not fit an int32")
            continue
        if s is not None:
            why = s.check(v)
            if why is not None:
                problems.append(f"{tag}: {why}")
                continue
            if "unit" in e and e["unit"] != s.unit:
                problems.append(f"{tag}: unit {e['unit']!r} but the robot's is {s.unit!r}")
                continue
        if not float_carries(v):
            problems.append(f"{tag}: {v} cannot travel exactly in PARAM_SET's float field")
            continue
        values[name] = v
    if problems:
        n = len(problems)
        raise ParamFileError(f"{path}: {n} bad entr{'y' if n == 1 else 'ies'}, nothing was sent: "
                             + "; ".join(problems))
    return values


@dataclass
class LoadResult:
    """What load did: changed maps name -> (old, new); unchanged counts entries already equal."""

    changed: dict[str, tuple[int, int]] = field(default_factory=dict)
    unchanged: int = 0


def load(client: ParamClient, path: str | Path) -> LoadResult:
    """Sets the robot's parameters to the file's, sending only those that differ.

    Raises ParamFileError (nothing sent) when the file or an entry is bad; ParamRefused when
    the robot refuses a value for good (the parameters set before it stay set; the message
    names them).
    """
    entries = read_file(path)
    robot = client.list()
    values = check_entries(path, entries, robot)
    todo = [(n, v) for n, v in values.items() if robot[n] != v]
    res = LoadResult(unchanged=len(values) - len(todo))
    while todo:
        deferred: list[tuple[str, int, ParamRefused]] = []
        for name, v in todo:
            try:
                client.set(name, v)
                res.changed[name] = (robot[name], v)
            except ParamRefused as exc:
                if exc.code is not None and 200 <= exc.code < 300:
                    deferred.append((name, v, exc))  # a geometry that needs a later entry first
                else:
                    raise _partial(exc, res) from None
        if len(deferred) == len(todo):
            raise _partial(deferred[0][2], res) from None
        todo = [(n, v) for n, v, _ in deferred]
    return res


def _partial(exc: ParamRefused, res: LoadResult) -> ParamRefused:
    done = ", ".join(res.changed) or "none"
    return ParamRefused(f"{exc} (set before the refusal: {done})", exc.code, exc.kept)


@dataclass(frozen=True)
class Difference:
    """One difference between a file and the robot; file or robot is None when the parameter
    is only on the other side."""

    name: str
    file: Any
    robot: int | None

    def line(self) -> str:
        if self.robot is None:
            return f"{self.name}: file {self.file!r}, not on the robot"
        if self.file is None:
            return f"{self.name}: robot {self.robot}, not in the file"
        return f"{self.name}: file {self.file!r}, robot {self.robot}"


def diff(entries: dict[str, dict[str, Any]], robot: dict[str, int]) -> list[Difference]:
    """Differences between a file's entries and the robot's values: file order first, then the
    robot's parameters the file does not name."""
    out = [Difference(n, e["value"], robot.get(n)) for n, e in entries.items()
           if n not in robot or robot[n] != e["value"] or isinstance(e["value"], bool)]
    out += [Difference(n, None, v) for n, v in robot.items() if n not in entries]
    return out
