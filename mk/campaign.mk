# mk/campaign.mk - Monte Carlo campaigns on Dask (docs/montecarlo.md). Not part of
# make test (tests/py/test_campaign.py runs 50-run campaigns of 0.2-day runs there).
#
#   make campaign                 the 1000-run campaign harness/campaigns/mc1000.json on a
#                                 LocalCluster of CAMPAIGN_WORKERS (2) processes into
#                                 runs/campaign-mc1000-<UTC time>/
#   make campaign-scaling         its first SCALING_RUNS (200) runs on 1 and on 2 workers:
#                                 runs/scaling-mc1000-<UTC time>/scaling.json
#   make campaign-full            the paper-length campaign harness/campaigns/full200.json
#                                 (200 dispersed runs over the full 54.6 days) into
#                                 runs/campaign-full200-<UTC time>/; its overview.md gives
#                                 the claims per run, every numeric metric and the worst
#                                 runs with their re-run commands. FULL_ARGS="--runs 20" for
#                                 its first runs only.
# CAMPAIGN=file.json runs another campaign file; CAMPAIGN_ARGS adds options (--scheduler ADDR
# for a running Dask cluster, --runs N, --out DIR).

CAMPAIGN ?= harness/campaigns/mc1000.json
CAMPAIGN_WORKERS ?= 2
CAMPAIGN_ARGS ?=
SCALING_RUNS ?= 200
CAMPAIGN_FULL ?= harness/campaigns/full200.json
FULL_ARGS ?=

campaign: deps all
	@CTF_BUILD=$(BUILD) $(PY) -m ctfsil campaign $(CAMPAIGN) \
	  --workers $(CAMPAIGN_WORKERS) $(CAMPAIGN_ARGS)

campaign-scaling: deps all
	@CTF_BUILD=$(BUILD) $(PY) -m ctfsil campaign scaling \
	  $(CAMPAIGN) --runs $(SCALING_RUNS) --workers-list 1 2 $(CAMPAIGN_ARGS)

campaign-full: deps all
	@CTF_BUILD=$(BUILD) $(PY) -m ctfsil campaign $(CAMPAIGN_FULL) \
	  --workers $(CAMPAIGN_WORKERS) $(FULL_ARGS)
.PHONY: campaign campaign-scaling campaign-full
