# firmware/transport/transport.mk - protocol code generated from shared/protocol/ (included by
# the top Makefile).
#
#   proto-gen    build/gen/mavlink/    MAVLink 2 C headers (pymavlink's mavgen) for mecanum.xml
#                build/gen/can/        CAN codec (cantools generate_c_source) for mecanum.dbc
#                build/gen/mec_protocol_hash.h   hash of the canonical form of both files
#                build/gen/transport/mec_dispatch.c   per-message decode/re-encode table
#   proto-echo   build/transport/<cc>/mec_proto_echo: decodes frames from stdin with the
#                generated code and re-encodes them (the C side of tests/protocol/)
#   proto-robot  build/transport/<cc>/mec_link_robot: the core's upload session behind the
#                MAVLink and CAN adapters (mec_link.c), driven over stdin/stdout by the host
#   proto-test   all of the above with gcc and clang and the strict warning set
#   bench-protocol  upload time and wire efficiency, windowed vs mission protocol
#                -> build/bench/protocol.json (mecanum.link.bench)
#   bench-protocol-live  the same upload over loopback TCP to SITL with injected latency
#                -> build/bench/protocol-live.json (mecanum.link.bench_live; about 90 s)
#
# Nothing generated is committed: every file here is rebuilt when a definition, the generator
# script or the pinned pymavlink/cantools change.
#
# Strictness: our sources and cantools' output build with the core's warning set (FW_WARN of
# firmware/core.mk, included before this file). MAVLink's own C library (checksum.h, mavlink_helpers.h,
# mavlink_conversions.h and the headers of common.xml) is not clean under -Wconversion and
# -pedantic (anonymous unions, int-to-uint16 in the CRC, enum values above INT_MAX, addresses
# of packed members), so its directory is included with -isystem: the warnings stay on for
# every line we own, including the code that calls into MAVLink.

