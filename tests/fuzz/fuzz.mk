# tests/fuzz/fuzz.mk - libFuzzer targets for every path that takes outside input (included by
# the top Makefile after firmware/core.mk, firmware/transport/transport.mk).
#
#   fuzz-build  build/fuzz/fuzz_<target>: clang -fsanitize=fuzzer,address,undefined, -O2 -g, the
#               core's warning set FW_WARN (MAVLink's own headers with -isystem, as transport.mk)
#   fuzz-short  each target for FUZZ_SHORT_RUNS runs (at most FUZZ_SHORT_S seconds) from its seed
#               corpus tests/fuzz/corpus/<target>/, then every saved reproducer of
#               tests/fuzz/crashes/<target>/ replayed; fails on any crash or sanitizer report.
#               Part of `make test`. Nothing is written into the repository.
#   fuzz-long   each target for FUZZ_LONG_RUNS runs (FUZZ_LONG_JOBS targets in parallel; optional
#               FUZZ_LONG_MAX_S time cap per target, 0 = none; FUZZ_LONG_FORK=N: one target's run
#               in N processes, libFuzzer's fork mode), then fuzz-report. Work corpora,
#               artifacts and each run's provenance.json in build/fuzz/long/<target>/.
#   fuzz-long-<target>  one target alone; first records what it fuzzes (fuzz_provenance.py: the
#               sha256 of the binary, of the translation units it is compiled from, the commit).
#   fuzz-report executions, findings and provenance of the runs in build/fuzz/long/, each checked
#               against the current tree ("current" or "stale: sources changed since") ->
#               build/bench/fuzz.json (fuzz_report.py).
#   fuzz-corpus regenerates the seed corpus from the protocol definitions (gen_corpus.py).
#
# Targets (see the comment at the top of each tests/fuzz/fuzz_<target>.c for its input format
# and invariants): mav_app, can, can_app, upload, params, traj.

FUZZ_DIR     := $(ROOT)/tests/fuzz
FUZZ_OUT     := $(BUILD)/fuzz
FUZZ_TARGETS := mav_app can can_app upload params traj
FUZZ_CC      := clang
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
FUZZ_CFLAGS  := $(FW_WARN) -O2 -g $(FUZZ_SAN) $(FW_CORE_DEFS) -I$(FW_INC) -I$(TR_GEN) -I$(TR_GEN)/can \
                -I$(TR_DIR) -I$(ROOT)/firmware/app -isystem $(TR_GEN)/mavlink
FUZZ_SHORT_RUNS ?= 20000
FUZZ_SHORT_S    ?= 5
FUZZ_LONG_RUNS  ?= 10000000
FUZZ_LONG_JOBS  ?= 2
FUZZ_LONG_MAX_S ?= 0
# libFuzzer's fork mode for one long run: N worker processes share its corpus and its
# FUZZ_LONG_RUNS executions (0: one process)
FUZZ_LONG_FORK  ?= 0
FUZZ_LONG_FORK_FLAG = $(if $(filter-out 0,$(FUZZ_LONG_FORK)),-fork=$(FUZZ_LONG_FORK))
FUZZ_LONG_FORK_NOTE = $(if $(filter-out 0,$(FUZZ_LONG_FORK)), FUZZ_LONG_FORK=$(FUZZ_LONG_FORK))

# Comparison tracing (-fsanitize-coverage=trace-cmp, part of -fsanitize=fuzzer) feeds the
# operands of every comparison to the fuzzer, which helps it past checks of input values. In the
# fixed-point motion code (control tick, allocation, odometry, geometry, kinematics, sin/cos,
# 64- and 128-bit helpers) the comparisons are saturation and rounding tests on computed values,
# not on input, and their tracing cost more than half of the mav_app target's time; these files
# keep edge coverage and both sanitizers. The input-checking code (parameters, trajectory
# checks, upload session, adapters, application) keeps comparison tracing.
FUZZ_NOCMP_SRCS := $(addprefix $(FW_DIR)/src/,mec_alloc.c mec_control.c mec_fix.c mec_geom_wide.c                    mec_geometry.c mec_kinematics.c mec_odometry.c mec_trig.c)

