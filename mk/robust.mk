# Robustness (docs/robustness.md): the fault-injection proxy, the allocation counter of the
# flight node, valgrind memcheck of a short SIL run. Included by the Makefile.

FAULTS_SRC := $(wildcard faults/*.c)
BINS += $(BUILD)/bin/ctf-faultproxy
LINT_SRC += $(FAULTS_SRC)

$(BUILD)/bin/ctf-faultproxy: $(call obj,$(FAULTS_SRC)) $(BUILD)/lib/libctflcm.a
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $^ $(LDLIBS_LCM) -lm

all: $(BUILD)/bin/ctf-faultproxy

# The allocation counter (LD_PRELOAD) and its self-test, used by tests/py/test_robust.py.
ALLOC_TOOLS := $(BUILD)/tests/ctf_alloc_count.so $(BUILD)/tests/ctf_alloc_selftest
$(BUILD)/tests/ctf_alloc_count.so: tests/alloc/ctf_alloc_count.c
	@mkdir -p $(@D)
	$(CC) -O1 -g -Wall -Wextra -Werror -shared -fPIC -o $@ $< -ldl
$(BUILD)/tests/ctf_alloc_selftest: tests/alloc/ctf_alloc_selftest.c
	@mkdir -p $(@D)
	$(CC) $(WARN) -O1 -g -o $@ $< $(LDLIBS_LCM)
pytest: $(ALLOC_TOOLS)

# the valgrind memcheck test (tests/py/test_robust.py) needs valgrind
APT_PKGS += valgrind
