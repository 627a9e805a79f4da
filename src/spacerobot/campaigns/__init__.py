"""Monte Carlo robustness campaigns: many uncertain plants, on the built-in process pool or a Dask cluster.

>>> import spacerobot as sr
>>> res = sr.run_campaign("mbft_uncertain", out="camp-mbft", runs=200)   # doctest: +SKIP
>>> res.success_probability, res.success_interval()                     # doctest: +SKIP
>>> import pandas as pd; pd.read_parquet("camp-mbft/runs")               # doctest: +SKIP

Modules: :mod:`.spec` (the TOML file), :mod:`.sampling` (distributions, designs, grids), :mod:`.requirement`
(what counts as success), :mod:`.evaluation` (metrics of a list of scenarios), :mod:`.engines` (process pool,
Dask, any executor), :mod:`.run` (chunks, resuming), :mod:`.variants` (lists of variants on the same
executors, e.g. for tuning), :mod:`.store` (manifest and Parquet shards), :mod:`.replayer`, :mod:`.report`.
See docs/campaigns.md.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> submodule; imported on first use, so that ``spacerobot campaign --help`` and the other commands
#: do not pay for pandas, scipy.stats and pyarrow
_EXPORTS = {
    "CampaignResult": ".run", "run_campaign": ".run",
    "CampaignSpec": ".spec", "Column": ".spec", "from_dict": ".spec", "load": ".spec", "load_shipped": ".spec",
    "loads": ".spec", "shipped_campaign_path": ".spec", "shipped_campaign_text": ".spec",
    "shipped_campaigns": ".spec",
    "ReplayResult": ".replayer", "campaign_spec": ".replayer", "replay": ".replayer",
    "Requirement": ".requirement", "parse_requirement": ".requirement",
    "evaluate": ".evaluation", "metric_columns": ".evaluation",
    "read_manifest": ".store", "read_table": ".store", "read_trajectories": ".store",
    "VariantPool": ".variants",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(mod, __name__), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
