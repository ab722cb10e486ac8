"""Robustness campaigns: many closed-loop runs over drawn parameters, on Dask, with a report
(docs/campaigns.md). spec -> design -> run (a pure function of spec and index) -> store
(Parquet per batch) -> report."""

from hil_bench.campaign.design import draw, run_seed, unit_design
from hil_bench.campaign.engine import CampaignRun, run_campaign
from hil_bench.campaign.run import run_index, simulate_index
from hil_bench.campaign.spec import CampaignSpec, load_spec
from hil_bench.campaign.store import Store

__all__ = ["CampaignSpec", "CampaignRun", "Store", "load_spec", "draw", "run_seed",
           "unit_design", "run_index", "simulate_index", "run_campaign"]
