# mk/pil.mk - the flight target image (fsw/target, fsw/link) and processor-in-the-loop:
# `ctf-pil`, `make pil` (docs/pil.md). Included by the Makefile before mk/bench.mk.

# --- the target image: the flight core, the link and the board support for mps2-an500 ------
ARM_PREFIX := arm-none-eabi-
ARM_APT := gcc-arm-none-eabi libnewlib-arm-none-eabi
ARM_DIR := $(BUILD)/arm
ARM_FLAGS := -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb
ARM_CFLAGS := $(WARN) $(ARM_FLAGS) $(FSW_ARM_DEFS) -O2 -g -ffunction-sections -fdata-sections \
              -fno-common -fstack-usage -fcallgraph-info=su
LINK_SRC := $(wildcard fsw/link/*.c)
TARGET_SRC := $(wildcard fsw/target/*.c)
ARM_SRC := $(FSW_SRC) $(LINK_SRC) $(TARGET_SRC)
ARM_OBJ := $(patsubst %.c,$(ARM_DIR)/%.o,$(notdir $(ARM_SRC)))
ARM_LD := fsw/target/mps2_an500.ld
ARM_ELF := $(ARM_DIR)/ctf-fsw-cm7.elf

# the Makefile's own install rule, run for the cross-compiler's packages
$(ARM_DIR)/.stamp-apt:
	@$(MAKE) --no-print-directory BUILD=$(ARM_DIR)/apt APT_PKGS="$(ARM_APT)" $(ARM_DIR)/apt/.stamp-apt
	@touch $@

ARM_HDRS := $(wildcard fsw/core/*.h fsw/link/*.h fsw/target/*.h)
# the object's own optimisation level (the Makefile's FSW_ARM_O3_SRC, FSW_ARM_OS_SRC), after -O2
arm_opt = $(if $(filter $<,$(FSW_ARM_O3_SRC)),-O3)$(if $(filter $<,$(FSW_ARM_OS_SRC)),-Os)
$(ARM_DIR)/%.o: fsw/core/%.c $(ARM_HDRS) | $(ARM_DIR)/.stamp-apt
	$(ARM_PREFIX)gcc $(ARM_CFLAGS) $(arm_opt) $(INC_fsw/core) -c $< -o $@
$(ARM_DIR)/%.o: fsw/link/%.c $(ARM_HDRS) | $(ARM_DIR)/.stamp-apt
	$(ARM_PREFIX)gcc $(ARM_CFLAGS) $(arm_opt) $(INC_fsw/link) -c $< -o $@
$(ARM_DIR)/%.o: fsw/target/%.c $(ARM_HDRS) | $(ARM_DIR)/.stamp-apt
	$(ARM_PREFIX)gcc $(ARM_CFLAGS) $(arm_opt) $(INC_fsw/target) -c $< -o $@

$(ARM_ELF): $(ARM_OBJ) $(ARM_LD)
	$(ARM_PREFIX)gcc $(ARM_FLAGS) -nostartfiles -T $(ARM_LD) -Wl,--gc-sections \
	  -Wl,-Map=$(ARM_DIR)/ctf-fsw-cm7.map --specs=nano.specs --specs=nosys.specs \
	  -o $@ $(ARM_OBJ) -lm

# --- QEMU ------------------------------------------------------------------------------------
QEMU_APT := qemu-system-arm
$(BUILD)/qemu-apt/.stamp-apt:
	@$(MAKE) --no-print-directory BUILD=$(BUILD)/qemu-apt APT_PKGS="$(QEMU_APT)" $@

# --- ctf-pil: the PIL node (fsw/pil) with the LCM node of fsw/app -----------------------------
$(BUILD)/bin/ctf-pil: $(call obj,$(wildcard fsw/pil/*.c) $(LINK_SRC)) \
                      $(call obj,$(filter-out fsw/app/ctf_fsw_main.c,$(wildcard fsw/app/*.c))) \
                      $(BUILD)/lib/libctffsw.a $(BUILD)/lib/libctflcm.a
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS_LCM) -lm

pil-deps: $(BUILD)/qemu-apt/.stamp-apt $(ARM_ELF) $(BUILD)/bin/ctf-pil
all: $(BUILD)/bin/ctf-pil
# the PIL test of make test (tests/py/test_pil.py) needs the emulator and the image
pytest: pil-deps
LINT_SRC += $(wildcard fsw/pil/*.c) $(LINK_SRC) $(TARGET_SRC)

# --- make pil (not part of make test): a day of paper-tuned.json in the loop, against SIL -----
PIL_ARGS ?=
pil: deps all pil-deps fsw-arm
	@CTF_BUILD=$(BUILD) $(PY) -m ctfsil pil $(PIL_ARGS)
.PHONY: pil pil-deps

# the link's unit test (tests/unit/test_link.c) links the link's sanitizer object
$(BUILD)/tests/test_link: $(call san,$(LINK_SRC))
