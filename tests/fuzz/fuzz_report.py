"""Summarises the long fuzz run: reads build/fuzz/long/<target>/run.log, the artifacts libFuzzer
left beside it and the run's provenance.json (fuzz_provenance.py record), prints executions,
findings and provenance per target, and writes the figures as a JSON list of {name, value, unit,
command} plus "commit", "sources" and "run" keys (build/bench/fuzz.json) for `make bench`.

usage: fuzz_report.py --dir build/fuzz/long --sources build/fuzz/sources --out build/bench/fuzz.json
                      --command CMD [--goal N] T1 T2 ...
--sources holds <target>.json (fuzz_provenance.py sources) for the current tree: a run whose
sources hash differs is "stale: sources changed since", naming the files. A target whose log
has no final statistics (run not finished), or says the run was interrupted (stopped by a signal,
after which libFuzzer still prints them), is reported from its last count and marked interrupted; a target without a log is reported as not run. A run counts toward the goal (--goal executions, default
10,000,000) only when it is complete, for the current sources, reached the goal and found nothing.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

STATUS = re.compile(r"^#(\d+)\s")
# libFuzzer's fork mode (-fork=N): the parent's status lines, its end after -runs, its exit
FORK_STATUS = re.compile(r"^#(\d+): cov:")
FORK_DONE = re.compile(r"^INFO: fuzzed for (\d+) iterations, wrapping up soon")
FORK_EXIT = re.compile(r"^INFO: exiting: (\d+) time: (\d+)s")
FINAL = re.compile(r"^stat::number_of_executed_units:\s*(\d+)")
RATE = re.compile(r"^stat::average_exec_per_sec:\s*(\d+)")
ARTIFACTS = ("crash-", "leak-", "timeout-", "oom-")


class ReportError(ValueError):
    """A run directory or sources file is missing or malformed."""


def summarise(d: Path) -> tuple[int, int, bool]:
    log = d / "run.log"
    if not log.is_file():
        raise ReportError(f"no fuzz log {log}: run the long run first")
    text = log.read_text(errors="replace")
    execs, final = 0, False
    fork_done = None
    for line in text.splitlines():
        m = FINAL.match(line)
        if m:
            execs, final = int(m.group(1)), True
            continue
        m = STATUS.match(line) or FORK_STATUS.match(line)
        if m and not final:
            execs = max(execs, int(m.group(1)))
            continue
        m = FORK_DONE.match(line)
        if m:
            fork_done = int(m.group(1))
        m = FORK_EXIT.match(line)
        if m and fork_done is not None and m.group(1) == "0":
            # a fork-mode run prints no final statistics of its own (the lines of that form in
            # its log are an inner process's): its end is the parent's count and clean exit
            execs, final = fork_done, True
    # a run stopped by a signal prints its final statistics too
    if "libFuzzer: run interrupted" in text:
        final = False
    findings = sum(1 for p in d.iterdir() if p.name.startswith(ARTIFACTS))
    if findings == 0 and ("ERROR: libFuzzer" in text or re.search(r"^SUMMARY: \w+Sanitizer", text, re.M)):
        findings = 1  # a report without a saved input still counts
    return execs, findings, final


def exec_rate(d: Path) -> int | None:
    """libFuzzer's average executions per second over the run (None when it printed none, or 0
    for a run shorter than a second); for a fork-mode run, its executions over its time."""
    fork_done = None
    for line in (d / "run.log").read_text(errors="replace").splitlines():
        m = FORK_DONE.match(line)
        if m:
            fork_done = int(m.group(1))
        m = FORK_EXIT.match(line)
        if m and fork_done is not None:
            return (fork_done // int(m.group(2)) if int(m.group(2)) > 0 else 0) or None
    for line in (d / "run.log").read_text(errors="replace").splitlines():
        m = RATE.match(line)
        if m:
            return int(m.group(1)) or None
    return None


def _load(path: Path, what: str) -> dict:
    try:
        doc = json.loads(path.read_text())
    except OSError:
        raise ReportError(f"{what} {path} is missing") from None
    except json.JSONDecodeError as e:
        raise ReportError(f"{what} {path} is not valid JSON: {e}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("sources_sha256"), str) \
            or not isinstance(doc.get("files"), dict):
        raise ReportError(f"{what} {path} has no sources_sha256/files")
    return doc


def _names(changed: list[str]) -> str:
    return ", ".join(changed[:6]) + (f" and {len(changed) - 6} more" if len(changed) > 6 else "")


def source_state(run_dir: Path, current_file: Path) -> tuple[str, dict | None, str]:
    """("current" | "stale: ..." | "unknown: ...", the run's provenance or None, a note)."""
    prov_path = run_dir / "provenance.json"
    if not prov_path.is_file():
        return "unknown: the run recorded no provenance", None, ""
    prov = _load(prov_path, "provenance")
    cur = _load(current_file, "current sources")
    old, new = prov["files"], cur["files"]
    changed = sorted(f for f in set(old) | set(new) if old.get(f) != new.get(f))
    if prov["sources_sha256"] == cur["sources_sha256"]:
        # the same code compiled; files that differ differ in comments or layout only
        return "current", prov, (f"comments or layout changed in {_names(changed)}" if changed else "")
    if prov.get("flags") != cur.get("flags"):
        changed.append("(compile flags)")
    return f"stale: sources changed since ({_names(changed) or 'the compiled code'})", prov, ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", required=True, type=Path)
    ap.add_argument("--sources", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--command", required=True)
    ap.add_argument("--goal", type=int, default=10_000_000)
    ap.add_argument("targets", nargs="+")
    a = ap.parse_args(argv)
    if a.goal <= 0:
        print(f"fuzz_report: --goal must be positive, got {a.goal}", file=sys.stderr)
        return 2
    figures = []
    bad = 0
    print(f"{'target':<8} {'executions':>11} {'exec/s':>7} {'findings':>8}  {'run':<11} {'commit':<16} sources")
    try:
        for t in a.targets:
            if not (a.dir / t / "run.log").is_file():
                print(f"{t:<8} {'-':>11} {'-':>7} {'-':>8}  not run")
                figures.append({"name": f"fuzz {t}: counts toward the {a.goal:,}-run goal", "value": "no: not run",
                                "unit": "", "command": f"{a.command} (target {t})", "run": "not run"})
                continue
            execs, findings, final = summarise(a.dir / t)
            state, prov, note = source_state(a.dir / t, a.sources / f"{t}.json")
            bad += findings
            run = "complete" if final else "interrupted"
            commit = "unknown" if prov is None else prov["commit"] + ("-dirty" if prov.get("dirty") else "")
            rate = exec_rate(a.dir / t)
            reasons = [r for r, bad_ in ((run, not final), (state, state != "current"),
                                         (f"{execs:,} runs < {a.goal:,}", execs < a.goal),
                                         (f"{findings} finding(s)", findings > 0)) if bad_]
            goal = "yes" if not reasons else "no: " + "; ".join(reasons)
            short = "unknown" if prov is None else prov["commit"][:10] + ("+dirty" if prov.get("dirty") else "")
            print(f"{t:<8} {execs:>11} {rate if rate is not None else '-':>7} {findings:>8}  {run:<11} "
                  f"{short:<16} {state}{' (' + note + ')' if note else ''}")
            cmd = (prov or {}).get("command") or f"{a.command} (target {t})"
            extra = {"commit": commit, "sources": state + (f" ({note})" if note else ""), "run": run,
                     "sources_sha256": None if prov is None else prov["sources_sha256"],
                     "binary_sha256": None if prov is None else prov.get("binary_sha256")}
            figures.append({"name": f"fuzz {t}: executions", "value": execs, "unit": "runs",
                            "command": cmd, **extra})
            if rate is not None:
                figures.append({"name": f"fuzz {t}: executions per second", "value": rate, "unit": "1/s",
                                "command": cmd, **extra})
            figures.append({"name": f"fuzz {t}: findings (crashes, sanitizer reports, leaks, timeouts)",
                            "value": findings, "unit": "count", "command": cmd, "limit": 0,
                            "pass": findings == 0, **extra})
            figures.append({"name": f"fuzz {t}: counts toward the {a.goal:,}-run goal", "value": goal,
                            "unit": "", "command": cmd, **extra})
    except ReportError as e:
        print(f"fuzz_report: {e}", file=sys.stderr)
        return 2
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(figures, indent=2) + "\n")
    met = [f["name"].split(":")[0][5:] for f in figures if f["name"].endswith("goal") and f["value"] == "yes"]
    print(f"{a.goal:,}-run goal met by: {', '.join(met) if met else 'none'}; figures in {a.out}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
