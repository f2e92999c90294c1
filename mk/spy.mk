# lcm-spy with the project's types (docs/tools.md §1).
#
#   make spy                 a paced run of SPY_SCENARIO (default paper-tuned.json) at SPY_SPEED
#                            (default 100x) in a private network namespace, lcm-spy in the same
#                            namespace on the run's bus; closing lcm-spy ends the run
#   make spy LOG=FILE        FILE (a run's run.lcmlog) played back by lcm-logplayer at LOG_SPEED
#                            (default 1) times the recorded pace in a private network namespace,
#                            lcm-spy in the same namespace
#   make spy LCM_URL=URL     lcm-spy alone on that bus (in the current network namespace)
#   make spy-jar             only build/java/ctf_types.jar: lcm-gen --java of lcm_types/*.lcm,
#                            compiled with javac against the lcm.jar that the pinned lcm Python
#                            package ships (.venv/lib/python3.X/site-packages/share/java/lcm.jar),
#                            with harness/java/CtfDump.java (a headless decoder, ctftools.CtfDump);
#                            needs the venv (make deps), as `make spy` does
#
# Java: Debian's headless OpenJDK 17 (javac is in the JDK); lcm-spy's charts use jchart2d
# (libjchart2d-java). Debian's own lcm-spy script (liblcm-bin) is not used: it expects
# /usr/share/java/lcm.jar of liblcm-java 1.3.1 and passes -Xincgc, which Java 17 rejects.
APT_PKGS += openjdk-17-jdk-headless libjchart2d-java

SPY_SCENARIO ?= harness/scenarios/paper-tuned.json
SPY_SPEED ?= 100
LCM_URL ?=
LOG ?=
LOG_SPEED ?= 1
JAVA_DIR := $(BUILD)/java
CTF_TYPES_JAR := $(JAVA_DIR)/ctf_types.jar
LCM_JAR_CMD = $(PY) -c 'import lcm, pathlib; print(pathlib.Path(lcm.__file__).resolve().parents[1] / "share" / "java" / "lcm.jar")'

$(CTF_TYPES_JAR): $(LCM_DEFS) harness/java/CtfDump.java | $(BUILD)/.stamp-apt
	@rm -rf $(JAVA_DIR)/src $(JAVA_DIR)/classes && mkdir -p $(JAVA_DIR)/src $(JAVA_DIR)/classes
	lcm-gen --java --jpath $(JAVA_DIR)/src $(LCM_DEFS)
	@jar=$$($(LCM_JAR_CMD)); [ -f "$$jar" ] || { echo "spy: no lcm.jar at $$jar (the lcm Python package)"; exit 1; }; \
	  echo "javac -cp $$jar ..."; \
	  javac -nowarn -encoding UTF-8 -cp "$$jar" -d $(JAVA_DIR)/classes \
	    $(JAVA_DIR)/src/ctf/*.java harness/java/CtfDump.java
	jar cf $@ -C $(JAVA_DIR)/classes .

spy-jar: $(CTF_TYPES_JAR)

spy: deps all $(CTF_TYPES_JAR)
	@if [ -n "$(LCM_URL)" ]; then \
	  PYTHONPATH=harness CTF_BUILD=$(BUILD) $(PY) -m ctfsil spy --lcm-url '$(LCM_URL)'; \
	elif [ -n "$(LOG)" ]; then \
	  PYTHONPATH=harness CTF_BUILD=$(BUILD) $(PY) -m ctfsil spy --log '$(LOG)' \
	    --log-speed $(LOG_SPEED); \
	else \
	  PYTHONPATH=harness CTF_BUILD=$(BUILD) $(PY) -m ctfsil spy --scenario $(SPY_SCENARIO) \
	    --speed $(SPY_SPEED); \
	fi
.PHONY: spy spy-jar
