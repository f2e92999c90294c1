# mk/mutate.mk - `make mutate` (not part of make test): the mutation check of docs/testing.md.
# Each mutant of tests/mutate/mutants.toml is applied to a private copy of the tree (never to
# the working tree), its suite's fast tests are built and run there; the report is
# build/mutate/report.md and report.json. MUTANTS=id1,id2 runs those only.
MUTANTS ?=
mutate: deps all $(UNIT_BINS)
	@nice -n 10 $(PY) tests/mutate/run.py --build $(BUILD) --out $(BUILD)/mutate $(if $(MUTANTS),--only $(MUTANTS))
mutate-check:
	@$(PY) tests/mutate/run.py --check
.PHONY: mutate mutate-check