# The firmware sources each target links (instrumented for coverage and the sanitizers).
FUZZ_LINK_SRCS := $(TR_DIR)/mec_link.c $(TR_DIR)/mec_mavlink_status.c $(TR_DIR)/mec_f32.c $(TR_GEN)/can/mecanum_can.c
FUZZ_SRCS_mav_app := $(FW_SRCS) $(FUZZ_LINK_SRCS) $(ROOT)/firmware/app/mec_app.c $(ROOT)/firmware/app/mec_app_mav.c
FUZZ_SRCS_can     := $(FW_SRCS) $(FUZZ_LINK_SRCS)
FUZZ_SRCS_can_app := $(FW_SRCS) $(FUZZ_LINK_SRCS) $(ROOT)/firmware/app/mec_app.c $(ROOT)/firmware/app/mec_app_can.c
FUZZ_SRCS_params  := $(FW_SRCS) $(ROOT)/firmware/app/mec_app.c
# upload and traj link only the objects their harness references (the upload session, the
# trajectory code and its wide arithmetic; nothing else is reachable from them), so that their
# provenance does not depend on the motion code they never run.
FUZZ_SRCS_upload  := $(addprefix $(FW_DIR)/src/,mec_geom_wide.c mec_traj.c mec_upload.c)
FUZZ_SRCS_traj    := $(FUZZ_SRCS_upload)

