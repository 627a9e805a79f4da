"""Tuning specifications (TOML): load and validate into an immutable :class:`TuneSpec`.

A tuning file::

    schema_version = 1
    name = "nnft_uncertain_100nm"          # lower case, digits, underscores
    title = "NNFT gains under a 100 N·m limit"
    description = "..."                    # optional
    scenario = "nnft_paper_case1"          # a shipped scenario, or a TOML file (relative to this file)
    overrides = []                         # optional PATH=VALUE changes to that scenario
    budget = 400                           # candidate settings to evaluate (each on every plant)
    seed = 0

    [solver]          # changes to the scenario's [solver]; defaults: dopri5, rtol 1e-6, atol 1e-8, record_dt 0.01
                      # (these replace the scenario's own unless written here: method = "rk4" keeps a fixed
                      # step and a zero-order hold; the metrics, peak |tau| included, are judged on the
                      # record_dt grid, so a peak between records is missed: record_dt = 0.001 to judge at 1 ms)

    [[gain]]          # one tuned value (one coordinate of the search space)
    path = "controller.K3[0]"         # a value path, or a list of paths that all get this value
    name = "K3.base"                  # optional column name (default: the first path)
    low = 0.1                         # bounds in the gain's units; low < high
    high = 100.0
    scale = "log"                     # "log" (default; needs low > 0) or "linear"
    initial = 0.5                     # optional start (default: the base scenario's value if inside, else the middle)

    [cost]            # a weighted sum of metrics, per plant; then aggregated over the plants
    weights = { rmse_after_ts = 1.0, peak_torque = 1e-5 }
    coordinates = "max"               # how a metric is reduced over the coordinates: max | mean | sum
    plants = "max"                    # how the per-plant cost is reduced over the plants: max | mean | quantile
    # quantile = 0.9                  # only with plants = "quantile" (an error otherwise)

    [constraints]     # judged on every plant: a candidate is feasible when every plant meets every constraint
    peak_torque = 100.0               # max |tau| [N m] on every coordinate (optional)
    in_funnel_after_ts = true         # default false
    completed = true                  # the run reaches t_final (default true)
    requirement = "..."               # optional extra expression in the campaign requirement language

    [plants]          # the plants a setting is judged on
    include_base = true               # the base scenario as plant 0 (default true)
    draws = 4                         # plants drawn from [[plants.parameter]] (campaign [[parameter]] tables)
    seed = 2025                       # their seed (default: the spec's seed)
    sampling = "random"               # random | lhs | sobol
    [[plants.case]]                   # a named plant: overrides of the base (PATH=VALUE)
    name = "case2"
    overrides = ["initial.q0=[1.2, 0.8, 0.8]"]
    [[plants.parameter]]
    path = "plant.masses"
    distribution = "uniform"
    mode = "relative"
    low = -0.2
    high = 0.2

    [optimiser]
    method = "cma"                    # cma (CMA-ES, the cma package: the tune extra) | de (scipy)
    restarts = "bipop"                # cma: bipop | ipop | none
    sigma0 = 0.25                     # cma: initial step in the unit cube
    popsize = 0                       # 0: the method's default (cma 4 + 3 ln D; de 5 D)
    tolx = 1e-3                       # cma: stop a run (then restart) when steps fall below this (unit cube)
    tolfun = 1e-9                     # cma: ... or the costs of recent generations differ by less than this

The optimiser searches the unit cube, one coordinate per gain (log or linear between its bounds). Every problem
is one :class:`~spacerobot.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, ValidationError

from .._frozen import KeepsParsedFiles
from .._toml_files import parse_toml, read_text, shipped_file, shipped_stems
from ..campaigns.requirement import BOOL_METRICS, PER_COORDINATE, Requirement, parse_requirement
from ..campaigns.spec import (
    SOLVER_DEFAULTS,
    ParameterSpec,
    SolverChanges,
    _plain,
    _read_base,
    _solver_table,
    refuse_chatter,
)
from ..campaigns.spec import from_dict as campaign_from_dict
from ..errors import ConfigError
from ..result import coordinate_names
from ..scenarios import Scenario, get_path, set_path
from ..scenarios import from_dict as scenario_from_dict
from ..scenarios.errors import format_errors, join_messages
from ..scenarios.notes import preset_per_plant_note
from ..scenarios.paths import canonical, contains
from ..scenarios.types import Int, Num, OptNum, Spec, Text, Texts, is_number, show
from ..sim.chatter import chatter_reason

__all__ = ["COST_METRICS", "SCHEMA_VERSION", "Gain", "TuneSpec", "from_dict", "load", "load_shipped", "loads",
           "resolve", "shipped_spec_path", "shipped_spec_text", "shipped_specs"]

SCHEMA_VERSION = 1
NAME_PATTERN = r"^[a-z][a-z0-9_]*$"
#: metrics a cost may weight (per coordinate, numeric)
COST_METRICS = tuple(m for m in PER_COORDINATE if m not in BOOL_METRICS)
#: spec keys that do not change the search history (left out of the spec hash): a resumed run may change them
_NOT_HASHED = ("title", "description", "budget")


def _paths(x: Any) -> list[str]:
    if isinstance(x, str):
        return [x]
    if isinstance(x, list) and x and all(isinstance(v, str) for v in x):
        return list(x)
    raise ValueError(f"must be a value path or a non-empty list of them, got {show(x)}")


def _bool(x: Any) -> bool:
    if not isinstance(x, bool):
        raise ValueError(f"must be true or false, got {show(x)}")
    return x


Paths = Annotated[list[str], BeforeValidator(_paths)]
Bool = Annotated[bool, BeforeValidator(_bool)]


def _weights(x: Any) -> dict[str, float]:
    if not isinstance(x, dict) or not x:
        raise ValueError(f"must be a table of metric = weight, e.g. {{ rmse_after_ts = 1.0 }}, got {show(x)}")
    out = {}
    for k, v in x.items():
        if k not in COST_METRICS:
            raise ValueError(f"unknown metric {k!r} (one of {', '.join(COST_METRICS)})")
        if not is_number(v) or not math.isfinite(v) or v < 0:
            raise ValueError(f"{k}: a weight must be a finite number >= 0, got {show(v)}")
        out[k] = float(v)
    if not any(v > 0 for v in out.values()):
        raise ValueError("at least one weight must be > 0")
    return out


Weights = Annotated[dict[str, float], BeforeValidator(_weights)]


class GainSpec(Spec):
    path: Paths
    name: Text | None = None
    low: Num
    high: Num
    scale: Literal["log", "linear"] = "log"
    initial: OptNum = None


class CostSpec(Spec):
    weights: Weights
    coordinates: Literal["max", "mean", "sum"] = "max"
    plants: Literal["max", "mean", "quantile"] = "max"
    quantile: Num = 0.9


class ConstraintSpec(Spec):
    peak_torque: OptNum = None
    in_funnel_after_ts: Bool = False
    completed: Bool = True
    requirement: Text | None = None


class CaseSpec(Spec):
    name: Text
    overrides: Texts = Field(default_factory=list)


class PlantsSpec(Spec):
    include_base: Bool = True
    draws: Int = 0
    seed: Int | None = None
    sampling: Literal["random", "lhs", "sobol"] = "random"
    case: list[CaseSpec] = Field(default_factory=list)
    parameter: list[ParameterSpec] = Field(default_factory=list)


class OptimiserSpec(Spec):
    method: Literal["cma", "de"] = "cma"
    restarts: Literal["bipop", "ipop", "none"] = "bipop"
    sigma0: Num = 0.25
    popsize: Int = 0
    tolx: Num = 1e-3
    tolfun: Num = 1e-9


class TuneFile(Spec):
    schema_version: Int
    name: Text
    title: Text
    description: Text = ""
    scenario: Text
    overrides: Texts = Field(default_factory=list)
    budget: Int
    seed: Int = 0
    solver: SolverChanges = SolverChanges()
    gain: list[GainSpec]
    cost: CostSpec
    constraints: ConstraintSpec = ConstraintSpec()
    plants: PlantsSpec = PlantsSpec()
    optimiser: OptimiserSpec = OptimiserSpec()


# -- the validated objects -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Gain:
    """One tuned value: the paths it sets, its bounds [its units] and scale; ``initial`` in the unit interval."""

    name: str
    paths: tuple[str, ...]
    low: float
    high: float
    scale: str
    initial: float  #: the start, as a unit-interval coordinate

    def value(self, u: float) -> float:
        """The gain for the unit coordinate ``u`` (clipped into [0, 1])."""
        u = min(1.0, max(0.0, float(u)))
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))

    def unit(self, value: float) -> float:
        """The unit coordinate of ``value`` (inverse of :meth:`value`, clipped into [0, 1])."""
        if self.scale == "log":
            u = (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        else:
            u = (value - self.low) / (self.high - self.low)
        return min(1.0, max(0.0, float(u)))

    def describe(self) -> str:
        return f"{self.low:g} .. {self.high:g} ({self.scale}) -> {', '.join(self.paths)}"


@dataclass(frozen=True)
class Plant(KeepsParsedFiles):
    """One plant of the robust set: its name and its raw scenario (the base with the plant's changes; read-only)."""

    name: str
    raw: Mapping[str, Any]


@dataclass(frozen=True, eq=False)
class TuneSpec(KeepsParsedFiles):
    """A validated tuning spec (immutable). ``raw``: the parsed file (with a ``--budget`` change applied);
    ``base_raw``: the base scenario after the overrides and solver changes (both read-only: the hash stays true)."""

    _PARSED = ("raw", "base_raw")

    name: str
    title: str
    description: str
    scenario: str
    base: Scenario
    gains: tuple[Gain, ...]
    weights: tuple[tuple[str, float], ...]
    coord_agg: str
    plant_agg: str
    quantile: float
    peak_torque: float | None
    in_funnel: bool
    completed: bool
    requirement: Requirement | None
    plants: tuple[Plant, ...]
    method: str
    restarts: str
    sigma0: float
    popsize: int
    tolx: float
    tolfun: float
    budget: int
    seed: int
    raw: Mapping[str, Any]
    base_raw: Mapping[str, Any]
    coordinates: tuple[str, ...]
    source: str = "<string>"
    #: caveats to print before a search starts (plants on which dopri5 chatters: sim/chatter.py)
    notes: tuple[str, ...] = ()

    @property
    def dim(self) -> int:
        return len(self.gains)

    @property
    def hash(self) -> str:
        """sha256 of everything that decides the search history (the spec without title, description and
        budget, and the base scenario as run): a folder with another hash is refused."""
        core = {k: v for k, v in self.raw.items() if k not in _NOT_HASHED}
        text = json.dumps({"spec": core, "base_scenario": self.base_raw}, sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    def gain_values(self, u: Sequence[float]) -> dict[str, float]:
        """Gain name -> value for a point ``u`` of the unit cube."""
        return {g.name: g.value(x) for g, x in zip(self.gains, u, strict=True)}

    def apply(self, raw: Mapping[str, Any], values: Mapping[str, float]) -> dict[str, Any]:
        """``raw`` with every gain's paths set to its value (``raw`` is not changed)."""
        new = dict(raw)
        for g in self.gains:
            for p in g.paths:
                new = set_path(new, p, float(values[g.name]))
        return new

    def candidate_raws(self, u: Sequence[float], label: str) -> list[dict[str, Any]]:
        """One raw scenario per plant for the candidate ``u``."""
        vals = self.gain_values(u)
        out = []
        for k, plant in enumerate(self.plants):
            r = self.apply(plant.raw, vals)
            r["name"] = f"{self.name}_{label}_p{k}"
            out.append(r)
        return out

    def tuned_raw(self, values: Mapping[str, float], note: str = "") -> dict[str, Any]:
        """The base scenario with ``values`` applied: the tuned scenario (plant 0's conditions: the base's)."""
        r = self.apply(self.base_raw, values)
        r["name"] = f"tuned_{self.name}"
        r["title"] = f"{self.base.title} - tuned ({self.name})"
        r["description"] = (f"Gains tuned by `spacerobot tune` (spec {self.name}: {self.title}). " + note).strip()
        return r


# -- validation ------------------------------------------------------------------------------------------------
def _gain(i: int, g: GainSpec, braw: Mapping[str, Any], m: int) -> Gain:
    where = f"gain[{i}]"
    for key in ("low", "high"):
        if not math.isfinite(getattr(g, key)):
            raise ConfigError(f"{where}.{key}: must be a finite number, got {getattr(g, key)!r}")
    if not g.low < g.high:
        raise ConfigError(f"{where}.low: must be < high = {g.high:g}, got {g.low:g}")
    if g.scale == "log" and g.low <= 0:
        raise ConfigError(f"{where}.low: a log-scale gain needs low > 0, got {g.low:g} (or set scale = \"linear\")")
    nominal: float | None = None
    for k, p in enumerate(g.path):
        w = f"{where}.path" + (f"[{k}]" if len(g.path) > 1 else "")
        try:
            v = get_path(braw, p)
        except ConfigError as exc:
            raise ConfigError(f"{w}: {exc}") from None
        if isinstance(v, list) and v and all(is_number(e) for e in v):
            v = v[0] if len(set(v)) == 1 else None
        elif not is_number(v):
            raise ConfigError(f"{w}: {p} is {show(v)}, not a number or a list of numbers")
        if k == 0 and v is not None:
            nominal = float(v)
    name = g.name or g.path[0]
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.\[\]]*", name):
        raise ConfigError(f"{where}.name: letters, digits, _ . [ ] only, got {name!r}")
    if g.initial is not None:
        if not g.low <= g.initial <= g.high:
            raise ConfigError(f"{where}.initial: must lie in [low, high] = [{g.low:g}, {g.high:g}], got {g.initial:g}")
        start = g.initial
    elif nominal is not None and g.low <= nominal <= g.high:
        start = nominal
    else:
        start = math.exp(0.5 * (math.log(g.low) + math.log(g.high))) if g.scale == "log" else 0.5 * (g.low + g.high)
    gain = Gain(name=name, paths=tuple(g.path), low=float(g.low), high=float(g.high), scale=g.scale, initial=0.0)
    return Gain(name=name, paths=gain.paths, low=gain.low, high=gain.high, scale=gain.scale, initial=gain.unit(start))


def _plants(spec: TuneFile, braw: dict[str, Any]) -> tuple[tuple[Plant, ...], tuple[str, ...]]:
    """The plants, and one note per case or drawn plant on which dopri5 would chatter (sim/chatter.py; the base
    scenario itself was refused before if it would)."""
    ps = spec.plants
    out: list[Plant] = []
    notes: list[str] = []

    def note(name: str, sc: Scenario) -> None:
        reason = chatter_reason(sc.controller, sc.actuator, sc.solver.method)
        if reason:
            notes.append(f"plant {name}: {reason}")
    if ps.include_base:
        out.append(Plant("base", braw))
    names = {"base"} if ps.include_base else set()
    for i, case in enumerate(ps.case):
        where = f"plants.case[{i}]"
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", case.name) or case.name in names:
            raise ConfigError(f"{where}.name: must be unique, letters, digits, _ . - only, got {case.name!r}")
        names.add(case.name)
        try:
            sc = scenario_from_dict(braw, source=case.name, overrides=case.overrides)
        except ConfigError as exc:
            raise ConfigError(f"{where}.overrides: {exc}") from None
        note(case.name, sc)
        out.append(Plant(case.name, _plain(sc.raw)))
    if ps.draws < 0:
        raise ConfigError(f"plants.draws: must be >= 0, got {ps.draws}")
    if ps.draws and not ps.parameter:
        raise ConfigError("plants.draws: draws need [[plants.parameter]] tables (what to draw)")
    if ps.parameter and not ps.draws:
        raise ConfigError("plants.parameter: given, but plants.draws = 0 (set how many plants to draw)")
    if ps.draws:
        camp = {"schema_version": 1, "name": "plants", "title": "plants", "scenario": "base", "runs": ps.draws,
                "seed": spec.seed if ps.seed is None else ps.seed, "sampling": ps.sampling,
                "parameter": [p.model_dump(exclude_none=True) for p in ps.parameter]}
        try:
            cs = campaign_from_dict(camp, source="", base_raw=braw)  # with base_raw: no chatter refusal
        except ConfigError as exc:
            raise ConfigError(f"plants.{exc}") from None
        rows = cs.draws(range(ps.draws))
        for k in range(ps.draws):
            r = cs.variant_raw(k, rows[k])
            r["name"], r["title"] = braw.get("name", "base"), braw.get("title", "base")
            try:
                sc = scenario_from_dict(r, source=f"plant draw {k}")
            except ConfigError as exc:
                raise ConfigError(f"plants.parameter: draw {k} makes an invalid plant: {exc}") from None
            note(f"draw{k}", sc)
            out.append(Plant(f"draw{k}", r))
    if not out:
        raise ConfigError("plants: no plant (include_base = false and no case or draw)")
    return tuple(out), tuple(notes)


def from_dict(raw: Mapping[str, Any], *, source: str = "<string>", base_dir: str | Path | None = None,
              budget: int | None = None) -> TuneSpec:
    """Validate a parsed tuning file (``budget`` replaces its budget: the ``--budget`` option)."""
    prefix = f"{source}: " if source else ""
    try:
        return _from_dict(raw, base_dir=Path(base_dir) if base_dir is not None else None, budget=budget,
                          source=source)
    except ConfigError as exc:
        raise ConfigError(prefix + str(exc)) from None


def _from_dict(raw: Mapping[str, Any], *, base_dir: Path | None, budget: int | None, source: str) -> TuneSpec:
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError("the tuning spec is empty (expected schema_version, name, title, scenario, budget, gain, "
                          "cost, ...)")
    data = dict(raw)
    if budget is not None:
        if isinstance(budget, bool) or not isinstance(budget, int | np.integer):
            raise ConfigError(f"--budget: must be a whole number, got {budget!r}")
        data["budget"] = int(budget)
    try:
        spec = TuneFile.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(join_messages(format_errors(exc, TuneFile, data))) from None
    if spec.schema_version != SCHEMA_VERSION:
        raise ConfigError(f"schema_version: this spacerobot reads version {SCHEMA_VERSION}, got {spec.schema_version}")
    if not re.match(NAME_PATTERN, spec.name):
        raise ConfigError(f"name: must match {NAME_PATTERN} (lower case, digits, underscores), got {spec.name!r}")
    if spec.budget < 1:
        raise ConfigError(f"budget: must be >= 1 candidate evaluation, got {spec.budget}")
    if spec.seed < 0:
        raise ConfigError(f"seed: must be >= 0, got {spec.seed}")
    if not spec.gain:
        raise ConfigError("gain: at least one [[gain]] table is needed (what to tune)")
    o = spec.optimiser
    if not 0 < o.sigma0 <= 1:
        raise ConfigError(f"optimiser.sigma0: must be in (0, 1] (a step in the unit cube), got {o.sigma0:g}")
    if o.popsize < 0 or o.popsize == 1:
        raise ConfigError(f"optimiser.popsize: must be 0 (the default) or >= 2, got {o.popsize}")
    for key in ("tolx", "tolfun"):
        if not getattr(o, key) > 0:
            raise ConfigError(f"optimiser.{key}: must be > 0, got {getattr(o, key)!r}")
    if spec.cost.plants == "quantile" and not 0 <= spec.cost.quantile <= 1:
        raise ConfigError(f"cost.quantile: must be in [0, 1], got {spec.cost.quantile:g}")
    if spec.cost.plants != "quantile" and "quantile" in spec.cost.model_fields_set:
        raise ConfigError(f"cost.quantile: only used by plants = \"quantile\" (here plants = "
                          f"\"{spec.cost.plants}\"); remove it, or set plants = \"quantile\"")
    c = spec.constraints
    if c.peak_torque is not None and not (c.peak_torque > 0 and math.isfinite(c.peak_torque)):
        raise ConfigError(f"constraints.peak_torque: must be a finite number > 0 N·m, got {c.peak_torque!r}")
    # the base scenario, with the overrides and solver changes (as campaigns do)
    scen_raw, scen_source = _read_base(spec.scenario, base_dir)
    scen_raw_solver = scen_raw.get("solver") if isinstance(scen_raw.get("solver"), Mapping) else {}
    scen_raw["solver"] = _solver_table(scen_raw, spec.solver)
    try:
        base = scenario_from_dict(scen_raw, source=scen_source, overrides=spec.overrides)
    except ConfigError as exc:
        hint = _solver_hint(data, scen_raw, scen_raw_solver, spec)
        raise ConfigError(f"scenario {spec.scenario!r} with the spec's [solver] and overrides: {exc}{hint}") from None
    refuse_chatter(base, spec.solver.method is not None)
    _refuse_unmeasurable(spec, base)
    braw = _plain(base.raw)
    m = base.robot.n_dof
    coords = tuple(coordinate_names(m))
    gains = tuple(_gain(i, g, braw, m) for i, g in enumerate(spec.gain))
    seen: dict[str, str] = {}
    for i, g in enumerate(gains):
        if g.name in seen:
            raise ConfigError(f"gain[{i}]: the name {g.name!r} is used twice (set name = \"...\")")
        seen[g.name] = f"gain[{i}]"
    owner: dict[str, str] = {}
    for i, g in enumerate(gains):
        for p in g.paths:
            # the same number twice, under an alias (plant. / robot.) or as a whole value and one of its entries
            # (controller.kd and controller.kd[1]): the later write would replace the other gain in every run
            other = next((q for q in owner if contains(q, p) or contains(p, q)), None)
            if other is not None:
                same = canonical(other) == canonical(p)
                raise ConfigError(f"gain[{i}].path: {p} is already tuned by {owner[other]}" if same else
                                  f"gain[{i}].path: {p} overlaps {other}, which {owner[other]} already tunes")
            owner[p] = f"gain[{i}]"
    req = parse_requirement(c.requirement, coords, "constraints.requirement") if c.requirement else None
    tmp = TuneSpec(name=spec.name, title=spec.title, description=spec.description, scenario=spec.scenario, base=base,
                   gains=gains, weights=tuple(spec.cost.weights.items()), coord_agg=spec.cost.coordinates,
                   plant_agg=spec.cost.plants, quantile=float(spec.cost.quantile), peak_torque=c.peak_torque,
                   in_funnel=c.in_funnel_after_ts, completed=c.completed, requirement=req, plants=(),
                   method=o.method, restarts=o.restarts, sigma0=float(o.sigma0), popsize=int(o.popsize),
                   tolx=float(o.tolx), tolfun=float(o.tolfun), budget=int(spec.budget), seed=int(spec.seed),
                   raw=_plain(data), base_raw=braw, coordinates=coords, source=source)
    # every gain at its bounds must give a valid scenario (a bad path or a bound the controller refuses)
    for u in (0.0, 1.0):
        vals = {g.name: g.value(u) for g in gains}
        try:
            scenario_from_dict(tmp.apply(braw, vals), source="bounds")
        except ConfigError as exc:
            which = "low" if u == 0.0 else "high"
            raise ConfigError(f"gain bounds: the scenario with every gain at its {which} bound is invalid: "
                              f"{exc}") from None
    plants, notes = _plants(spec, braw)
    if any(p.raw.get("robot") != braw.get("robot") for p in plants):
        note = preset_per_plant_note(base, "plant")
        notes = notes + ((note,) if note else ())
    return TuneSpec(**{**tmp.__dict__, "plants": plants, "notes": notes})


def longest_ts(base: Scenario) -> float:
    """The largest Ts [s] of the funnel the runs' after-Ts metrics are measured against (the controller's own,
    else the paper's)."""
    from ..sim.streaming import paper_funnel

    funnel = base.funnel if base.funnel is not None else paper_funnel()
    return float(np.max(np.asarray(funnel.Ts, dtype=float)))


def _refuse_unmeasurable(spec: TuneFile, base: Scenario) -> None:
    """A cost weight or constraint on a metric after the funnel's Ts, when every run ends before Ts: that metric is
    n/a for every candidate, so every cost would be NaN and nothing feasible; say so at load, in one line."""
    after = [f"cost.weights.{k}" for k in spec.cost.weights if k.endswith("_after_ts")]
    if spec.constraints.in_funnel_after_ts:
        after.append("constraints.in_funnel_after_ts")
    if not after:
        return
    ts = longest_ts(base)
    tf = base.solver.t_final
    if ts >= tf:
        raise ConfigError(f"{after[0]}: n/a for every candidate: the runs end at solver.t_final = {tf:g} s, before "
                          f"the funnel's Ts = {ts:g} s (after-Ts metrics need t_final > Ts); lengthen the run "
                          "(overrides: solver.t_final) or weight a metric of the whole run")


def _solver_hint(raw: Mapping[str, Any], scen_raw: dict[str, Any], scenario_solver: Mapping[str, Any],
                 spec: TuneFile) -> str:
    """What the spec's [solver] defaults put in place of the scenario's own settings, when that (and not the
    user's own changes) made the scenario invalid; "" otherwise.

    A tuning spec's [solver] starts from SOLVER_DEFAULTS (dopri5, rtol 1e-6, atol 1e-8, record_dt 0.01) over the
    scenario's [solver]; a scenario that needs something else (rk4 for a zero-order hold, say) then fails with
    the scenario's message, which names settings the user never wrote.
    """
    given = spec.solver
    changed = {k: v for k, v in SOLVER_DEFAULTS.items()
               if getattr(given, k) is None and scenario_solver.get(k, v) != v}
    if not changed:
        return ""
    without = {**scen_raw, "solver": {**scenario_solver, **{k: v for k, v in given.model_dump().items()
                                                            if v is not None}}}
    try:
        scenario_from_dict(without, source="", overrides=spec.overrides)
    except ConfigError:
        return ""  # invalid with the scenario's own solver settings too: the defaults are not the cause
    where = "has no [solver] table" if "solver" not in raw else "does not set " + ", ".join(sorted(changed))
    was = ", ".join(f"{k} = {_toml(scenario_solver[k])}" for k in changed)
    now = ", ".join(f"{k} = {_toml(v)}" for k, v in changed.items())
    return (f" (the spec {where}, so the tuning defaults replaced the scenario's {was} with {now}; to keep the "
            f"scenario's, write them in the spec's [solver] table: {was})")


def _toml(v: Any) -> str:
    """``v`` as written in TOML (a string quoted, a number as short as it reads)."""
    return json.dumps(v) if isinstance(v, str) else f"{v:g}" if is_number(v) else str(v)


def loads(text: str, *, source: str = "<string>", base_dir: str | Path | None = None,
          budget: int | None = None) -> TuneSpec:
    """Parse and validate tuning TOML text (see :func:`from_dict`)."""
    return from_dict(parse_toml(text, source, "a tuning spec"), source=source, base_dir=base_dir, budget=budget)


def load(path: str | Path, *, budget: int | None = None) -> TuneSpec:
    """Read and validate a tuning file; a relative ``scenario`` file is read from the file's folder."""
    p = Path(path)
    return loads(read_text(p), source=p.name, base_dir=p.resolve().parent, budget=budget)


# -- shipped specs ---------------------------------------------------------------------------------------------
def shipped_specs() -> list[str]:
    """Names of the tuning specs shipped with the package."""
    return shipped_stems("spacerobot.tuning")


def shipped_spec_path(name: str) -> Path:
    """Path of a shipped tuning spec; an unknown name raises ConfigError listing the known ones."""
    return shipped_file("spacerobot.tuning", name, "tuning spec")


def shipped_spec_text(name: str) -> str:
    """The TOML text of a shipped tuning spec (with its comments)."""
    return shipped_spec_path(name).read_text(encoding="utf-8")


def load_shipped(name: str, *, budget: int | None = None) -> TuneSpec:
    return load(shipped_spec_path(name), budget=budget)


def resolve(spec: str | Path | TuneSpec, *, budget: int | None = None) -> TuneSpec:
    """A spec object from a spec, a file path or a shipped spec name (``budget`` replaces the budget)."""
    if isinstance(spec, TuneSpec):
        if budget is None or budget == spec.budget:
            return spec
        if isinstance(budget, bool) or not isinstance(budget, int | np.integer) or budget < 1:
            raise ConfigError(f"--budget: must be a whole number >= 1, got {budget!r}")
        return TuneSpec(**{**spec.__dict__, "budget": int(budget), "raw": {**spec.raw, "budget": int(budget)}})
    p = Path(spec)
    if p.suffix == "" and not p.exists() and str(spec) in shipped_specs():
        return load_shipped(str(spec), budget=budget)
    if not p.exists():
        from ..scenarios import shipped_names
        from ..scenarios.load import no_such_input

        raise no_such_input(str(spec), "tuning spec", shipped_specs(), "spacerobot tune list", (
            ("scenario", "spacerobot run", shipped_names()),
            ("campaign", "spacerobot campaign", shipped_stems("spacerobot.campaigns"))))
    return load(p, budget=budget)
