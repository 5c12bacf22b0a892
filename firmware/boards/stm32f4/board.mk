# firmware/boards/stm32f4/board.mk - the STM32F405 images (included by the top Makefile after
# firmware/core.mk and firmware/transport/transport.mk, whose FW_* and TR_* variables it uses).
#
#   firmware     build/stm32f4/<variant>/mec_<variant>.{elf,hex,bin} for the variants robot
#                (the controller) and qemu (netduinoplus2), then prints flash and RAM use and
#                the worst-case stack depth; fails above 64 KiB flash or 16 KiB RAM
#   flash        programs the robot image through the host package (python -m mecanum.image, mecanum firmware flash) (pyocd, openocd or st-flash);
#                without a tool or a probe it fails and prints the exact command
#   hil-plant    build/hil/libmecqemuplant.so: the host-side plant of the QEMU image's plant link
#                (hil/qemu_plant.c with firmware/sim's plant and the core's parameter table), for
#                the host package (mecanum.hil, cffi); the HIL tests (tests/hil/) need it
#   board-test   host tests: storage (CMocka, power loss at every word), board tables and
#                their arithmetic (CMocka); appended to TEST_TARGETS. The pytest files in
#                tests/board/ (image header, QEMU boot) need `firmware` (PY_TEST_PREREQS).
#
# Strictness: everything is built with FW_WARN, except startup.c without -pedantic (see its
# header: the vector table's stack pointer entry and the naked fault vectors) and MAVLink's own
# headers, included with -isystem as in transport.mk.

B4_DIR   := $(ROOT)/firmware/boards/stm32f4
B4_OUT   := $(BUILD)/stm32f4
B4_TOOLS := $(B4_DIR)/tools
B4_CC    := arm-none-eabi-gcc
B4_OBJCOPY := arm-none-eabi-objcopy
B4_CPU   := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
B4_VARIANTS := robot qemu
B4_ID_robot   := 1
B4_ID_qemu    := 2
B4_NAME_robot := stm32f405-robot
B4_NAME_qemu  := qemu-netduinoplus2
B4_FLASH_LIMIT := 65536
B4_RAM_LIMIT   := 16384

B4_INC = -I$(B4_DIR) $(B4_APP_INC) -I$(ROOT)/firmware/hal -I$(ROOT)/firmware/storage -I$(FW_INC) \
          -I$(TR_GEN) -I$(TR_GEN)/can -I$(TR_DIR) -isystem $(TR_GEN)/mavlink
# Two MAVLink channels (receive, transmit) instead of the default four: RAM. The MAVLink message
# table cut to the messages the image's sources name (tools/mav_crcs.py): 2.8 KiB of flash.
B4_CRCS := $(B4_OUT)/gen/mav_crcs.h
B4_DEFS := $(FW_CORE_DEFS) $(TR_IDENT_DEFS) -DMAVLINK_COMM_NUM_BUFFERS=2 -include $(B4_CRCS)
# The core at -O2, as measured by the ARM bench (firmware/bench/); everything else for size,
# which keeps the image with the application layer inside 64 KiB (76 KiB at -O2 throughout).
B4_OPT_COMMON := -ffunction-sections -fdata-sections -fno-common -fstack-usage -g -Wa,--fatal-warnings
B4_OPT_CORE ?= -O2
B4_OPT ?= -Os
B4_CFLAGS = $(FW_WARN) $(B4_CPU) $(B4_OPT) $(B4_OPT_COMMON) $(B4_DEFS) $(B4_INC)
# MEC_CORE_SETUP_FOR_SIZE: the set-up and telemetry functions inside the tick's files are built
# for size too (MEC_SETUP_FN, src/mec_ctl_fast.h); what the tick runs stays at -O2.
B4_CFLAGS_CORE = $(FW_WARN) $(B4_CPU) $(B4_OPT_CORE) $(B4_OPT_COMMON) -DMEC_CORE_SETUP_FOR_SIZE $(B4_DEFS) $(B4_INC)
# Core files that only run when parameters change or a trajectory arrives (geometry, its wide
# arithmetic, the parameter table, the upload session), never in the tick, and the out-of-line
# saturating helpers (mec_fix.c: the core inlines its own copies, MEC_FIX_INLINE; only the
# application and the transport call these): built for size like the rest. Integer code
# without undefined behaviour gives the same results at any -O level.
B4_CORE_SETUP_SRCS := $(addprefix $(ROOT)/firmware/core/src/,mec_geometry.c mec_geom_wide.c mec_params.c mec_upload.c mec_fix.c)
B4_CFLAGS_STARTUP = $(filter-out -pedantic,$(FW_WARN)) $(B4_CPU) $(B4_OPT) $(B4_OPT_COMMON) -fno-tree-loop-distribute-patterns \
                     $(B4_DEFS) $(B4_INC)

