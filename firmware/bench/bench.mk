# firmware/bench/bench.mk - instruction counts of the control tick on Cortex-M (make bench).
# Included by the top Makefile after firmware/core.mk.
#
#   bench-firmware  counts the fixed-point tick and the float tick on Cortex-M0+, M3 and M4
#                   under unicorn and writes $(BUILD)/bench/firmware.json
#   bench-images    only builds the benchmark images
#   bench-test-images  the images tests/cross/test_arm_*.py need (all of them; a prerequisite
#                   of py-test)
#
# Images, per CPU, in $(BUILD)/bench/elf/<cpu>/ (linked by firmware/bench/bench.ld, no
# start-up code: the emulator calls functions by name):
#   fixed.elf     harness.c + bench_plant.c + the core's libmeccore.a for that CPU
#   float.elf     harness_float.c + float_tick.c + bench_plant.c (no core code)
#   bitexact.elf  the whole libmeccore.a for that CPU, for tests/cross/test_arm_bitexact.py
# Compiler flags per CPU are the core's own (FW_ARM_FLAGS_<cpu> from firmware/core.mk), so the
# float image for Cortex-M4 uses the FPU (-mfloat-abi=hard -mfpu=fpv4-sp-d16) and the M0+ and
# M3 images are soft-float; both images of a CPU share one ABI.

BENCH_DIR  := $(ROOT)/firmware/bench
BENCH_OUT  := $(BUILD)/bench
BENCH_ELF  := $(BENCH_OUT)/elf
BENCH_GEN  := $(BENCH_OUT)/gen
BENCH_CPUS := cortex-m0plus cortex-m3 cortex-m4
BENCH_PROFILE := kit-100mm

BENCH_CC    := arm-none-eabi-gcc
BENCH_WARN  := -std=c99 -Wall -Wextra -Werror -Wconversion -Wsign-conversion -Wdouble-promotion \
               -Wshadow -Wfloat-equal
BENCH_CFLAGS := -O2 -mthumb -ffunction-sections -fdata-sections -fno-common
BENCH_LDFLAGS := -nostartfiles -T $(BENCH_DIR)/bench.ld
BENCH_FLAGS_DEFAULT_cortex-m0plus := -mcpu=cortex-m0plus -mfloat-abi=soft
BENCH_FLAGS_DEFAULT_cortex-m3     := -mcpu=cortex-m3 -mfloat-abi=soft
BENCH_FLAGS_DEFAULT_cortex-m4     := -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16
bench_flags = $(or $(FW_ARM_FLAGS_$(1)),$(BENCH_FLAGS_DEFAULT_$(1)))
BENCH_INC   := -I$(FW_INC) -I$(BENCH_DIR) -I$(BENCH_GEN)
BENCH_HDRS  := $(wildcard $(BENCH_DIR)/*.h) $(wildcard $(FW_INC)/mecanum/*.h)

BENCH_INPUTS := $(BENCH_GEN)/bench_inputs.h
BENCH_IMAGES := $(foreach c,$(BENCH_CPUS),$(BENCH_ELF)/$(c)/fixed.elf $(BENCH_ELF)/$(c)/float.elf \
                                           $(BENCH_ELF)/$(c)/bitexact.elf)

.PHONY: bench-firmware bench-images bench-test-images
bench-images: $(BENCH_IMAGES)
# What tests/cross/test_arm_*.py need.
bench-test-images: $(BENCH_IMAGES)

# The robot parameters and the trajectory come from the profile, through the host package
# (parameter defaults from the core's table, hence the host library).
$(BENCH_INPUTS): $(ROOT)/host/src/mecanum/bench/inputs.py $(ROOT)/host/src/mecanum/fw/params.py \
                 $(ROOT)/host/src/mecanum/profiles.py $(wildcard $(ROOT)/shared/profiles/*.yaml) \
                 $(wildcard $(ROOT)/shared/profiles/motors/*.yaml) $(FW_INC)/mecanum/mec_geometry.h \
                 $(FW_HOST_LIB) $(STAMPS)/venv
	$(PY) -m mecanum.bench.inputs --profile $(BENCH_PROFILE) --out $@

define BENCH_RULES
$(BENCH_ELF)/$(1)/fixed.elf: $(BENCH_DIR)/harness.c $(BENCH_DIR)/bench_plant.c $(BUILD)/arm/$(1)/libmeccore.a \
                             $(BENCH_INPUTS) $(BENCH_HDRS) $(BENCH_DIR)/bench.ld $(BENCH_DIR)/bench.mk
	@mkdir -p $$(@D)
	$(BENCH_CC) $(BENCH_WARN) $(BENCH_CFLAGS) $(call bench_flags,$(1)) $(BENCH_INC) $(BENCH_LDFLAGS) \
	  -Wl,--gc-sections -Wl,-Map=$$@.map $(BENCH_DIR)/harness.c $(BENCH_DIR)/bench_plant.c \
	  $(BUILD)/arm/$(1)/libmeccore.a -lgcc -o $$@

$(BENCH_ELF)/$(1)/float.elf: $(BENCH_DIR)/harness_float.c $(BENCH_DIR)/float_tick.c $(BENCH_DIR)/bench_plant.c \
                             $(BENCH_INPUTS) $(BENCH_HDRS) $(BENCH_DIR)/bench.ld $(BENCH_DIR)/bench.mk
	@mkdir -p $$(@D)
	$(BENCH_CC) $(BENCH_WARN) $(BENCH_CFLAGS) $(call bench_flags,$(1)) $(BENCH_INC) $(BENCH_LDFLAGS) \
	  -Wl,--gc-sections -Wl,-Map=$$@.map $(BENCH_DIR)/harness_float.c $(BENCH_DIR)/float_tick.c \
	  $(BENCH_DIR)/bench_plant.c -lgcc -o $$@
endef
$(foreach c,$(BENCH_CPUS),$(eval $(call BENCH_RULES,$(c))))

# Every core function stays in this image (whole archive, no section garbage collection),
# so the test can call any of them by name.
define BENCH_BITEXACT_RULE
$(BENCH_ELF)/$(1)/bitexact.elf: $(BENCH_DIR)/bitexact.c $(BUILD)/arm/$(1)/libmeccore.a \
                                $(BENCH_HDRS) $(BENCH_DIR)/bench.ld $(BENCH_DIR)/bench.mk
	@mkdir -p $$(@D)
	$(BENCH_CC) $(BENCH_WARN) $(BENCH_CFLAGS) $(call bench_flags,$(1)) $(BENCH_INC) $(BENCH_LDFLAGS) \
	  $(BENCH_DIR)/bitexact.c -Wl,--whole-archive $(BUILD)/arm/$(1)/libmeccore.a \
	  -Wl,--no-whole-archive -lgcc -o $$@
endef
$(foreach c,$(BENCH_CPUS),$(eval $(call BENCH_BITEXACT_RULE,$(c))))

bench-firmware: $(BENCH_IMAGES) $(FW_ARM_LIBS) $(STAMPS)/venv
	$(PY) -m mecanum.bench.firmware --elf-dir $(BENCH_ELF) --lib-dir $(BUILD)/arm \
	  --out $(BENCH_OUT)/firmware.json

BENCH_TARGETS   += bench-firmware
PY_TEST_PREREQS += bench-test-images
