# mk/bench.mk - the batch closed loop, `make bench`, `make fsw-arm`
# (docs/performance.md). Included at the end of the Makefile.

# --- ctf-batch: plant + flight software in one process (batch/) ------------------
BATCH_SRC := $(wildcard batch/*.c)
BATCH_HDRS := $(wildcard batch/*.h)
$(call obj,$(BATCH_SRC)): $(BATCH_HDRS)

$(BUILD)/bin/ctf-batch: $(call obj,$(BATCH_SRC)) $(BUILD)/lib/libctfground.a \
                        $(BUILD)/lib/libctfrun.a $(BUILD)/lib/libctfconfig.a \
                        $(BUILD)/lib/libctffsw.a $(BUILD)/lib/libctfsim.a
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS_LAPACK) $(LDLIBS_HOST)

all: $(BUILD)/bin/ctf-batch
LINT_SRC += $(BATCH_SRC)

# --- make bench (not part of make test) ---------------------------------------------------
$(BUILD)/bin/ctf-bench: $(call obj,bench/ctf_bench.c) $(BUILD)/lib/libctforacle.a \
                        $(BUILD)/lib/libctfground.a $(BUILD)/lib/libctfrun.a \
                        $(BUILD)/lib/libctfconfig.a $(BUILD)/lib/libctffsw.a $(BUILD)/lib/libctfsim.a
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS_LAPACK) $(LDLIBS_HOST)

$(BUILD)/bin/ctf-lcm-pingpong: $(call obj,bench/ctf_lcm_pingpong.c)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS_LCM)

BENCH_ARGS ?=
$(BUILD)/bench-apt/.stamp-apt:
	@$(MAKE) --no-print-directory BUILD=$(BUILD)/bench-apt APT_PKGS="valgrind" $@
bench: deps all pil-deps $(BUILD)/bench-apt/.stamp-apt $(BUILD)/bin/ctf-bench $(BUILD)/bin/ctf-lcm-pingpong
	@CTF_BUILD=$(BUILD) $(PY) bench/bench.py $(BENCH_ARGS)
.PHONY: bench

# --- make fsw-arm: the flight target image for a Cortex-M7 with double-precision FPU ---------
# The image is fsw/target's (the one ctf-pil flies, docs/pil.md); its rules are in mk/pil.mk.
fsw-arm: $(ARM_DIR)/ctf-fsw-cm7.elf
	@python3 bench/arm/footprint.py $< $(ARM_DIR) --json $(ARM_DIR)/footprint.json
.PHONY: fsw-arm
