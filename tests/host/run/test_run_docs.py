"""docs/runs.md embeds `mecanum run --help`: it must be the parser's own output."""

from __future__ import annotations

from pathlib import Path

from run_helpers import run_parser


def test_docs_embed_the_current_help(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")  # argparse wraps to the terminal width
    doc = (Path(__file__).resolve().parents[3] / "docs" / "runs.md").read_text()
    block = doc.split("<!-- help:run")[1].split("<!-- /help:run -->")[0]
    embedded = block.split("```\n")[1]
    sub = run_parser()._subparsers._group_actions[0].choices["run"]
    assert embedded == sub.format_help()
