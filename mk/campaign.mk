# mk/campaign.mk - Monte Carlo campaigns on Dask (docs/montecarlo.md). Not part of
# make test (tests/py/test_campaign.py runs 50-run campaigns of 0.2-day runs there).
#
#   make campaign                 the 1000-run campaign harness/campaigns/mc1000.json on a
#                                 LocalCluster of CAMPAIGN_WORKERS (2) processes into
#                                 runs/campaign-mc1000-<UTC time>/
#   make campaign-scaling         its first SCALING_RUNS (200) runs on 1 and on 2 workers:
#                                 runs/scaling-mc1000-<UTC time>/scaling.json
# CAMPAIGN=file.json runs another campaign file; CAMPAIGN_ARGS adds options (--scheduler ADDR
# for a running Dask cluster, --runs N, --out DIR).

CAMPAIGN ?= harness/campaigns/mc1000.json
CAMPAIGN_WORKERS ?= 2
CAMPAIGN_ARGS ?=
SCALING_RUNS ?= 200

campaign: deps all
	@CTF_BUILD=$(BUILD) $(PY) -m ctfsil campaign $(CAMPAIGN) \
	  --workers $(CAMPAIGN_WORKERS) $(CAMPAIGN_ARGS)

campaign-scaling: deps all
	@CTF_BUILD=$(BUILD) $(PY) -m ctfsil campaign scaling \
	  $(CAMPAIGN) --runs $(SCALING_RUNS) --workers-list 1 2 $(CAMPAIGN_ARGS)
.PHONY: campaign campaign-scaling
