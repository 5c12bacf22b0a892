"""Summarises the long fuzz run: reads build/fuzz/long/<target>/run.log and the artifacts
libFuzzer left beside it, prints executions and findings per target, and writes the figures
as a JSON list of {name, value, unit, command} (build/bench/fuzz.json) for `make bench`.

usage: fuzz_report.py --dir build/fuzz/long --out build/bench/fuzz.json --command CMD T1 T2 ...
A target whose log has no final statistics (run not finished) is reported from its last
status line and marked as interrupted; a missing log is an error.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

STATUS = re.compile(r"^#(\d+)\s")
FINAL = re.compile(r"^stat::number_of_executed_units:\s*(\d+)")
ARTIFACTS = ("crash-", "leak-", "timeout-", "oom-")


def summarise(d: Path) -> tuple[int, int, bool]:
    log = d / "run.log"
    if not log.is_file():
        raise FileNotFoundError(f"no fuzz log {log}: run the long run first")
    execs, final = 0, False
    for line in log.read_text(errors="replace").splitlines():
        m = FINAL.match(line)
        if m:
            execs, final = int(m.group(1)), True
            continue
        m = STATUS.match(line)
        if m and not final:
            execs = max(execs, int(m.group(1)))
    text = log.read_text(errors="replace")
    findings = sum(1 for p in d.iterdir() if p.name.startswith(ARTIFACTS))
    if findings == 0 and ("ERROR: libFuzzer" in text or re.search(r"^SUMMARY: \w+Sanitizer", text, re.M)):
        findings = 1  # a report without a saved input still counts
    return execs, findings, final


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--command", required=True)
    ap.add_argument("targets", nargs="+")
    a = ap.parse_args()
    figures = []
    bad = 0
    print(f"{'target':<10} {'executions':>12} {'findings':>8}  run")
    for t in a.targets:
        execs, findings, final = summarise(a.dir / t)
        bad += findings
        state = "complete" if final else "interrupted"
        print(f"{t:<10} {execs:>12} {findings:>8}  {state}")
        cmd = f"{a.command} (target {t})"
        figures.append({"name": f"fuzz {t}: executions", "value": execs, "unit": "runs", "command": cmd})
        figures.append({"name": f"fuzz {t}: findings (crashes, sanitizer reports, leaks, timeouts)",
                        "value": findings, "unit": "count", "command": cmd})
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"fuzz-long: figures in {a.out}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
