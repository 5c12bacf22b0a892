# firmware/core.mk - builds of the portable fixed-point core (included by the top Makefile).
#
#   fw-lib     $(BUILD)/host/libmeccore.so            host gcc -O2 -fPIC, for cffi
#   fw-arm     $(BUILD)/arm/<cpu>/libmeccore.a         cortex-m0plus, cortex-m3, cortex-m4 (hard FPU ABI)
#   fw-purity  fails if the core contains floating point, allocation, volatile or absolute
#              addresses, or if the ARM objects reference a float/double or allocation helper
#   fw-test    every tests/firmware/test_*.c as a CMocka program, built and run three times:
#              gcc -O2, clang -O2, and gcc with AddressSanitizer + UndefinedBehaviorSanitizer
#
# Exports FW_INC (public include directory) and FW_SRCS (core sources) for other fragments.
# Sources are picked up by wildcard: a new firmware/core/src/*.c is built without editing this file.

FW_DIR   := $(ROOT)/firmware/core
FW_INC   := $(FW_DIR)/include
FW_SRCS  := $(sort $(wildcard $(FW_DIR)/src/*.c))
FW_HDRS  := $(wildcard $(FW_INC)/mecanum/*.h) $(wildcard $(FW_DIR)/src/*.h)
FW_TESTS := $(sort $(wildcard $(ROOT)/tests/firmware/test_*.c))
FW_TEST_SUPPORT := $(sort $(wildcard $(ROOT)/tests/firmware/support/*.c))
export FW_INC FW_SRCS

FW_WARN := -std=c99 -Wall -Wextra -Werror -Wconversion -Wsign-conversion -Wdouble-promotion \
           -Wswitch-enum -Wfloat-equal -Wshadow -pedantic
# The core itself gets the inline arithmetic (mec_fix_inline.h) and nothing from the host.
FW_CORE_DEFS := -DMEC_FIX_INLINE=1
FW_ARM_CPUS := cortex-m0plus cortex-m3 cortex-m4
FW_ARM_CC   := arm-none-eabi-gcc
FW_ARM_AR   := arm-none-eabi-ar
FW_ARM_NM   := arm-none-eabi-nm
# Assembler warnings are errors: the core's inline assembly must assemble exactly as written
# (for one, the assembler reorders an LDM register list that is not ascending, and warns).
FW_ARM_FLAGS_COMMON := -O2 -mthumb -ffunction-sections -fdata-sections -fno-common -Wa,--fatal-warnings
FW_ARM_FLAGS_cortex-m0plus := -mcpu=cortex-m0plus -mfloat-abi=soft
FW_ARM_FLAGS_cortex-m3     := -mcpu=cortex-m3 -mfloat-abi=soft
FW_ARM_FLAGS_cortex-m4     := -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16

FW_ARM_LIBS := $(foreach c,$(FW_ARM_CPUS),$(BUILD)/arm/$(c)/libmeccore.a)
FW_HOST_LIB := $(BUILD)/host/libmeccore.so

.PHONY: fw-lib fw-arm fw-purity fw-test
fw-lib: $(FW_HOST_LIB)
fw-arm: $(FW_ARM_LIBS)

# ---- host shared library (cffi) -------------------------------------------------------------
$(FW_HOST_LIB): $(FW_SRCS) $(FW_HDRS) $(ROOT)/firmware/core.mk
	@mkdir -p $(@D)
	gcc $(FW_WARN) -O2 -fPIC -shared $(FW_CORE_DEFS) -I$(FW_INC) $(FW_SRCS) -o $@

# ---- ARM static libraries -------------------------------------------------------------------
define FW_ARM_RULES
FW_ARM_OBJS_$(1) := $(patsubst $(FW_DIR)/src/%.c,$(BUILD)/arm/$(1)/obj/%.o,$(FW_SRCS))
$(BUILD)/arm/$(1)/obj/%.o: $(FW_DIR)/src/%.c $(FW_HDRS) $(ROOT)/firmware/core.mk
	@mkdir -p $$(@D)
	$(FW_ARM_CC) $(FW_WARN) $(FW_ARM_FLAGS_COMMON) $(FW_ARM_FLAGS_$(1)) $(FW_CORE_DEFS) -I$(FW_INC) -c $$< -o $$@
$(BUILD)/arm/$(1)/libmeccore.a: $$(FW_ARM_OBJS_$(1))
	@rm -f $$@
	$(FW_ARM_AR) rcs $$@ $$^
endef
$(foreach c,$(FW_ARM_CPUS),$(eval $(call FW_ARM_RULES,$(c))))

# ---- purity ---------------------------------------------------------------------------------
# Source check on the text with comments removed (gcc -fpreprocessed strips comments without
# expanding macros), so prose may say "floating point" but code may not use it.
FW_BANNED_WORDS := \bfloat\b|\bdouble\b|\bmalloc\b|\bcalloc\b|\brealloc\b|\bfree[[:space:]]*\(|\bvolatile\b|\balloca\b
# An integer literal cast to a pointer is an absolute address (a register or a fixed RAM cell).
FW_BANNED_ADDR  := \([[:space:]]*[A-Za-z_][A-Za-z_0-9[:space:]]*\*[[:space:]]*\)[[:space:]]*\(?[[:space:]]*(0[xX][0-9a-fA-F]+|[1-9][0-9]*)
FW_BANNED_SYMS  := __aeabi_[fd]|__aeabi_u?i2[fd]|__aeabi_u?l2[fd]|__aeabi_[fd]2|__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord)[sdt]f[23]|__(float|fix|fixuns|extend|trunc)[a-z]*[sdt]f|^malloc$$|^calloc$$|^realloc$$|^free$$|^_sbrk|^_malloc_r|^sbrk$$|^sin$$|^cos$$|^sqrt
# $(call FW_SCAN_SRC,files): prints each offending line; the shell variable fail becomes 1.
define FW_SCAN_SRC
for f in $(1); do \
  hits=$$(gcc -fpreprocessed -dD -E -P -x c "$$f" 2>/dev/null | grep -nE '$(FW_BANNED_WORDS)' || true); \
  if [ -n "$$hits" ]; then echo "fw-purity: $$f uses floating point, allocation or volatile:"; echo "$$hits"; fail=1; fi; \
  hits=$$(gcc -fpreprocessed -dD -E -P -x c "$$f" 2>/dev/null | grep -nE '$(FW_BANNED_ADDR)' || true); \
  if [ -n "$$hits" ]; then echo "fw-purity: $$f uses an absolute address:"; echo "$$hits"; fail=1; fi; \
done
endef
# $(call FW_SCAN_LIB,archives): the same for undefined symbols of ARM archives or objects.
define FW_SCAN_LIB
for a in $(1); do \
  syms=$$($(FW_ARM_NM) -u "$$a" | awk '{print $$NF}' | sort -u | grep -E '$(FW_BANNED_SYMS)' || true); \
  if [ -n "$$syms" ]; then echo "fw-purity: $$a references float/double/allocation helpers:"; echo "$$syms"; fail=1; fi; \
done
endef

fw-purity: $(FW_ARM_LIBS) fw-purity-selftest
	@fail=0; \
	$(call FW_SCAN_SRC,$$(find $(FW_DIR) -name '*.[ch]' | sort)); \
	$(call FW_SCAN_LIB,$(FW_ARM_LIBS)); \
	if [ $$fail -ne 0 ]; then exit 1; fi; \
	echo "fw-purity: OK ($(words $(FW_SRCS)) sources, $(words $(FW_ARM_LIBS)) ARM libraries)"

# The check itself is checked: every banned construct in a sample must be caught, and a clean
# sample whose comments talk about floating point must pass.
FW_PURITY_ST := $(BUILD)/fw-purity-selftest
.PHONY: fw-purity-selftest
fw-purity-selftest:
	@rm -rf $(FW_PURITY_ST) && mkdir -p $(FW_PURITY_ST)
	@cd $(FW_PURITY_ST) && \
	printf '/* no float, no double, no malloc, no volatile here */\nint ok(int a) { return a * 2; }\nint *okp(int *p) { return (int *)p; }\n' > clean.c && \
	printf 'int f(int a) { float x = (float)a; return (int)x; }\n' > bad_float.c && \
	printf 'long f(long a) { double x = a; return (long)x; }\n' > bad_double.c && \
	printf 'void *g(void); void *f(void) { return malloc(4); }\n' > bad_malloc.c && \
	printf 'void f(void *p) { free (p); }\n' > bad_free.c && \
	printf 'volatile int v;\n' > bad_volatile.c && \
	printf 'unsigned f(void) { return *(unsigned *)0x40021000u; }\n' > bad_addr.c && \
	printf 'float f(float a) { return a * 2.5f; }\ndouble g(double x) { return x / 3.0; }\n' > helpers.c && \
	$(FW_ARM_CC) -O2 -mthumb -mcpu=cortex-m3 -mfloat-abi=soft -c helpers.c -o helpers.o && \
	printf 'int f(int a, int b) { return a / b; }\n' > intdiv.c && \
	$(FW_ARM_CC) -O2 -mthumb -mcpu=cortex-m0plus -c intdiv.c -o intdiv.o
	@cd $(FW_PURITY_ST) && \
	fail=0; $(call FW_SCAN_SRC,clean.c); $(call FW_SCAN_LIB,intdiv.o); \
	if [ $$fail -ne 0 ]; then echo "fw-purity-selftest: a clean sample was refused"; exit 1; fi; \
	for f in bad_*.c; do fail=0; $(call FW_SCAN_SRC,$$f) >/dev/null; \
	  if [ $$fail -ne 1 ]; then echo "fw-purity-selftest: $$f was not caught"; exit 1; fi; done; \
	fail=0; $(call FW_SCAN_LIB,helpers.o) >/dev/null; \
	if [ $$fail -ne 1 ]; then echo "fw-purity-selftest: soft-float helpers were not caught"; exit 1; fi

# ---- CMocka tests, three builds -------------------------------------------------------------
# Each configuration compiles the core and every test into $(BUILD)/fwtest/<cfg>/ and runs the
# tests. The gcc -O2 build also runs the exhaustive 2^32-angle sin/cos sweep
# (MEC_TEST_FULL_SWEEP); the others run the reduced sweep (see tests/firmware/test_trig.c).
FW_TEST_CFGS := gcc clang asan-ubsan
FW_TEST_CC_gcc          := gcc
FW_TEST_CC_clang        := clang
FW_TEST_CC_asan-ubsan   := gcc
FW_TEST_FLAGS_gcc        := -O2 -DMEC_TEST_FULL_SWEEP=1
FW_TEST_FLAGS_clang      := -O2
FW_TEST_FLAGS_asan-ubsan := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all \
                            -DMEC_FIX_FORCE_16X16_MUL=1
FW_TEST_LIBS := -lcmocka -lm

define FW_TEST_RULES
FW_TEST_BINS_$(1) := $(patsubst $(ROOT)/tests/firmware/%.c,$(BUILD)/fwtest/$(1)/%,$(FW_TESTS))

FW_TEST_OBJS_$(1) := $(patsubst $(FW_DIR)/src/%.c,$(BUILD)/fwtest/$(1)/obj/%.o,$(FW_SRCS))
$(BUILD)/fwtest/$(1)/obj/%.o: $(FW_DIR)/src/%.c $(FW_HDRS) $(ROOT)/firmware/core.mk
	@mkdir -p $$(@D)
	$(FW_TEST_CC_$(1)) $(FW_WARN) $(FW_TEST_FLAGS_$(1)) $(FW_CORE_DEFS) -I$(FW_INC) -c $$< -o $$@
$(BUILD)/fwtest/$(1)/libmeccore.a: $$(FW_TEST_OBJS_$(1))
	@rm -f $$@
	ar rcs $$@ $$^

$(patsubst $(ROOT)/tests/firmware/%.c,$(BUILD)/fwtest/$(1)/%,$(FW_TESTS)): $(BUILD)/fwtest/$(1)/%: $(ROOT)/tests/firmware/%.c $(FW_TEST_SUPPORT) $(BUILD)/fwtest/$(1)/libmeccore.a $(wildcard $(ROOT)/tests/firmware/support/*.h) \
  $(wildcard $(ROOT)/tests/firmware/*.h)
	@mkdir -p $$(@D)
	$(FW_TEST_CC_$(1)) $(FW_WARN) $(FW_TEST_FLAGS_$(1)) -I$(FW_INC) -I$(ROOT)/tests/firmware/support \
	  $$< $(FW_TEST_SUPPORT) $(BUILD)/fwtest/$(1)/libmeccore.a $(FW_TEST_LIBS) -o $$@

.PHONY: fw-test-$(1)
fw-test-$(1): fw-purity $$(FW_TEST_BINS_$(1))
	@failed=""; for t in $$(FW_TEST_BINS_$(1)); do \
	  echo "== $(1): $$$${t##*/}"; \
	  MEC_VECTORS_DIR=$(BUILD)/vectors "$$$$t" || failed="$$$$failed $$$${t##*/}"; \
	done; \
	if [ -n "$$$$failed" ]; then echo "fw-test-$(1): FAILED:$$$$failed"; exit 1; fi
endef
$(foreach c,$(FW_TEST_CFGS),$(eval $(call FW_TEST_RULES,$(c))))

# FW_TEST_PREREQS is set by tests/tests.mk, which is included after this file, so it is
# expanded when the recipe runs rather than when this rule is read.
fw-test: fw-purity
	@if [ -n "$(strip $(FW_TEST_PREREQS))" ]; then $(MAKE) --no-print-directory -C $(ROOT) $(FW_TEST_PREREQS); fi
	@if [ -z "$(strip $(FW_TESTS))" ]; then echo "fw-test: no tests/firmware/test_*.c found"; exit 1; fi
	@$(MAKE) --no-print-directory -C $(ROOT) $(foreach c,$(FW_TEST_CFGS),fw-test-$(c))
	@echo "fw-test: OK ($(words $(FW_TESTS)) test programs x $(words $(FW_TEST_CFGS)) builds)"

TEST_TARGETS += fw-test
