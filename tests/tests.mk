# ---- cross-checks of the firmware core against the host model -----------------
# Included by the top Makefile after firmware/core.mk.
#
#   make vectors   golden vectors from the double-precision model -> build/vectors/
#
# The CMocka replays (tests/firmware/test_golden_*.c, built and run by the rules in
# firmware/core.mk with MEC_VECTORS_DIR=build/vectors) need the vectors, and the
# cffi tests in tests/cross/ need the host build of the core (fw-lib).

VECTORS_DIR := $(BUILD)/vectors
# The vectors change when the generator, the model, a profile or the core (its parameter
# table, read through the binding) changes.
VECTOR_DEPS := $(wildcard host/src/mecanum/fw/*.py) \
               $(wildcard host/src/mecanum/model/*.py) \
               $(wildcard host/src/mecanum/profiles.py) \
               $(wildcard shared/profiles/*.yaml shared/profiles/*/*.yaml \
                          shared/profiles/*.yml shared/profiles/*/*.yml)

FW_TEST_PREREQS += vectors
PY_TEST_PREREQS += fw-lib

.PHONY: vectors
vectors: $(VECTORS_DIR)/.stamp

$(VECTORS_DIR)/.stamp: $(VECTOR_DEPS) $(STAMPS)/venv $(BUILD)/host/libmeccore.so
	@mkdir -p $(VECTORS_DIR)
	$(PY) -m mecanum.fw.vectors --out $(VECTORS_DIR)
	@touch $@