FUZZ_OBJ = $(FUZZ_OUT)/obj/$(subst /,_,$(patsubst $(ROOT)/%,%,$(patsubst $(BUILD)/%,build/%,$(1:.c=.o))))
FUZZ_ALL_SRCS := $(sort $(foreach t,$(FUZZ_TARGETS),$(FUZZ_SRCS_$(t))))
# mecanum_can.h comes with the generated mecanum_can.c, and the adapters include it.
FUZZ_DEPS := $(FW_HDRS) $(TR_C_DEPS) $(TR_GEN)/can/mecanum_can.c $(wildcard $(ROOT)/firmware/app/*.h) \
             $(FUZZ_DIR)/fuzz_common.h $(FUZZ_DIR)/fuzz_app_check.h $(FUZZ_DIR)/fuzz.mk

# The trajectory checks (mec_traj.c) keep comparison tracing in the traj target, whose subject
# they are; the other targets link a copy without it (in the upload target they cost 60 % of the
# time, re-checking trajectories the protocol delivers).
FUZZ_TRAJ_SRC := $(FW_DIR)/src/mec_traj.c
FUZZ_TRAJ_NOCMP_OBJ := $(FUZZ_OUT)/obj/firmware_core_src_mec_traj.nocmp.o
$(FUZZ_TRAJ_NOCMP_OBJ): $(FUZZ_TRAJ_SRC) $(FUZZ_DEPS)
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -fno-sanitize-coverage=trace-cmp -c $< -o $@
# The objects of target $(1): its sources, mec_traj.c without comparison tracing but for traj.
FUZZ_TOBJS = $(foreach s,$(FUZZ_SRCS_$(1)),$(if $(and $(filter $(s),$(FUZZ_TRAJ_SRC)),$(filter-out traj,$(1))),$(FUZZ_TRAJ_NOCMP_OBJ),$(call FUZZ_OBJ,$(s))))

# Checking code of a harness that is not under test: sanitizers, no coverage instrumentation.
FUZZ_CHECK_SRCS_mav_app := $(FUZZ_DIR)/fuzz_mav_check.c
FUZZ_CHECK_SRCS_upload  := $(FUZZ_DIR)/fuzz_ref.c
FUZZ_CHECK_SRCS_can     := $(FUZZ_DIR)/fuzz_ref16.c
FUZZ_CHECK_SRCS_can_app := $(FUZZ_DIR)/fuzz_ref16.c
FUZZ_CHECK_OBJS = $(patsubst $(FUZZ_DIR)/%.c,$(FUZZ_OUT)/obj/%.o,$(FUZZ_CHECK_SRCS_$(1)))
$(FUZZ_OUT)/obj/fuzz_%.o: $(FUZZ_DIR)/fuzz_%.c $(FUZZ_DIR)/fuzz_%.h $(FUZZ_DEPS)
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -c $< -o $@


define FUZZ_OBJ_RULE
$(call FUZZ_OBJ,$(1)): $(1) $(FUZZ_DEPS)
	@mkdir -p $$(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link $(if $(filter $(1),$(FUZZ_NOCMP_SRCS)),-fno-sanitize-coverage=trace-cmp) \
	  -c $(1) -o $$@
endef
$(foreach s,$(FUZZ_ALL_SRCS),$(eval $(call FUZZ_OBJ_RULE,$(s))))

# Provenance (fuzz_provenance.py): the translation units of the sources a target links (each
# preprocessed with the target's flags, so every header it reads, generated ones included) and
# how they are built (which lack comparison tracing or coverage): a run is "current" only while
# these are unchanged. The raw hash of every file the compiler read names what changed.
FUZZ_PROV_SRCS = $(FUZZ_DIR)/fuzz_$(1).c $(FUZZ_SRCS_$(1)) $(FUZZ_CHECK_SRCS_$(1))
FUZZ_BUILD_NOTE = no-trace-cmp: $(patsubst $(ROOT)/%,%,$(filter $(FUZZ_NOCMP_SRCS) $(if $(filter traj,$(1)),,$(FUZZ_TRAJ_SRC)),$(FUZZ_SRCS_$(1)))); sanitizer-only: $(patsubst $(ROOT)/%,%,$(FUZZ_CHECK_SRCS_$(1)))

define FUZZ_TARGET_RULES
$(FUZZ_OUT)/fuzz_$(1): $(FUZZ_DIR)/fuzz_$(1).c $(call FUZZ_TOBJS,$(1)) $(call FUZZ_CHECK_OBJS,$(1)) $(FUZZ_DEPS)
	@mkdir -p $$(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer $(FUZZ_DIR)/fuzz_$(1).c \
	  $(call FUZZ_TOBJS,$(1)) $(call FUZZ_CHECK_OBJS,$(1)) -o $$@

.PHONY: fuzz-short-$(1) fuzz-long-$(1) fuzz-sources-$(1)
fuzz-short-$(1): $(FUZZ_OUT)/fuzz_$(1)
	@rm -rf $(FUZZ_OUT)/short/$(1) && mkdir -p $(FUZZ_OUT)/short/$(1)/work
	@echo "== fuzz-short $(1): $(FUZZ_SHORT_RUNS) runs (<= $(FUZZ_SHORT_S) s) from tests/fuzz/corpus/$(1)"
	@$(FUZZ_OUT)/fuzz_$(1) -runs=$(FUZZ_SHORT_RUNS) -max_total_time=$(FUZZ_SHORT_S) -timeout=10 \
	  -print_final_stats=1 -artifact_prefix=$(FUZZ_OUT)/short/$(1)/ \
	  $(FUZZ_OUT)/short/$(1)/work $(FUZZ_DIR)/corpus/$(1) > $(FUZZ_OUT)/short/$(1)/run.log 2>&1 || \
	  { tail -n 40 $(FUZZ_OUT)/short/$(1)/run.log; echo "fuzz-short $(1): FAILED (log $(FUZZ_OUT)/short/$(1)/run.log)"; exit 1; }
	@grep -E '^stat::number_of_executed_units' $(FUZZ_OUT)/short/$(1)/run.log | sed 's/^/   /'
	@repro=$$$$(find $(FUZZ_DIR)/crashes/$(1) -type f ! -name '*.md' 2>/dev/null | sort || true); \
	if [ -n "$$$$repro" ]; then \
	  echo "   replaying $$$$(echo $$$$repro | wc -w) saved reproducer(s) of tests/fuzz/crashes/$(1)"; \
	  $(FUZZ_OUT)/fuzz_$(1) -runs=1 $$$$repro > $(FUZZ_OUT)/short/$(1)/replay.log 2>&1 || \
	  { tail -n 40 $(FUZZ_OUT)/short/$(1)/replay.log; echo "fuzz-short $(1): a saved reproducer fails again"; exit 1; }; \
	fi

fuzz-sources-$(1): $(FUZZ_OUT)/fuzz_$(1)
	@$(PY) $(FUZZ_DIR)/fuzz_provenance.py sources --root $(ROOT) --cc $(FUZZ_CC) --cflags "$(FUZZ_CFLAGS)" \
	  --build "$(call FUZZ_BUILD_NOTE,$(1))" --out $(FUZZ_OUT)/sources/$(1).json $(call FUZZ_PROV_SRCS,$(1))

fuzz-long-$(1): $(FUZZ_OUT)/fuzz_$(1) fuzz-sources-$(1)
	@rm -rf $(FUZZ_OUT)/long/$(1) && mkdir -p $(FUZZ_OUT)/long/$(1)/work
	@$(PY) $(FUZZ_DIR)/fuzz_provenance.py record --root $(ROOT) --sources $(FUZZ_OUT)/sources/$(1).json \
	  --binary $(FUZZ_OUT)/fuzz_$(1) --runs $(FUZZ_LONG_RUNS) --out $(FUZZ_OUT)/long/$(1)/provenance.json \
	  --command "make fuzz-long-$(1) FUZZ_LONG_RUNS=$(FUZZ_LONG_RUNS) FUZZ_LONG_MAX_S=$(FUZZ_LONG_MAX_S)$(FUZZ_LONG_FORK_NOTE)"
	@echo "== fuzz-long $(1): $(FUZZ_LONG_RUNS) runs (provenance in $(FUZZ_OUT)/long/$(1)/provenance.json)"
	-nice $(FUZZ_OUT)/fuzz_$(1) $(FUZZ_LONG_FORK_FLAG) -runs=$(FUZZ_LONG_RUNS) -max_total_time=$(FUZZ_LONG_MAX_S) -timeout=10 \
	  -print_final_stats=1 -artifact_prefix=$(FUZZ_OUT)/long/$(1)/ \
	  $(FUZZ_OUT)/long/$(1)/work $(FUZZ_DIR)/corpus/$(1) > $(FUZZ_OUT)/long/$(1)/run.log 2>&1
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call FUZZ_TARGET_RULES,$(t))))

.PHONY: fuzz-build fuzz-short fuzz-long fuzz-report fuzz-corpus
fuzz-build: $(foreach t,$(FUZZ_TARGETS),$(FUZZ_OUT)/fuzz_$(t))

fuzz-short: $(foreach t,$(FUZZ_TARGETS),fuzz-short-$(t))
	@echo "fuzz-short: OK ($(words $(FUZZ_TARGETS)) targets, no crash, saved reproducers pass)"

# The per-target runs continue past a finding (so every target is reported); the summary fails.
fuzz-long: fuzz-build
	@$(MAKE) --no-print-directory -C $(ROOT) -j$(FUZZ_LONG_JOBS) $(foreach t,$(FUZZ_TARGETS),fuzz-long-$(t))
	@$(MAKE) --no-print-directory -C $(ROOT) fuzz-report

# The figures of the runs in build/fuzz/long/, each checked against the current tree's sources.
fuzz-report: $(foreach t,$(FUZZ_TARGETS),fuzz-sources-$(t))
	$(PY) $(FUZZ_DIR)/fuzz_report.py --dir $(FUZZ_OUT)/long --sources $(FUZZ_OUT)/sources --out $(BUILD)/bench/fuzz.json \
	  --goal $(FUZZ_LONG_RUNS) \
	  --command "make fuzz-long FUZZ_LONG_RUNS=$(FUZZ_LONG_RUNS) FUZZ_LONG_JOBS=$(FUZZ_LONG_JOBS) FUZZ_LONG_MAX_S=$(FUZZ_LONG_MAX_S)" $(FUZZ_TARGETS)

fuzz-corpus: $(STAMPS)/venv
	$(PY) $(FUZZ_DIR)/gen_corpus.py

TEST_TARGETS += fuzz-short
