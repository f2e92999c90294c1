# Fuzzing (docs/robustness.md). Included by the Makefile.
#
#   make fuzz [FUZZ_RUNS=N]   each libFuzzer target (clang, ASan+UBSan) for N executions
#                             (default 1e6), from tests/fuzz/seeds/TARGET; prints executions
#                             and coverage; a crash input is copied to
#                             tests/fuzz/regress/TARGET/ and the target fails
#   make fuzz-regress         (part of make test) replays tests/fuzz/seeds and
#                             tests/fuzz/regress through each target built with gcc and
#                             ASan+UBSan, without libFuzzer; fails if a target gets no
#                             input or accepts none (FUZZ_SEEDS=DIR replays DIR/TARGET)
#
# Targets: state, command, truth, health (lcm_types/ctf_msgcheck.c, the state also through
# fsw/core/ctf_mode.c with the paper table), scenario (config/ctf_scenario.c), table
# (fsw/core/ctf_table.c through ctf_fsw_init), link (fsw/link/ctf_link.c: the PIL link's
# receiver and codecs, with the target's dispatch into ctf_app_update).

FUZZ_CC ?= clang-14
FUZZ_RUNS ?= 1000000
FUZZ_DIR := $(BUILD)/fuzz
# the seed folders of make fuzz-regress (another folder: to see the checks below fail)
FUZZ_SEEDS ?= tests/fuzz/seeds
FUZZ_MSG_TARGETS := state command truth health
FUZZ_TARGETS := $(FUZZ_MSG_TARGETS) scenario table link
FUZZ_FLAGS := -std=c99 -g -O1 -w -D_DEFAULT_SOURCE -fsanitize=fuzzer,address,undefined \
              -fno-sanitize-recover=all -Itests/fuzz
FUZZ_MSG_SRC := tests/fuzz/fuzz_msg.c tests/fuzz/fuzz_app.c lcm_types/ctf_msgcheck.c $(FSW_SRC)
FUZZ_LINK_SRC := tests/fuzz/fuzz_link.c tests/fuzz/fuzz_app.c fsw/link/ctf_link.c
# libFuzzer's largest input per target: a message (the flag byte and one encoded message),
# a scenario file; the table's is its seed's size (the flag byte and one table of the
# current format), taken from the file so that a longer format is never cut short
FUZZ_MAXLEN_msg := 512
FUZZ_MAXLEN_scenario := 8192
FUZZ_MAXLEN_link := 4096
fuzz_is_state = $(if $(filter state,$(1)),1,0)

# libFuzzer's runtime comes with clang (Debian: libclang-rt-14-dev)
$(FUZZ_DIR)/.stamp-deps:
	@mkdir -p $(@D)
	@for p in clang-14 libclang-rt-14-dev; do \
	  dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'ok installed' || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then echo "deps: installing$$missing"; \
	  $(APT_INSTALL) $$missing; fi
	@touch $@

$(addprefix $(FUZZ_DIR)/fuzz_,$(FUZZ_MSG_TARGETS)): $(FUZZ_DIR)/fuzz_%: $(FUZZ_MSG_SRC) $(HDRS) \
    tests/fuzz/fuzz_common.h $(BUILD)/gen/.stamp $(FUZZ_DIR)/.stamp-deps
	$(FUZZ_CC) $(FUZZ_FLAGS) $(CPPFLAGS) -DFUZZ_TYPE=$* -DFUZZ_IS_STATE=$(call fuzz_is_state,$*) \
	  -o $@ $(FUZZ_MSG_SRC) $(LCM_GEN_C) $(LDLIBS_LCM) -lm
$(FUZZ_DIR)/fuzz_scenario: tests/fuzz/fuzz_scenario.c config/ctf_scenario.c $(HDRS) $(FUZZ_DIR)/.stamp-deps
	$(FUZZ_CC) $(FUZZ_FLAGS) $(CPPFLAGS) -o $@ tests/fuzz/fuzz_scenario.c config/ctf_scenario.c \
	  $(LDLIBS_HOST)
$(FUZZ_DIR)/fuzz_link: $(FUZZ_LINK_SRC) $(FSW_SRC) $(HDRS) tests/fuzz/fuzz_common.h \
    tests/fuzz/fuzz_app.h $(FUZZ_DIR)/.stamp-deps
	$(FUZZ_CC) $(FUZZ_FLAGS) $(CPPFLAGS) -o $@ $(FUZZ_LINK_SRC) $(FSW_SRC) -lm