# The application layer (firmware/app/) is a library without a main loop of its own; main_app.c
# boots the board and drives it.
B4_APP_SRCS := $(sort $(wildcard $(ROOT)/firmware/app/*.c))
B4_MAIN := $(B4_DIR)/main_app.c
B4_APP_INC := -I$(ROOT)/firmware/app
# Stack reserved: the measured worst case (printed by `make firmware`: 4624 B; the application's
# tick runs in the main loop) plus about 15 %.
B4_STACK_BYTES := 5280

B4_COMMON_SRCS := $(B4_DIR)/hal_stm32f4.c $(B4_DIR)/board_check.c $(B4_MAIN) $(B4_APP_SRCS) \
                  $(ROOT)/firmware/storage/mec_storage.c \
                  $(TR_DIR)/mec_link.c $(TR_DIR)/mec_mavlink_status.c $(TR_DIR)/mec_f32.c \
                  $(TR_GEN)/can/mecanum_can.c $(FW_SRCS)
B4_CRCS_SCAN = $(B4_COMMON_SRCS) $(wildcard $(TR_DIR)/*.h $(ROOT)/firmware/app/*.h $(B4_DIR)/*.h)
$(B4_CRCS): $(TR_GEN)/mavlink/.stamp $(B4_TOOLS)/mav_crcs.py $(B4_CRCS_SCAN) $(STAMPS)/venv
	@mkdir -p $(@D)
	$(PY) $(B4_TOOLS)/mav_crcs.py --gen $(TR_GEN)/mavlink --dialect mecanum $(filter %.c %.h,$(B4_CRCS_SCAN)) > $@.part
	mv $@.part $@
B4_OBJ := $(B4_OUT)/obj
b4_obj = $(B4_OBJ)/common/$(subst /,_,$(patsubst $(ROOT)/%,%,$(patsubst $(BUILD)/%,build/%,$(1:.c=.o))))
B4_COMMON_OBJS := $(foreach s,$(B4_COMMON_SRCS),$(call b4_obj,$(s)))
B4_DEPS := $(B4_CRCS) $(TR_GEN)/mavlink/.stamp $(TR_GEN)/mec_protocol_hash.h $(TR_GEN)/can/mecanum_can.c \
           $(wildcard $(B4_DIR)/*.h $(ROOT)/firmware/hal/*.h $(ROOT)/firmware/storage/*.h $(TR_DIR)/*.h) \
           $(wildcard $(ROOT)/firmware/app/*.h) $(FW_HDRS) $(B4_DIR)/board.mk $(TR_GEN)/build_id.txt

define B4_OBJ_RULE
$(call b4_obj,$(1)): $(1) $(B4_DEPS)
	@mkdir -p $$(@D)
	$(B4_CC) $(if $(filter $(1),$(filter-out $(B4_CORE_SETUP_SRCS),$(FW_SRCS))),$(B4_CFLAGS_CORE),$(B4_CFLAGS)) -c $$< -o $$@
endef
$(foreach s,$(B4_COMMON_SRCS),$(eval $(call B4_OBJ_RULE,$(s))))

$(B4_OBJ)/common/startup.o: $(B4_DIR)/startup.c $(B4_DEPS)
	@mkdir -p $(@D)
	$(B4_CC) $(B4_CFLAGS_STARTUP) -c $< -o $@

define B4_VARIANT_RULES
$(B4_OBJ)/$(1)/board_$(1).o: $(B4_DIR)/board_$(1).c $(B4_DEPS)
	@mkdir -p $$(@D)
	$(B4_CC) $(B4_CFLAGS) -c $$< -o $$@
$(B4_OBJ)/$(1)/image_header.o: $(B4_DIR)/image_header.c $(B4_DEPS)
	@mkdir -p $$(@D)
	$(B4_CC) $(B4_CFLAGS) -DMEC_BOARD_ID=$(B4_ID_$(1)) '-DMEC_BOARD_NAME="$(B4_NAME_$(1))"' -c $$< -o $$@
B4_OBJS_$(1) := $(B4_COMMON_OBJS) $(B4_OBJ)/common/startup.o $(B4_OBJ)/$(1)/board_$(1).o $(B4_OBJ)/$(1)/image_header.o
$(B4_OUT)/$(1)/mec_$(1).elf: $$(B4_OBJS_$(1)) $(B4_DIR)/stm32f405.ld $(ROOT)/host/src/mecanum/image.py $(STAMPS)/venv
	@mkdir -p $$(@D)
	$(B4_CC) $(B4_CPU) -T $(B4_DIR)/stm32f405.ld -Wl,--defsym=STACK_BYTES=$(B4_STACK_BYTES) \
	  -nostartfiles --specs=nano.specs -Wl,--gc-sections -Wl,-Map=$$(@D)/mec_$(1).map \
	  $$(B4_OBJS_$(1)) -lc -lgcc -o $$(@D)/mec_$(1).unpatched.elf
	$(PY) -m mecanum.image patch $$(@D)/mec_$(1).unpatched.elf $$@
$(B4_OUT)/$(1)/mec_$(1).hex: $(B4_OUT)/$(1)/mec_$(1).elf
	$(B4_OBJCOPY) -O ihex $$< $$@
$(B4_OUT)/$(1)/mec_$(1).bin: $(B4_OUT)/$(1)/mec_$(1).elf
	$(B4_OBJCOPY) -O binary --gap-fill 0xFF $$< $$@
endef
$(foreach v,$(B4_VARIANTS),$(eval $(call B4_VARIANT_RULES,$(v))))

B4_IMAGES := $(foreach v,$(B4_VARIANTS),$(foreach e,elf hex bin,$(B4_OUT)/$(v)/mec_$(v).$(e)))

# Indirect calls for the stack walk: every function-pointer call site of the image, with the
# functions it can reach (the walk refuses an indirect call site that is not listed here).
B4_INDIRECT := mec_upload_on_end=check_segments main=none board_timer_irq=tick_isr emit=send_mav

.PHONY: firmware flash board-test
firmware: $(B4_IMAGES)
	@for v in $(B4_VARIANTS); do \
	  $(PY) -m mecanum.image size $(B4_OUT)/$$v/mec_$$v.elf \
	    --flash-limit $(B4_FLASH_LIMIT) --ram-limit $(B4_RAM_LIMIT) || exit 1; \
	done
	@$(foreach v,$(B4_VARIANTS),$(PY) $(B4_TOOLS)/stack_depth.py --elf $(B4_OUT)/$(v)/mec_$(v).elf \
	    $(foreach o,$(B4_OBJS_$(v)),--su $(o:.o=.su)) \
	    --stack-bytes $(B4_STACK_BYTES) $(foreach i,$(B4_INDIRECT),--indirect $(i)) &&) true

flash: $(B4_OUT)/robot/mec_robot.hex
	$(PY) -m mecanum.image flash $<

# ---- host tests -------------------------------------------------------------------------------
B4_TEST_OUT := $(BUILD)/board-test
B4_TEST_CORE := $(BUILD)/fwtest/asan-ubsan/libmeccore.a
B4_TEST_FLAGS := $(FW_WARN) -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all \
                 -I$(B4_DIR) -I$(ROOT)/firmware/hal -I$(ROOT)/firmware/storage -I$(FW_INC)
$(B4_TEST_OUT)/test_storage: $(ROOT)/tests/board/test_storage.c $(ROOT)/firmware/storage/mec_storage.c \
                             $(ROOT)/firmware/storage/mec_storage.h $(ROOT)/firmware/hal/mec_hal.h $(B4_TEST_CORE)
	@mkdir -p $(@D)
	gcc $(B4_TEST_FLAGS) $(ROOT)/tests/board/test_storage.c $(ROOT)/firmware/storage/mec_storage.c \
	  $(B4_TEST_CORE) -lcmocka -o $@
$(B4_TEST_OUT)/test_board_%: $(ROOT)/tests/board/test_board.c $(B4_DIR)/board_check.c $(B4_DIR)/board_%.c \
                             $(B4_DIR)/board.h $(B4_TEST_CORE)
	@mkdir -p $(@D)
	gcc $(B4_TEST_FLAGS) -DBOARD_UNDER_TEST=\"$*\" $(ROOT)/tests/board/test_board.c $(B4_DIR)/board_check.c \
	  $(B4_DIR)/board_$*.c $(B4_TEST_CORE) -lcmocka -o $@

B4_TEST_BINS := $(B4_TEST_OUT)/test_storage $(foreach v,$(B4_VARIANTS),$(B4_TEST_OUT)/test_board_$(v))
board-test: $(B4_TEST_BINS)
	@for t in $(B4_TEST_BINS); do echo "== $${t##*/}"; $$t || exit 1; done
	@echo "board-test: OK ($(words $(B4_TEST_BINS)) programs)"

# $(B4_TEST_CORE) is built by the rules of firmware/core.mk (the sanitizer build of the core).
TEST_TARGETS    += board-test
PY_TEST_PREREQS += firmware

# ---- host-side plant of the QEMU runs ------------------------------------------------------------
# Host code: the same plant sources SITL links, with SITL's compiler, optimisation and defines, so
# that both runs step the same doubles (docs/hil.md).
B4_HIL_OUT := $(BUILD)/hil
B4_HIL_SRCS := $(B4_DIR)/hil/qemu_plant.c $(ROOT)/firmware/sim/plant.c $(ROOT)/firmware/sim/plant_params.c $(FW_SRCS)
$(B4_HIL_OUT)/libmecqemuplant.so: $(B4_HIL_SRCS) $(B4_DIR)/hil/qemu_plant.h $(wildcard $(ROOT)/firmware/sim/*.h) \
                                  $(FW_HDRS) $(ROOT)/firmware/hal/mec_hal.h $(B4_DIR)/board.mk
	@mkdir -p $(@D)
	gcc $(FW_WARN) -O2 -fPIC -shared $(FW_CORE_DEFS) -D_DEFAULT_SOURCE -I$(B4_DIR)/hil -I$(ROOT)/firmware/sim \
	  -I$(ROOT)/firmware/hal -I$(FW_INC) $(B4_HIL_SRCS) -lm -o $@

.PHONY: hil-plant
hil-plant: $(B4_HIL_OUT)/libmecqemuplant.so
PY_TEST_PREREQS += hil-plant
