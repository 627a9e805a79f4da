"""Gain tuning under actuator limits and model uncertainty: ``spacerobot tune SPEC.toml --out DIR``.

>>> import spacerobot as sr
>>> res = sr.tune("nnft_uncertain_100nm", out="tune-nnft", budget=200)    # doctest: +SKIP
>>> res.feasible, res.n_feasible, res.best_gains                           # doctest: +SKIP

Modules: :mod:`.spec` (the TOML file), :mod:`.objective` (cost, constraints, violation), :mod:`.optimisers`
(CMA-ES with restarts, differential evolution), :mod:`.store` (manifest and Parquet shards), :mod:`.run`
(the search and resuming), :mod:`.outputs` (tuned scenario, top settings, figures), :mod:`.report`
(``report.html``), :mod:`.cli`. See docs/tuning.md.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "TuneResult": ".run", "tune": ".run", "best_row": ".run",
    "TuneSpec": ".spec", "Gain": ".spec", "from_dict": ".spec", "load": ".spec", "loads": ".spec",
    "load_shipped": ".spec", "shipped_specs": ".spec", "shipped_spec_text": ".spec", "resolve": ".spec",
    "read_evals": ".store", "read_runs": ".store", "read_manifest": ".store",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(mod, __name__), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
