"""Helpers of the STM32F4 image tests: paths, the image tool module, independent readers."""
from __future__ import annotations

import importlib.util
import re
import tomllib
from pathlib import Path

import pytest

from mecanum.link.identity import checkout_build_hash

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "build" / "stm32f4"
TOOLS = ROOT / "firmware" / "boards" / "stm32f4" / "tools"
VARIANTS = {"robot": (1, "stm32f405-robot"), "qemu": (2, "qemu-netduinoplus2")}


def image(variant: str, ext: str) -> Path:
    p = OUT / variant / f"mec_{variant}.{ext}"
    if not p.is_file():
        pytest.fail(f"{p} is missing: run `make firmware` first (the top Makefile's py-test does)")
    return p


def load_tool(name: str):
    spec = importlib.util.spec_from_file_location(name, TOOLS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


def fw_version() -> str:
    return tomllib.loads((ROOT / "host" / "pyproject.toml").read_text())["project"]["version"]


def protocol_hash32() -> int:
    text = (ROOT / "build" / "gen" / "mec_protocol_hash.h").read_text()
    return int(re.search(r"MEC_PROTOCOL_HASH32 (0x[0-9a-fA-F]+)u", text).group(1), 16)


def git_head64() -> int | None:
    return checkout_build_hash(ROOT)
