# firmware/boards/sitl/sitl.mk - SITL: the firmware as a Linux process, its plant and its tests
# (included by the top Makefile after firmware/core.mk and firmware/transport/transport.mk).
#
#   sitl-bin     $(BUILD)/sitl/mecanum-sitl       core + app + protocol + plant, gcc -O2
#   sitl-plant   $(BUILD)/sitl/libmecplant.so     the plant alone, for cffi (tests/sitl/)
#   bench-sitl   real-time factor in lockstep on a 60 s figure-eight -> build/bench/sitl.json
#   sitl-test    firmware/app/ scanned like the core (fw-purity's source and ARM symbol rules), then
#                tests/sitl/c/test_app*.c (application state machine in closed loop with the
#                plant; the application behind MAVLink and CAN) and test_slcan.c (SITL's slcan
#                parser), built and run with gcc -O2, clang -O2 and gcc ASan+UBSan; the SITL
#                program also built with clang, all with the strict warning set FW_WARN
#
# Nothing generated is committed: the MAVLink headers come from transport.mk's proto-gen.

SITL_DIR   := $(ROOT)/firmware/boards/sitl
SITL_APP   := $(ROOT)/firmware/app
SITL_SIM   := $(ROOT)/firmware/sim
SITL_HAL   := $(ROOT)/firmware/hal
SITL_STORE := $(ROOT)/firmware/storage
SITL_OUT   := $(BUILD)/sitl
SITL_APP_SRCS  := $(SITL_APP)/mec_app.c
SITL_SIM_SRCS  := $(SITL_SIM)/plant.c $(SITL_SIM)/plant_params.c
SITL_HDRS  := $(wildcard $(SITL_APP)/*.h $(SITL_SIM)/*.h $(SITL_DIR)/*.h $(SITL_HAL)/*.h $(SITL_STORE)/*.h) $(FW_HDRS)
# The plant and the board are host code (libm, POSIX); the core and the application are the same
# sources as the robot's image, with the same warnings.
SITL_DEFS  := -D_DEFAULT_SOURCE
SITL_BIN_SRCS := $(SITL_DIR)/sitl_main.c $(SITL_DIR)/sitl_hal.c $(SITL_STORE)/mec_storage.c $(SITL_APP)/mec_app_mav.c $(SITL_APP_SRCS) \
                 $(SITL_DIR)/sitl_slcan.c $(SITL_APP)/mec_app_can.c \
                 $(SITL_SIM_SRCS) $(TR_DIR)/mec_link.c $(TR_DIR)/mec_mavlink_status.c $(TR_DIR)/mec_f32.c \
                 $(TR_GEN)/can/mecanum_can.c $(FW_SRCS)
SITL_INC   := -I$(SITL_APP) -I$(SITL_SIM) -I$(SITL_HAL) -I$(SITL_DIR) -I$(SITL_STORE) $(TR_ECHO_INC)

.PHONY: sitl-bin sitl-plant sitl-test
sitl-bin: $(SITL_OUT)/mecanum-sitl
sitl-plant: $(SITL_OUT)/libmecplant.so

define SITL_BIN_RULE
$(2): $(SITL_BIN_SRCS) $(SITL_HDRS) $(TR_C_DEPS) $(TR_GEN)/build_id.txt $(SITL_DIR)/sitl.mk
	@mkdir -p $$(@D)
	$(1) $(FW_WARN) -O2 $(FW_CORE_DEFS) $(SITL_DEFS) $(TR_IDENT_DEFS) $(SITL_INC) $(SITL_BIN_SRCS) -lm -o $$@
endef
$(eval $(call SITL_BIN_RULE,gcc,$(SITL_OUT)/mecanum-sitl))
$(eval $(call SITL_BIN_RULE,clang,$(SITL_OUT)/clang/mecanum-sitl))

$(SITL_OUT)/libmecplant.so: $(SITL_SIM)/plant.c $(SITL_SIM)/plant.h $(SITL_DIR)/sitl.mk
	@mkdir -p $(@D)
	gcc $(FW_WARN) -O2 -fPIC -shared $(SITL_DEFS) $(SITL_SIM)/plant.c -lm -o $@

# ---- C tests of the application, three builds ---------------------------------------------
SITL_TESTS := $(sort $(wildcard $(ROOT)/tests/sitl/c/test_app*.c) $(wildcard $(ROOT)/tests/sitl/c/test_slcan.c))
SITL_TEST_CFGS := gcc clang asan-ubsan
SITL_CC_gcc := gcc
SITL_CC_clang := clang
SITL_CC_asan-ubsan := gcc
SITL_TFLAGS_gcc := -O2
SITL_TFLAGS_clang := -O2
SITL_TFLAGS_asan-ubsan := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all

# Every test links the application, the plant, the MAVLink adapter and the core.
SITL_TEST_SRCS := $(SITL_APP_SRCS) $(SITL_APP)/mec_app_mav.c $(SITL_APP)/mec_app_can.c $(SITL_DIR)/sitl_slcan.c \
                  $(SITL_SIM_SRCS) $(TR_DIR)/mec_link.c \
                  $(TR_DIR)/mec_mavlink_status.c $(TR_DIR)/mec_f32.c $(TR_GEN)/can/mecanum_can.c $(FW_SRCS)
define SITL_TEST_RULES
$(SITL_OUT)/test/$(1)/%: $(ROOT)/tests/sitl/c/%.c $(SITL_TEST_SRCS) $(SITL_HDRS) $(TR_C_DEPS) $(wildcard $(ROOT)/tests/sitl/c/*.h) $(SITL_DIR)/sitl.mk
	@mkdir -p $$(@D)
	$(SITL_CC_$(1)) $(FW_WARN) $(SITL_TFLAGS_$(1)) $(FW_CORE_DEFS) $(SITL_DEFS) $(SITL_INC) \
	  $$< $(SITL_TEST_SRCS) -lcmocka -lm -o $$@
endef
$(foreach c,$(SITL_TEST_CFGS),$(eval $(call SITL_TEST_RULES,$(c))))
SITL_TEST_BINS := $(foreach c,$(SITL_TEST_CFGS),$(patsubst $(ROOT)/tests/sitl/c/%.c,$(SITL_OUT)/test/$(c)/%,$(SITL_TESTS)))

# The application is held to the core's purity rules (no floating point, allocation, volatile
# or absolute addresses), with the same source scan as fw-purity.
# It is also compiled for the ARM parts (no FPU and FPU), and the objects must not reference a
# float/double or allocation helper.
SITL_APP_ARM_OBJS := $(foreach c,cortex-m0plus cortex-m4,$(SITL_OUT)/arm/$(c)/mec_app.o $(SITL_OUT)/arm/$(c)/mec_app_mav.o \
                       $(SITL_OUT)/arm/$(c)/mec_app_can.o)
define SITL_ARM_RULE
$(SITL_OUT)/arm/$(1)/%.o: $(SITL_APP)/%.c $(SITL_HDRS) $(TR_C_DEPS) $(SITL_DIR)/sitl.mk
	@mkdir -p $$(@D)
	$(FW_ARM_CC) $(FW_WARN) $(FW_ARM_FLAGS_COMMON) $(FW_ARM_FLAGS_$(1)) $(FW_CORE_DEFS) $(SITL_INC) -c $$< -o $$@
endef
$(foreach c,cortex-m0plus cortex-m4,$(eval $(call SITL_ARM_RULE,$(c))))
.PHONY: sitl-app-purity
sitl-app-purity: $(SITL_APP_ARM_OBJS)
	@fail=0; $(call FW_SCAN_SRC,$(wildcard $(SITL_APP)/*.[ch])); $(call FW_SCAN_LIB,$(SITL_APP_ARM_OBJS)); \
	if [ $$fail -ne 0 ]; then exit 1; fi; \
	echo "sitl-app-purity: OK ($(words $(wildcard $(SITL_APP)/*.[ch])) files, $(words $(SITL_APP_ARM_OBJS)) ARM objects)"

sitl-test: sitl-app-purity $(SITL_TEST_BINS) $(SITL_OUT)/mecanum-sitl $(SITL_OUT)/clang/mecanum-sitl
	@if [ -z "$(strip $(SITL_TESTS))" ]; then echo "sitl-test: no tests/sitl/c/test_app*.c found"; exit 1; fi
	@failed=""; for t in $(SITL_TEST_BINS); do echo "== $${t#$(SITL_OUT)/test/}"; "$$t" || failed="$$failed $$t"; done; \
	if [ -n "$$failed" ]; then echo "sitl-test: FAILED:$$failed"; exit 1; fi
	@echo "sitl-test: OK ($(words $(SITL_TESTS)) programs x $(words $(SITL_TEST_CFGS)) builds)"

TEST_TARGETS    += sitl-test
PY_TEST_PREREQS += sitl-bin sitl-plant
# SITL from a robot profile converts it through the core's parameter table (cffi, fw-lib).
DEMO_PREREQS    += fw-lib

# ---- benchmark ------------------------------------------------------------------------------
.PHONY: bench-sitl
bench-sitl: sitl-bin
	@mkdir -p $(BUILD)/bench
	$(PY) -m mecanum.sitl.bench --period 60 --out $(BUILD)/bench/sitl.json

BENCH_TARGETS += bench-sitl
