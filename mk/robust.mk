# Robustness (docs/robustness.md): the fault-injection proxy, the allocation counter of the
# flight node, valgrind memcheck of a short SIL run. Included by the Makefile.

FAULTS_SRC := $(wildcard faults/*.c)
BINS += $(BUILD)/bin/ctf-faultproxy
LINT_SRC += $(FAULTS_SRC)

$(BUILD)/bin/ctf-faultproxy: $(call obj,$(FAULTS_SRC)) $(BUILD)/lib/libctflcm.a
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS_LCM) -lm

all: $(BUILD)/bin/ctf-faultproxy
