# mk/bench.mk - issue 7: the batch closed loop, `make bench`, `make fsw-arm`
# (docs/performance.md). Included at the end of the Makefile.

# --- ctf-batch: plant + flight software in one process (harness/batch) ------------------
BATCH_SRC := $(wildcard harness/batch/*.c)
BATCH_HDRS := $(wildcard harness/batch/*.h)
$(call obj,$(BATCH_SRC)): $(BATCH_HDRS)

$(BUILD)/bin/ctf-batch: $(call obj,$(BATCH_SRC)) $(BUILD)/lib/libctfground.a \
                        $(BUILD)/lib/libctffsw.a $(BUILD)/lib/libctfsim.a
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS_LAPACK) $(LDLIBS_HOST)

all: $(BUILD)/bin/ctf-batch
LINT_SRC += $(BATCH_SRC)