$(FUZZ_DIR)/fuzz_table: tests/fuzz/fuzz_table.c $(FSW_SRC) $(HDRS) $(FUZZ_DIR)/.stamp-deps
	$(FUZZ_CC) $(FUZZ_FLAGS) $(CPPFLAGS) -o $@ tests/fuzz/fuzz_table.c $(FSW_SRC) -lm

# the paper table: the state target's flight software, and the table target's seed
# (flag byte 0 = as is, 1 = CRC recomputed)
$(FUZZ_DIR)/table.bin: $(BUILD)/bin/ctf-gen harness/scenarios/paper.json
	@mkdir -p $(@D)
	$(BUILD)/bin/ctf-gen --scenario harness/scenarios/paper.json --out $@ > /dev/null
# the navigation table (paper-tuned-nav.json: the filter's block): the state target's measured
# states are flown with it, in an application of their own
$(FUZZ_DIR)/table-nav.bin: $(BUILD)/bin/ctf-gen harness/scenarios/paper-tuned-nav.json
	@mkdir -p $(@D)
	$(BUILD)/bin/ctf-gen --scenario harness/scenarios/paper-tuned-nav.json --out $@ > /dev/null
$(FUZZ_DIR)/seeds/table/.stamp: $(FUZZ_DIR)/table.bin
	@mkdir -p $(@D)
	@{ printf '\000'; cat $<; } > $(@D)/paper-asis
	@{ printf '\001'; cat $<; } > $(@D)/paper-recrc
	@touch $@
fuzz_seed_dir = $(if $(filter table,$(1)),$(FUZZ_DIR)/seeds/table,tests/fuzz/seeds/$(1))

fuzz: $(addprefix $(FUZZ_DIR)/fuzz_,$(FUZZ_TARGETS)) $(FUZZ_DIR)/seeds/table/.stamp $(FUZZ_DIR)/table-nav.bin
	@set -e; for t in $(FUZZ_TARGETS); do \
	  case $$t in table) ml=$$(stat -c %s $(FUZZ_DIR)/seeds/table/paper-asis);; \
	    scenario) ml=$(FUZZ_MAXLEN_scenario);; link) ml=$(FUZZ_MAXLEN_link);; \
	    *) ml=$(FUZZ_MAXLEN_msg);; esac; \
	  seeds=tests/fuzz/seeds/$$t; [ $$t = table ] && seeds=$(FUZZ_DIR)/seeds/table; \
	  rm -rf $(FUZZ_DIR)/corpus/$$t $(FUZZ_DIR)/artifacts/$$t; \
	  mkdir -p $(FUZZ_DIR)/corpus/$$t $(FUZZ_DIR)/artifacts/$$t; \
	  t0=$$(date +%s); \
	  if ! CTF_FUZZ_TABLE=$(FUZZ_DIR)/table.bin CTF_FUZZ_NAV_TABLE=$(FUZZ_DIR)/table-nav.bin \
	      $(FUZZ_DIR)/fuzz_$$t -runs=$(FUZZ_RUNS) -seed=1 \
	      -max_len=$$ml -print_final_stats=1 -artifact_prefix=$(FUZZ_DIR)/artifacts/$$t/ \
	      $(FUZZ_DIR)/corpus/$$t $$seeds > $(FUZZ_DIR)/$$t.log 2>&1; then \
	    mkdir -p tests/fuzz/regress/$$t; cp $(FUZZ_DIR)/artifacts/$$t/* tests/fuzz/regress/$$t/; \
	    tail -30 $(FUZZ_DIR)/$$t.log; \
	    echo "fuzz $$t: CRASH, input copied to tests/fuzz/regress/$$t/ (commit it)"; exit 1; \
	  fi; \
	  execs=$$(sed -n 's/^stat::number_of_executed_units: *//p' $(FUZZ_DIR)/$$t.log); \
	  cov=$$(grep -o 'cov: [0-9]* ft: [0-9]*' $(FUZZ_DIR)/$$t.log | tail -1); \
	  corp=$$(ls $(FUZZ_DIR)/corpus/$$t | wc -l); \
	  echo "fuzz $$t: $$execs executions, $$cov (edges, features), corpus $$corp, no crash, $$(( $$(date +%s) - t0 )) s"; \
	done