TR_DIR   := $(ROOT)/firmware/transport
TR_PROTO := $(ROOT)/shared/protocol
TR_GEN   := $(BUILD)/gen
TR_XML   := $(TR_PROTO)/mecanum.xml
TR_DBC   := $(TR_PROTO)/mecanum.dbc
TR_DEFS  := $(TR_XML) $(TR_DBC)
TR_LINK_PY := $(wildcard $(ROOT)/host/src/mecanum/link/*.py)
TR_WARN  := $(FW_WARN)
TR_CCS   := gcc clang
# Identity of the firmware programs built here: the host package's version and the first 64
# bits of the source commit (0 outside a git checkout).
TR_FW_VERSION := $(shell sed -n 's/^version = "\([0-9.]*\)"/\1/p' $(ROOT)/host/pyproject.toml)
TR_GIT_HEAD   := $(shell git -C $(ROOT) rev-parse HEAD 2>/dev/null | cut -c1-16)
TR_BUILD_HASH := 0x$(or $(TR_GIT_HEAD),0)
TR_IDENT_DEFS := -DMEC_FW_VERSION_MAJOR=$(word 1,$(subst ., ,$(TR_FW_VERSION))) \
                 -DMEC_FW_VERSION_MINOR=$(word 2,$(subst ., ,$(TR_FW_VERSION))) \
                 -DMEC_FW_VERSION_PATCH=$(word 3,$(subst ., ,$(TR_FW_VERSION))) \
                 -DMEC_BUILD_HASH=$(TR_BUILD_HASH)ull

.PHONY: proto-gen proto-echo proto-robot proto-test
proto-gen: $(TR_GEN)/mavlink/.stamp $(TR_GEN)/can/mecanum_can.c $(TR_GEN)/mec_protocol_hash.h \
           $(TR_GEN)/transport/mec_dispatch.c

# mavgen resolves <include> relative to the including file, so the dialect is generated from a
# copy placed beside the common.xml, standard.xml and minimal.xml that the pinned pymavlink ships
# (pymavlink/dialects/v20/).
$(TR_GEN)/mavlink/.stamp: $(TR_XML) $(STAMPS)/venv $(TR_DIR)/transport.mk
	@rm -rf $(TR_GEN)/mavlink $(TR_GEN)/xml && mkdir -p $(TR_GEN)/mavlink $(TR_GEN)/xml
	@defs=$$($(PY) -c 'import pymavlink, os; print(os.path.join(os.path.dirname(pymavlink.__file__), "dialects", "v20"))'); \
	  cp "$$defs/common.xml" "$$defs/standard.xml" "$$defs/minimal.xml" $(TR_XML) $(TR_GEN)/xml/
	$(PY) -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0 -o $(TR_GEN)/mavlink \
	  $(TR_GEN)/xml/mecanum.xml > $(TR_GEN)/mavlink/mavgen.log
	@touch $@

$(TR_GEN)/can/mecanum_can.c: $(TR_DBC) $(STAMPS)/venv $(TR_DIR)/transport.mk
	@mkdir -p $(@D)
	$(PY) -m cantools generate_c_source --no-floating-point-numbers --database-name mecanum_can -o $(@D) $(TR_DBC) > /dev/null

$(TR_GEN)/mec_protocol_hash.h: $(TR_DEFS) $(TR_LINK_PY) $(STAMPS)/venv
	@mkdir -p $(@D)
	$(PY) -m mecanum.link.definitions --c-header $@

$(TR_GEN)/transport/mec_dispatch.c: $(TR_DEFS) $(TR_DIR)/gen_dispatch.py $(TR_LINK_PY) $(STAMPS)/venv
	@mkdir -p $(@D)
	$(PY) $(TR_DIR)/gen_dispatch.py --out $@

# The echo program links the core's upload session for its CRC and record helpers.
TR_ECHO_SRCS := $(TR_DIR)/mec_proto_echo.c $(TR_DIR)/mec_hexline.c $(TR_DIR)/mec_mavlink_status.c $(TR_DIR)/mec_f32.c \
                $(TR_GEN)/transport/mec_dispatch.c $(TR_GEN)/can/mecanum_can.c \
                $(FW_DIR)/src/mec_upload.c
TR_ECHO_INC  := -I$(TR_GEN) -I$(TR_GEN)/can -I$(TR_DIR) -I$(FW_INC) -isystem $(TR_GEN)/mavlink
# The robot program links the whole core (its upload session and mec_traj_load as the check).
# Rewritten only when the identity changes, so that a new commit rebuilds the robot program.
$(TR_GEN)/build_id.txt: tr-force
	@mkdir -p $(@D)
	@echo '$(TR_FW_VERSION) $(TR_BUILD_HASH)' | cmp -s - $@ || echo '$(TR_FW_VERSION) $(TR_BUILD_HASH)' > $@
.PHONY: tr-force
tr-force:

TR_ROBOT_SRCS := $(TR_DIR)/mec_link_robot.c $(TR_DIR)/mec_hexline.c $(TR_DIR)/mec_link.c $(TR_DIR)/mec_mavlink_status.c \
                 $(TR_DIR)/mec_f32.c \
                 $(TR_GEN)/can/mecanum_can.c \
                 $(FW_SRCS)
TR_C_DEPS := $(TR_GEN)/mavlink/.stamp $(TR_GEN)/mec_protocol_hash.h $(wildcard $(TR_DIR)/*.h) \
             $(FW_INC)/mecanum/mec_traj.h $(FW_INC)/mecanum/mec_upload.h
define TR_CC_RULES
$(BUILD)/transport/$(1)/mec_proto_echo: $(TR_ECHO_SRCS) $(TR_C_DEPS)
	@mkdir -p $$(@D)
	$(1) $(TR_WARN) -O1 $(TR_ECHO_INC) $(TR_ECHO_SRCS) -o $$@
$(BUILD)/transport/$(1)/mec_link_robot: $(TR_ROBOT_SRCS) $(TR_C_DEPS) $(FW_HDRS) $(TR_GEN)/build_id.txt
	@mkdir -p $$(@D)
	$(1) $(TR_WARN) -O2 $(FW_CORE_DEFS) $(TR_IDENT_DEFS) $(TR_ECHO_INC) $(TR_ROBOT_SRCS) -o $$@
endef
$(foreach c,$(TR_CCS),$(eval $(call TR_CC_RULES,$(c))))

proto-echo: $(BUILD)/transport/gcc/mec_proto_echo
proto-robot: $(BUILD)/transport/gcc/mec_link_robot
proto-test: $(foreach c,$(TR_CCS),$(BUILD)/transport/$(c)/mec_proto_echo $(BUILD)/transport/$(c)/mec_link_robot)
	@for c in $(TR_CCS); do echo "H" | $(BUILD)/transport/$$c/mec_proto_echo > /dev/null || exit 1; done
	@echo "proto-test: OK (generated MAVLink and CAN code built with $(TR_CCS), strict warnings)"

.PHONY: bench-protocol
bench-protocol: proto-robot
	@mkdir -p $(BUILD)/bench
	$(PY) -m mecanum.link.bench --segments 1000 --out $(BUILD)/bench/protocol.json

TEST_TARGETS    += proto-test
.PHONY: bench-protocol-live
bench-protocol-live: sitl-bin
	@mkdir -p $(BUILD)/bench
	$(PY) -m mecanum.link.bench_live --segments 1000 --latency-ms 20 --out $(BUILD)/bench/protocol-live.json

BENCH_TARGETS   += bench-protocol bench-protocol-live
PY_TEST_PREREQS += proto-echo proto-robot
