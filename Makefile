# Top-level build for the Mecanum robot controller: firmware, host tools, tests.
#
#   make demo    run the main job on the simulated robot (installs what it needs)
#   make test    run every test (installs what it needs)
#   make bench   print the performance figures and write build/bench/*.json
#
# Each area keeps its own rules in a make fragment next to its sources; the
# fragments append their targets to TEST_TARGETS and BENCH_TARGETS.

SHELL       := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

ROOT    := $(abspath .)
BUILD   := $(ROOT)/build
STAMPS  := $(BUILD)/.stamp
VENV    := $(ROOT)/.venv
PY      := $(VENV)/bin/python
PYTEST_JOBS ?= 2

# Debian packages the project needs: the ARM toolchain and C library, QEMU,
# CMocka for the C unit tests, clang with its sanitizer and libFuzzer runtimes (only
# recommended by the clang package, so named here), Python.
APT_PKGS := build-essential gcc-arm-none-eabi libnewlib-arm-none-eabi \
            qemu-system-arm libcmocka-dev clang libclang-rt-14-dev python3 python3-venv python3-dev

TEST_TARGETS  :=
BENCH_TARGETS :=

.PHONY: help setup test demo bench clean py-test
help:
	@echo "make demo   - run the main job on the simulated robot"
	@echo "make test   - run every test"
	@echo "make bench  - print performance figures (JSON in build/bench/)"
	@echo "make setup  - install the toolchain (apt) and the host package (.venv)"
	@echo "make clean  - remove build products"

# ---- setup -------------------------------------------------------------------
# apt: only packages that are missing are installed, so a prepared machine
# (or a non-root user with everything present) never needs privileges.
$(STAMPS)/apt: Makefile
	@missing=""; for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y --no-install-recommends $$missing; \
	fi
	@mkdir -p $(@D) && touch $@

# The virtual environment is pinned by host/requirements.lock (the whole
# dependency tree, installed with --no-deps so that nothing outside it comes in:
# MAVProxy's GUI and map dependencies, for instance, are left out on purpose);
# the host package itself is installed editable on top.
$(STAMPS)/venv: host/pyproject.toml host/requirements.lock $(STAMPS)/apt
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -r host/requirements.lock
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e host
	@mkdir -p $(@D) && touch $@

setup: $(STAMPS)/apt $(STAMPS)/venv

-include firmware/core.mk
-include firmware/bench/bench.mk
-include tests/tests.mk
-include firmware/transport/transport.mk
-include tests/fault/fault.mk
-include firmware/boards/sitl/sitl.mk
-include firmware/boards/stm32f4/board.mk
-include tests/fuzz/fuzz.mk
-include host/bench.mk

# ---- test --------------------------------------------------------------------
# pytest's exit code 5 (no tests collected) is a failure here: a test command
# that runs nothing must not pass.
py-test: setup $(PY_TEST_PREREQS)
	$(PY) -m pytest -q -n $(PYTEST_JOBS) -p no:cacheprovider tests

test: setup $(TEST_TARGETS) py-test

# ---- demo --------------------------------------------------------------------
# The demo drives the SITL program (firmware/boards/sitl/sitl.mk).
DEMO_PREREQS += sitl-bin
demo: setup $(DEMO_PREREQS)
	$(PY) -m mecanum demo --out $(BUILD)/demo

# ---- bench -------------------------------------------------------------------
bench: setup $(BENCH_TARGETS)
	$(PY) -m mecanum.bench.report $(BUILD)/bench

clean:
	rm -rf $(BUILD)