# --- replay (make test) ---------------------------------------------------------------------
FUZZ_REPLAY_CFLAGS := $(CFLAGS) -O1 $(SANFLAGS) -Itests/fuzz
$(addprefix $(FUZZ_DIR)/replay_,$(FUZZ_MSG_TARGETS)): $(FUZZ_DIR)/replay_%: tests/fuzz/fuzz_msg.c \
    tests/fuzz/fuzz_app.c tests/fuzz/fuzz_app.h tests/fuzz/fuzz_replay_main.c \
    tests/fuzz/fuzz_common.h $(BUILD)/san/lib/libctffsw.a $(BUILD)/lib/libctflcm.a
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(FUZZ_REPLAY_CFLAGS) -DFUZZ_TYPE=$* -DFUZZ_IS_STATE=$(call fuzz_is_state,$*) -o $@ \
	  tests/fuzz/fuzz_replay_main.c tests/fuzz/fuzz_msg.c tests/fuzz/fuzz_app.c \
	  $(BUILD)/san/lib/libctffsw.a $(BUILD)/lib/libctflcm.a $(LDLIBS_LCM) -lm
$(FUZZ_DIR)/replay_link: $(FUZZ_LINK_SRC) tests/fuzz/fuzz_app.h tests/fuzz/fuzz_replay_main.c \
    tests/fuzz/fuzz_common.h $(BUILD)/san/lib/libctffsw.a
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(FUZZ_REPLAY_CFLAGS) -o $@ tests/fuzz/fuzz_replay_main.c $(FUZZ_LINK_SRC) \
	  $(BUILD)/san/lib/libctffsw.a -lm
$(FUZZ_DIR)/replay_scenario: tests/fuzz/fuzz_scenario.c tests/fuzz/fuzz_replay_main.c \
    $(BUILD)/san/lib/libctfconfig.a
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(FUZZ_REPLAY_CFLAGS) -o $@ tests/fuzz/fuzz_replay_main.c \
	  tests/fuzz/fuzz_scenario.c $(BUILD)/san/lib/libctfconfig.a $(LDLIBS_HOST)
$(FUZZ_DIR)/replay_table: tests/fuzz/fuzz_table.c tests/fuzz/fuzz_replay_main.c \
    $(BUILD)/san/lib/libctffsw.a
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(FUZZ_REPLAY_CFLAGS) -o $@ tests/fuzz/fuzz_replay_main.c \
	  tests/fuzz/fuzz_table.c $(BUILD)/san/lib/libctffsw.a -lm

# Every target must get inputs (a missing or empty seed folder is an error, not a pass) and
# accept at least one of them through its whole path (fuzz_common.h, fuzz_counts_t: for the
# state target a NOMINAL command from the flight application with the paper table): a seed
# set that stops reaching the code behind the checks fails. The state target aborts without
# a valid $CTF_FUZZ_TABLE; the rule always passes the paper table, a prerequisite.
fuzz-regress: $(addprefix $(FUZZ_DIR)/replay_,$(FUZZ_TARGETS)) $(FUZZ_DIR)/table.bin \
    $(FUZZ_DIR)/table-nav.bin $(FUZZ_DIR)/seeds/table/.stamp
	@set -e; for t in $(FUZZ_TARGETS); do \
	  seeds=$(FUZZ_SEEDS)/$$t; [ $$t = table ] && seeds=$(FUZZ_DIR)/seeds/table; \
	  nseeds=$$(find $$seeds -type f ! -name '.*' ! -name '*.md' 2>/dev/null | wc -l); \
	  if [ "$$nseeds" -eq 0 ]; then echo "fuzz-regress $$t: no seed in $$seeds: FAILED"; exit 1; fi; \
	  files=$$(find $$seeds tests/fuzz/regress/$$t -type f ! -name '.*' ! -name '*.md' 2>/dev/null | sort); \
	  printf 'fuzz-regress %s: ' $$t; \
	  CTF_FUZZ_TABLE=$(FUZZ_DIR)/table.bin CTF_FUZZ_NAV_TABLE=$(FUZZ_DIR)/table-nav.bin \
	    ASAN_OPTIONS=detect_leaks=1 $(FUZZ_DIR)/replay_$$t \
	    --min-accepted 1 --min-nominal 1 \
	    $$(case $$t in state|link) echo --min-measured 1;; esac) $$files; \
	done

test: fuzz-regress
.PHONY: fuzz fuzz-regress
