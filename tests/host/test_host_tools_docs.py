"""docs/host-tools.md embeds the help of its commands: each block must be the parser's own."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mecanum.cli import build_parser

DOC = Path(__file__).resolve().parents[2] / "docs" / "host-tools.md"


def _parsers():
    sub = build_parser()._subparsers._group_actions[0].choices
    ps = sub["params"]._subparsers._group_actions[0].choices
    return {"params": sub["params"], "params-list": ps["list"], "params-set": ps["set"],
            "params-load": ps["load"], "report": sub["report"], "compare": sub["compare"], "sitl": sub["sitl"]}


def test_every_embedded_help_is_current(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")  # argparse wraps to the terminal width
    doc = DOC.read_text()
    keys = re.findall(r"<!-- help:([\w-]+) ", doc)
    parsers = _parsers()
    assert sorted(keys) == sorted(parsers)
    for key in keys:
        block = doc.split(f"<!-- help:{key} ")[1].split(f"<!-- /help:{key} -->")[0]
        embedded = block.split("```\n")[1]
        assert embedded == parsers[key].format_help(), key


def test_readme_links_the_document():
    readme = (DOC.parents[1] / "README.md").read_text()
    if "docs/host-tools.md" not in readme:
        pytest.fail("README.md's documentation list does not link docs/host-tools.md")
