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
bench: deps all $(BUILD)/bench-apt/.stamp-apt $(BUILD)/bin/ctf-bench $(BUILD)/bin/ctf-lcm-pingpong
	@CTF_BUILD=$(BUILD) $(PY) bench/bench.py $(BENCH_ARGS)
.PHONY: bench

# --- make fsw-arm: the flight core for a Cortex-M7 with double-precision FPU ---------------
ARM_PREFIX := arm-none-eabi-
ARM_APT := gcc-arm-none-eabi libnewlib-arm-none-eabi
ARM_DIR := $(BUILD)/arm
ARM_FLAGS := -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb
ARM_CFLAGS := $(WARN) $(ARM_FLAGS) -O2 -g -ffunction-sections -fdata-sections \
              -fno-common -fstack-usage -fcallgraph-info=su -Ifsw/core
ARM_SRC := $(FSW_SRC) bench/arm/ctf_arm_main.c bench/arm/ctf_arm_startup.c
ARM_OBJ := $(patsubst %.c,$(ARM_DIR)/%.o,$(notdir $(ARM_SRC))) $(ARM_DIR)/ctf_arm_table.o

# the Makefile's own install rule, run for the cross-compiler's packages
$(ARM_DIR)/.stamp-apt:
	@$(MAKE) --no-print-directory BUILD=$(ARM_DIR)/apt APT_PKGS="$(ARM_APT)" $(ARM_DIR)/apt/.stamp-apt
	@touch $@

$(ARM_DIR)/%.o: fsw/core/%.c $(wildcard fsw/core/*.h) | $(ARM_DIR)/.stamp-apt
	$(ARM_PREFIX)gcc $(ARM_CFLAGS) -c $< -o $@
$(ARM_DIR)/%.o: bench/arm/%.c $(wildcard fsw/core/*.h) | $(ARM_DIR)/.stamp-apt
	$(ARM_PREFIX)gcc $(ARM_CFLAGS) -c $< -o $@
$(ARM_DIR)/table.bin: $(BUILD)/bin/ctf-gen harness/scenarios/paper.json
	@mkdir -p $(@D)
	$(BUILD)/bin/ctf-gen --scenario harness/scenarios/paper.json --out $@ --quiet
$(ARM_DIR)/ctf_arm_table.c: $(ARM_DIR)/table.bin bench/arm/mktable.py
	python3 bench/arm/mktable.py $< $@
$(ARM_DIR)/ctf_arm_table.o: $(ARM_DIR)/ctf_arm_table.c | $(ARM_DIR)/.stamp-apt
	$(ARM_PREFIX)gcc $(ARM_CFLAGS) -c $< -o $@

$(ARM_DIR)/ctf-fsw-cm7.elf: $(ARM_OBJ) bench/arm/cm7.ld
	$(ARM_PREFIX)gcc $(ARM_FLAGS) -nostartfiles -T bench/arm/cm7.ld -Wl,--gc-sections \
	  -Wl,-Map=$(ARM_DIR)/ctf-fsw-cm7.map --specs=nano.specs --specs=nosys.specs \
	  -o $@ $(ARM_OBJ) -lm

fsw-arm: $(ARM_DIR)/ctf-fsw-cm7.elf
	@python3 bench/arm/footprint.py $< $(ARM_DIR) --json $(ARM_DIR)/footprint.json
.PHONY: fsw-arm
