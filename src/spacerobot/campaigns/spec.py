"""Campaign specifications (TOML): load and validate into an immutable :class:`CampaignSpec`.

A campaign file::

    schema_version = 1
    name = "mbft_uncertain"                 # lower case, digits, underscores
    title = "MBFT under mass, inertia and dead-zone uncertainty"
    description = "..."                     # optional
    scenario = "mbft"                       # a shipped scenario, or a TOML file (relative to this file)
    overrides = ["solver.t_final=20"]       # optional PATH=VALUE changes to that scenario
    runs = 1000                             # total number of runs (a grid: default one per point)
    seed = 1                                # default 0
    chunk_size = 50                         # runs per shard (the unit of work and of resuming); default 50
    sampling = "random"                     # "random" (default), "lhs" or "sobol"
    requirement = "ok and in_funnel_after_ts and peak_torque <= 100"   # default "ok"; see requirement.py

    [solver]          # changes to the scenario's [solver]; defaults: dopri5, rtol 1e-6, atol 1e-8, record_dt 0.01
    rtol = 1e-6

    [[parameter]]     # a random parameter (one per table)
    path = "plant.masses"            # a value path (spacerobot.scenarios.paths), or a list of them
    distribution = "uniform"         # uniform(low, high) | normal(mean=0, std) | truncnormal(mean=0, std,
    low = -0.2                       #   low, high) | lognormal(mu=0, sigma) | seed (an integer seed per run,
                                     #   for a disturbance's or the noise's seed; no mode)
    high = 0.2
    mode = "relative"                # value = nominal (1 + x); "scale": nominal x; "offset": nominal + x;
                                     #   "absolute": x
    shared = false                   # a list path: one independent draw per entry (default), or one for all

    [[grid]]          # a grid axis (at most two): the runs sweep the full product of the axes' values
    path = ["dead_zone.b_right", "-dead_zone.b_left"]   # "-": this target gets -x (absolute, offset modes)
    mode = "absolute"
    values = [2.0, 4.0, 6.0]         # or start, stop, num (both ends included)

    [report]
    worst_by = "rmse_after_ts"       # the metric the worst runs are ranked by (max over the coordinates)
    n_worst = 10

Each parameter is a *column* of the campaign's table: its draw ``x``, named after its first path (with
``[i]`` for the entries of a list path drawn one by one) or ``name``. Several paths in one parameter receive
the same draw, each transformed by the mode with its own nominal value. Every problem is one
:class:`~spacerobot.errors.ConfigError` naming the key, like scenario files.

Why ~670 lines: the whole campaign file format lives here (distributions, grids, sampling, requirement,
execution settings) with its validation and one-line messages, so that a reader finds every key in one file.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import re
import tomllib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, ValidationError

from .. import _memory
from .._frozen import KeepsParsedFiles
from .._toml_files import parse_toml, read_text, shipped_file, shipped_stems
from ..errors import ConfigError
from ..metrics import JOINT_METRICS
from ..result import coordinate_names
from ..scenarios import Scenario, get_path, set_paths, shipped_names, shipped_text
from ..scenarios import from_dict as scenario_from_dict
from ..scenarios.errors import format_errors, join_messages
from ..scenarios.notes import preset_per_plant_note
from ..scenarios.paths import canonical, contains
from ..scenarios.types import Int, OptNum, Spec, Text, Texts, Vec, is_number, show
from ..sim.chatter import chatter_reason
from .requirement import PER_COORDINATE, Requirement, parse_requirement
from .sampling import Distribution, design, grid_values

__all__ = [
    "MODES",
    "SCHEMA_VERSION",
    "CampaignSpec",
    "Column",
    "Target",
    "from_dict",
    "load",
    "load_shipped",
    "loads",
    "shipped_campaign_path",
    "shipped_campaign_text",
    "shipped_campaigns",
]

SCHEMA_VERSION = 1
NAME_PATTERN = r"^[a-z][a-z0-9_]*$"
MODES = ("absolute", "relative", "offset", "scale")
#: the campaign's solver defaults, applied over the base scenario's [solver] (then the spec's [solver] wins)
SOLVER_DEFAULTS: dict[str, Any] = {"method": "dopri5", "rtol": 1e-6, "atol": 1e-8, "record_dt": 0.01}
#: spec keys that do not change the table (left out of the spec hash, so they may change between sessions)
_NOT_HASHED = ("title", "description", "report")
#: the table's own column names (a parameter may not take them)
_RESERVED = frozenset({"run_id", "status", "status_time", "success", "message", "n_steps", "n_rejected"})


# -- stage 1: keys and types -----------------------------------------------------------------------------------
def _bool(x: Any) -> bool:
    if not isinstance(x, bool):
        raise ValueError(f"must be true or false, got {show(x)}")
    return x


def _paths(x: Any) -> list[str]:
    if isinstance(x, str):
        return [x]
    if isinstance(x, list) and x and all(isinstance(v, str) for v in x):
        return list(x)
    raise ValueError(f"must be a value path or a non-empty list of them, got {show(x)}")


Bool = Annotated[bool, BeforeValidator(_bool)]
Paths = Annotated[list[str], BeforeValidator(_paths)]


class ParameterSpec(Spec):
    path: Paths
    name: Text | None = None
    distribution: Literal["uniform", "normal", "truncnormal", "lognormal", "seed"]
    mode: Literal["absolute", "relative", "offset", "scale"] | None = None  #: required, except for a seed
    shared: Bool = False
    low: OptNum = None
    high: OptNum = None
    mean: OptNum = None
    std: OptNum = None
    mu: OptNum = None
    sigma: OptNum = None


class GridSpec(Spec):
    path: Paths
    name: Text | None = None
    mode: Literal["absolute", "relative", "offset", "scale"]
    values: Vec | None = None
    start: OptNum = None
    stop: OptNum = None
    num: Int | None = None


class SolverChanges(Spec):
    method: Literal["rk4", "dopri5"] | None = None
    t_final: OptNum = None
    dt: OptNum = None
    record_dt: OptNum = None
    dt_min: OptNum = None
    state_limit: OptNum = None
    rtol: OptNum = None
    atol: OptNum = None
    sample_period: OptNum = None


class TrajectorySpec(Spec):
    stride: Int = 1
    variables: Texts = Field(default_factory=lambda: ["e", "tau"])


class ReportSpec(Spec):
    worst_by: Text = "rmse_after_ts"
    n_worst: Int = 10


class CampaignFile(Spec):
    schema_version: Int
    name: Text
    title: Text
    description: Text = ""
    scenario: Text
    overrides: Texts = Field(default_factory=list)
    runs: Int | None = None
    seed: Int = 0
    chunk_size: Int = 50
    sampling: Literal["random", "lhs", "sobol"] = "random"
    requirement: Text = "ok"
    solver: SolverChanges = SolverChanges()
    parameter: list[ParameterSpec] = Field(default_factory=list)
    grid: list[GridSpec] = Field(default_factory=list)
    report: ReportSpec = ReportSpec()
    trajectories: TrajectorySpec | None = None


# -- the validated objects -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Target:
    """One value a column sets: ``path`` (as written, no sign), ``negate`` (the ``-`` prefix) and the base
    scenario's ``nominal`` there (a number, or a tuple for a whole list set at once)."""

    path: str
    negate: bool
    nominal: float | tuple[float, ...]
    #: the scenario's schema says the value is an integer (``environment.delay_samples``, ``funnel.order``, ...)
    integer: bool = False

    @property
    def table(self) -> str:
        """The top-level table the path is in (aliases resolved): ``plant.masses[1]`` -> ``robot``."""
        return canonical(self.path).split(".", 1)[0].split("[", 1)[0]

    def value(self, mode: str, x: float) -> float | int | list[float | int]:
        """The new value for the draw ``x`` (units of the target)."""
        if isinstance(self.nominal, tuple):
            return [self._one(mode, nom, x) for nom in self.nominal]
        return self._one(mode, self.nominal, x)

    def _one(self, mode: str, nominal: float, x: float) -> float | int:
        v = _transform(mode, nominal, x, self.negate)
        return int(v) if self.integer else v  # checked integer-valued at load (_check_integer_target)


def _transform(mode: str, nominal: float, x: float, negate: bool) -> float | int:
    if mode == "seed":  # a seed column: the draw is the integer itself
        return int(x)
    s = -x if negate else x
    if mode == "absolute":
        return float(s)
    if mode == "offset":
        return float(nominal + s)
    if mode == "relative":
        return float(nominal * (1.0 + x))
    return float(nominal * x)  # scale


def integer_field(raw: Mapping[str, Any], path: str) -> bool:
    """Whether the scenario's schema (:mod:`spacerobot.scenarios.specs` and, for ``[controller]``, the built-in
    type's model in :mod:`spacerobot.scenarios.controllers`) declares the value at ``path`` an integer (``Int``
    or ``IntOrVec``): ``environment.delay_samples``, ``environment.disturbance.n_terms``,
    ``controller.funnel.order``, the seeds, ... False where the schema does not say (a user's controller class)."""
    from ..scenarios.controllers import _SPECS as CONTROLLER_SPECS
    from ..scenarios.paths import parse_path
    from ..scenarios.specs import ScenarioSpec

    keys = [k for k in parse_path(canonical(path)) if isinstance(k, str)]
    if not keys:
        return False
    models: list[Any] = [ScenarioSpec]
    if keys[0] == "controller":
        ctrl = raw.get("controller")
        ctype = ctrl.get("type") if isinstance(ctrl, Mapping) else None
        if ctype not in CONTROLLER_SPECS:
            return False
        models, keys = [CONTROLLER_SPECS[ctype]], keys[1:]
    for depth, key in enumerate(keys):
        fields = [m.model_fields[key] for m in models if key in m.model_fields]
        if not fields:
            return False
        if depth == len(keys) - 1:
            return any(_is_integer_annotation(f) for f in fields)
        models = [m for f in fields for m in _models_in(f.annotation)]
    return False  # pragma: no cover - the loop returns


def _is_integer_annotation(field_info: Any) -> bool:
    from ..scenarios import types as scenario_types

    funcs = {getattr(m, "func", None) for m in field_info.metadata}
    return bool(funcs & {scenario_types._integer, scenario_types._integer_or_integers})


def _models_in(annotation: Any) -> list[Any]:
    """The pydantic models an annotation may hold (through Optional, unions and Annotated)."""
    import typing

    from pydantic import BaseModel

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in _models_in(a)]


def _check_integer_target(where: str, path: str, mode: str, nominal: float | tuple[float, ...], negate: bool,
                          dist: Distribution | None, grid: tuple[float, ...] | None) -> None:
    """An integer field takes integers only: a grid whose values (after the mode) are whole numbers; a
    continuous distribution or a value with a fraction is refused, naming the path."""
    if dist is not None:
        raise ConfigError(f"{where}: {path} is an integer, and a {dist.kind} distribution draws fractions; sweep "
                          "it with a [[grid]] of integer values instead (e.g. values = [0, 1, 2], mode = "
                          "\"absolute\")")
    for x in grid or ():
        for nom in np.atleast_1d(nominal):
            v = _transform(mode, float(nom), x, negate)
            said = f"the grid value {x:g}" if mode == "absolute" else f"{mode} of the grid value {x:g}"
            if not (math.isfinite(v) and float(v).is_integer()):
                raise ConfigError(f"{where}: {path} is an integer, but {said} gives {v:g}; use a grid of integer "
                                  "values (mode = \"absolute\")")
            if not -(2.0 ** 63) <= v < 2.0 ** 63:  # the table's int64 column (a larger value wrapped to -2^63)
                raise ConfigError(f"{where}: {path} is an integer, but {said} gives {v:g}, beyond the 64-bit "
                                  "integers a table column holds")


@dataclass(frozen=True)
class Column:
    """One column of the campaign table: a grid axis (``grid`` holds its values) or a random parameter."""

    name: str
    mode: str
    targets: tuple[Target, ...]
    distribution: Distribution | None = None
    grid: tuple[float, ...] | None = None

    @property
    def is_grid(self) -> bool:
        return self.grid is not None

    @property
    def is_seed(self) -> bool:
        """A ``seed`` column: each run's own random-number seed (its value names a realisation)."""
        return self.distribution is not None and self.distribution.is_seed

    @property
    def is_integer(self) -> bool:
        """An int64 column of the table: a seed, or a grid over an integer field of the scenario."""
        return self.is_seed or (self.is_grid and any(t.integer for t in self.targets))

    def describe(self) -> str:
        what = (f"grid {', '.join(f'{v:g}' for v in self.grid)}" if self.grid is not None
                else self.distribution.describe())  # type: ignore[union-attr]
        paths = ", ".join(("-" if t.negate else "") + t.path for t in self.targets)
        return f"{what} ({self.mode}) -> {paths}"


@dataclass(frozen=True, eq=False)
class CampaignSpec(KeepsParsedFiles):
    """A validated campaign (immutable). ``raw`` is the parsed file (with a ``--runs`` change applied) and
    ``base_raw`` the base scenario after the campaign's overrides and solver changes (both read-only: the hash
    stays true)."""

    _PARSED = ("raw", "base_raw")

    name: str
    title: str
    description: str
    scenario: str
    base: Scenario
    columns: tuple[Column, ...]
    runs: int
    seed: int
    chunk_size: int
    sampling: str
    requirement: Requirement
    worst_by: str
    n_worst: int
    raw: Mapping[str, Any]
    base_raw: Mapping[str, Any]
    source: str = "<string>"
    coordinates: tuple[str, ...] = field(default=())
    #: stored trajectories: the variables and the stride (every stride-th record), or None
    trajectories: tuple[tuple[str, ...], int] | None = None
    #: caveats to print before the runs start (scenarios.notes.preset_per_plant_note)
    notes: tuple[str, ...] = ()

    @property
    def grid_columns(self) -> tuple[Column, ...]:
        return tuple(c for c in self.columns if c.is_grid)

    @property
    def random_columns(self) -> tuple[Column, ...]:
        return tuple(c for c in self.columns if not c.is_grid)

    @property
    def studied_columns(self) -> tuple[Column, ...]:
        """The columns whose value is a magnitude (not a seed): the report's sensitivity and scatter plots."""
        return tuple(c for c in self.columns if not c.is_seed)

    @property
    def n_points(self) -> int:
        """Grid points (1 without a grid)."""
        return int(np.prod([len(c.grid) for c in self.grid_columns])) if self.grid_columns else 1  # type: ignore

    @property
    def n_chunks(self) -> int:
        return -(-self.runs // self.chunk_size)

    def chunk_runs(self, chunk: int) -> range:
        """The run ids of chunk ``chunk``."""
        return range(chunk * self.chunk_size, min(self.runs, (chunk + 1) * self.chunk_size))

    def draws(self, run_ids: Sequence[int] | np.ndarray) -> np.ndarray:
        """The draws of the given runs, shape (len(run_ids), len(columns)), in column order (grid axes first)."""
        dists = [c.distribution for c in self.random_columns]
        axes = [c.grid for c in self.grid_columns]
        return design(self.sampling, self.seed, run_ids, self.runs, dists, axes)  # type: ignore[arg-type]

    @property
    def hash(self) -> str:
        """sha256 of everything that decides the table: the spec (without title, description, report) and the
        base scenario as run."""
        core = {k: v for k, v in self.raw.items() if k not in _NOT_HASHED}
        text = json.dumps({"spec": core, "base_scenario": self.base_raw}, sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    def variant_raw(self, run_id: int, row: Sequence[float]) -> dict[str, Any]:
        """The raw scenario of one run (the base with the run's draws applied, renamed after the run)."""
        return variant_raw(self.base_raw, self.columns, row, self.name, run_id)

    def variant(self, run_id: int, row: Sequence[float]) -> Scenario:
        """The validated scenario of one run (ConfigError if the draws make it invalid, e.g. a negative mass)."""
        return scenario_from_dict(self.variant_raw(run_id, row), source=f"{self.name} run {run_id}")


def variant_raw(base_raw: Mapping[str, Any], columns: Sequence[Column], row: Sequence[float], campaign: str,
                run_id: int) -> dict[str, Any]:
    """``base_raw`` with each column's draw applied to its targets; name and title say which run it is."""
    new: dict[str, Any] = dict(base_raw)  # tables are replaced, never changed in place: base_raw stays intact
    items = [(t.path, t.value(col.mode, float(x))) for col, x in zip(columns, row, strict=True) for t in col.targets]
    tables = dict.fromkeys(t.table for col in columns for t in col.targets)
    # set_paths copies what it is given, once: give it only the targets' tables (and the robot table, from which
    # a broadcast funnel parameter reads the number of coordinates), not the whole scenario
    part = set_paths({k: new[k] for k in (*tables, "robot") if k in new}, items)
    for top in tables:
        new[top] = part[top]
    new["name"] = run_scenario_name(campaign, run_id)
    new["title"] = f"campaign {campaign}, run {run_id} (base: {base_raw.get('name', '?')})"
    return new


def run_scenario_name(campaign: str, run_id: int) -> str:
    """The scenario name of a run: ``<campaign>_run<id, 6 digits>``."""
    return f"{campaign}_run{run_id:06d}"


# -- stage 2: meaning ------------------------------------------------------------------------------------------
def _numeric_at(raw: Mapping[str, Any], path: str, where: str) -> float | tuple[float, ...]:
    try:
        v = get_path(raw, path)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if is_number(v):
        return float(v)
    if isinstance(v, list) and v and all(is_number(e) for e in v):
        return tuple(float(e) for e in v)
    raise ConfigError(f"{where}: {path} is {show(v)}, not a number or a list of numbers")


def _integer_at(raw: Mapping[str, Any], path: str, where: str) -> None:
    """A seed column's target must be one integer of the base scenario (a random-number seed)."""
    v = get_path(raw, path)
    seedlike = path.replace(" ", "").rsplit(".", 1)[-1].split("[", 1)[0].endswith("seed")
    if isinstance(v, bool) or not isinstance(v, int) or not seedlike:  # an integer such as a delay is no seed
        what = f"{path} is {show(v)}" if not isinstance(v, int) or isinstance(v, bool) else \
            f"{path} is an integer but not a random-number seed"
        raise ConfigError(f"{where}: {what}; a seed distribution sets one integer, a random-number seed such as "
                          "environment.disturbance.seed or environment.noise.seed (a key named seed)")


def _entries(path: str, nominal: float | tuple[float, ...]) -> list[str]:
    c = canonical(path)
    return [f"{c}[{i}]" for i in range(len(nominal))] if isinstance(nominal, tuple) else [c]


def _columns_of(spec: ParameterSpec | GridSpec, mode: str, where: str, raw: Mapping[str, Any], shared: bool,
                dist: Distribution | None, grid: tuple[float, ...] | None) -> list[Column]:
    parsed: list[tuple[str, bool, float | tuple[float, ...], bool]] = []
    for k, text in enumerate(spec.path):
        w = f"{where}.path" + (f"[{k}]" if len(spec.path) > 1 else "")
        t = text.strip()
        negate = t.startswith("-")
        p = t[1:].strip() if negate else t
        if negate and mode in ("relative", "scale", "seed"):
            raise ConfigError(f"{w}: '-{p}': a '-' target only makes sense for the absolute and offset modes "
                              f"(mode {mode} keeps the nominal's sign)")
        if mode == "seed":
            _integer_at(raw, p, w)
        nominal = _numeric_at(raw, p, w)
        for zero_does_nothing in ("relative", "scale"):
            if mode == zero_does_nothing and any(v == 0 for v in np.atleast_1d(nominal)):
                raise ConfigError(f"{w}: {p} is 0 in the base scenario, so a {mode} change does nothing; use mode "
                                  "absolute or offset")
        integer = mode != "seed" and integer_field(raw, p)
        if integer:
            _check_integer_target(w, p, mode, nominal, negate, dist, grid)
        parsed.append((p, negate, nominal, integer))
    base_name = spec.name or parsed[0][0]
    if spec.name is not None and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.\[\]]*", spec.name):
        raise ConfigError(f"{where}.name: letters, digits, _ . [ ] only, got {spec.name!r}")
    lists = [isinstance(nom, tuple) for _, _, nom, _ in parsed]
    if shared or not any(lists):
        targets = tuple(Target(p, neg, nom, integer) for p, neg, nom, integer in parsed)
        return [Column(base_name, mode, targets, dist, grid)]
    lengths = {len(nom) for _, _, nom, _ in parsed if isinstance(nom, tuple)}
    if not all(lists) or len(lengths) != 1:
        raise ConfigError(f"{where}.path: the paths name lists of different lengths (or a list and a number); "
                          "drawing one value per entry needs equal lists (or set shared = true)")
    n = lengths.pop()
    return [Column(f"{base_name}[{i}]", mode, tuple(Target(f"{p}[{i}]", neg, nom[i], integer)  # type: ignore[index]
                                                         for p, neg, nom, integer in parsed), dist, grid)
            for i in range(n)]


def _solver_table(base: Mapping[str, Any], changes: SolverChanges) -> dict[str, Any]:
    given = {k: v for k, v in changes.model_dump().items() if v is not None}
    solver = dict(base.get("solver", {})) if isinstance(base.get("solver"), Mapping) else {}
    new = {**solver, **SOLVER_DEFAULTS, **given}
    if new.get("method") == "rk4":
        for key in ("rtol", "atol"):
            if key not in given:
                new.pop(key, None)
    return new


def _read_base(scenario: str, base_dir: Path | None) -> tuple[dict[str, Any], str]:
    """The base scenario's raw dict and its source name: a shipped name, or a file relative to ``base_dir``."""
    looks_like_file = scenario.endswith(".toml") or "/" in scenario or "\\" in scenario
    if not looks_like_file:
        if scenario not in shipped_names():
            names = shipped_names()
            close = difflib.get_close_matches(scenario, names, n=1, cutoff=0.75)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"scenario: no shipped scenario named {scenario!r}{hint} (known: {', '.join(names)}; "
                              "or give a .toml file)")
        return tomllib.loads(shipped_text(scenario)), scenario
    p = Path(scenario)
    if not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    if not p.is_file():
        raise ConfigError(f"scenario: no such file {str(p)!r}")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8")), p.name
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"scenario: cannot read {p.name}: {exc}") from None


def from_dict(raw: Mapping[str, Any], *, source: str = "<string>", base_dir: str | Path | None = None,
              runs: int | None = None, base_raw: Mapping[str, Any] | None = None) -> CampaignSpec:
    """Validate a parsed campaign file and build the :class:`CampaignSpec`.

    Args:
        raw: the parsed TOML.
        source: its name, for messages.
        base_dir: the folder a relative ``scenario`` file is read from (default: the working directory).
        runs: replaces the file's ``runs`` (the ``--runs`` option).
        base_raw: the base scenario as run (from a campaign folder's manifest): used instead of reading
            ``scenario`` again, so a replay does not depend on the file still being there.

    Without ``base_raw``, a campaign on which dopri5 would chatter (the base scenario or one of 8 runs spread
    over the design) is refused (:func:`refuse_chatter`). With it the check is skipped: a stored campaign was
    accepted when it started, and gain tuning, which passes its base for the plants, reports such plants as notes.
    """
    prefix = f"{source}: " if source else ""
    try:
        out = _from_dict(raw, base_dir=Path(base_dir) if base_dir is not None else None, runs=runs,
                         base_raw=base_raw, source=source)
        if base_raw is None:
            refuse_chatter(out.base, _method_given(out.raw), _sample_variants(out))
        return out
    except ConfigError as exc:
        raise ConfigError(prefix + str(exc)) from None


def _base_error(spec: CampaignFile, own_raw: Mapping[str, Any], source: str, exc: ConfigError) -> str:
    """The message for a base scenario that the campaign's [solver] and overrides make invalid.

    When the campaign's [solver] gives no method, its default (dopri5) replaces the scenario's own; if the
    scenario is valid with its own method, that replacement is the cause, and the message says so (the scenario's
    words alone, e.g. "sample_period: the zero-order hold needs method = "rk4"", blame a file that says rk4)."""
    default = SOLVER_DEFAULTS["method"]
    solver = own_raw.get("solver")
    own = solver.get("method") if isinstance(solver, Mapping) else None
    if spec.solver.method is None and isinstance(own, str) and own != default:
        changes = spec.solver.model_copy(update={"method": own})
        try:
            scenario_from_dict({**own_raw, "solver": _solver_table(own_raw, changes)}, source=source,
                               overrides=spec.overrides)
        except ConfigError:
            pass
        else:
            return (f"solver.method: missing, so the campaign runs its default method = \"{default}\", not the "
                    f"scenario's \"{own}\", and the scenario is invalid on {default} ({exc}); set method = "
                    f"\"{own}\" in the campaign's [solver]")
    return f"scenario {spec.scenario!r} with the campaign's [solver] and overrides: {exc}"


def _from_dict(raw: Mapping[str, Any], *, base_dir: Path | None, runs: int | None,
               base_raw: Mapping[str, Any] | None, source: str) -> CampaignSpec:
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError("the campaign is empty (expected schema_version, name, title, scenario, runs, ...)")
    data = dict(raw)
    if runs is not None:
        if isinstance(runs, bool) or not isinstance(runs, int | np.integer):
            raise ConfigError(f"--runs: must be a whole number, got {runs!r}")
        data["runs"] = int(runs)
    try:
        spec = CampaignFile.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(join_messages(format_errors(exc, CampaignFile, data))) from None
    if spec.schema_version != SCHEMA_VERSION:
        raise ConfigError(f"schema_version: this spacerobot reads version {SCHEMA_VERSION}, got {spec.schema_version}")
    if not re.match(NAME_PATTERN, spec.name):
        raise ConfigError(f"name: must match {NAME_PATTERN} (lower case, digits, underscores), got {spec.name!r}")
    if spec.seed < 0:
        raise ConfigError(f"seed: must be >= 0, got {spec.seed}")
    if spec.chunk_size < 1:
        raise ConfigError(f"chunk_size: must be >= 1, got {spec.chunk_size}")
    if spec.report.n_worst < 0:
        raise ConfigError(f"report.n_worst: must be >= 0, got {spec.report.n_worst}")
    # the base scenario, with the campaign's overrides and solver changes
    if base_raw is None:
        scen_raw, scen_source = _read_base(spec.scenario, base_dir)
        own_raw = dict(scen_raw)
        scen_raw["solver"] = _solver_table(scen_raw, spec.solver)
        try:
            base = scenario_from_dict(scen_raw, source=scen_source, overrides=spec.overrides)
        except ConfigError as exc:
            raise ConfigError(_base_error(spec, own_raw, scen_source, exc)) from None
    else:
        base = scenario_from_dict(base_raw, source=f"{spec.scenario} (as stored)")
    braw = base.raw
    coords = tuple(coordinate_names(base.robot.n_dof))
    # columns
    if len(spec.grid) > 2:
        raise ConfigError(f"grid: at most two axes (a sweep over one or two parameters), got {len(spec.grid)}")
    columns: list[Column] = []
    owner: dict[str, str] = {}
    for kind, items in (("grid", spec.grid), ("parameter", spec.parameter)):
        for i, item in enumerate(items):
            where = f"{kind}[{i}]"
            if isinstance(item, GridSpec):
                vals = grid_values(item.values, item.start, item.stop, item.num, where)
                cols = _columns_of(item, item.mode, where, braw, True, None, vals)
            else:
                dist = Distribution.make(item.distribution, {k: getattr(item, k) for k in
                                                             ("low", "high", "mean", "std", "mu", "sigma")}, where)
                if dist.is_seed and item.mode is not None:
                    raise ConfigError(f"{where}.mode: a seed is drawn as the integer itself; leave mode out "
                                      f"(got {item.mode!r})")
                if not dist.is_seed and item.mode is None:
                    raise ConfigError(f"{where}.mode: missing (required)")
                cols = _columns_of(item, "seed" if dist.is_seed else str(item.mode), where, braw, item.shared, dist,
                                   None)
            for col in cols:
                if col.name in _RESERVED or col.name.split(".")[0] in PER_COORDINATE:
                    raise ConfigError(f"{where}: the column name {col.name!r} is taken by the table's own columns "
                                      "(set name = \"...\")")
                if any(c.name == col.name for c in columns):
                    raise ConfigError(f"{where}: the column name {col.name!r} is used twice (set name = \"...\")")
                for t in col.targets:
                    for entry in _entries(t.path, t.nominal):
                        if entry in owner:
                            raise ConfigError(f"{where}.path: {entry} is already set by {owner[entry]}")
                        # a whole value and one of its entries (K3 and K3[1], K3 one number for every coordinate):
                        # the later write would silently replace the other's draw
                        other = next((e for e in owner if contains(e, entry) or contains(entry, e)), None)
                        if other is not None:
                            raise ConfigError(f"{where}.path: {entry} overlaps {other}, which {owner[other]} already "
                                              "sets (draw the whole value, or each entry apart)")
                        owner[entry] = where
            columns.extend(cols)
    # runs
    n_points = int(np.prod([len(c.grid) for c in columns if c.grid is not None])) if spec.grid else 1
    n_random = sum(1 for c in columns if not c.is_grid)
    n_runs = spec.runs
    if n_runs is None:
        if not spec.grid:
            raise ConfigError("runs: missing (required without a [[grid]])")
        n_runs = n_points
    if n_runs < 1:
        raise ConfigError(f"runs: must be >= 1, got {n_runs}")
    if spec.grid:
        if n_runs % n_points:
            raise ConfigError(f"runs: must be a multiple of the {n_points} grid points, got {n_runs}")
        if n_runs > n_points and n_random == 0:
            raise ConfigError(f"runs: {n_runs} runs on {n_points} grid points repeat identical runs; add a "
                              "[[parameter]] or set runs = the number of grid points")
    # this process holds the whole table (and its shards read back): a size that cannot fit is refused now
    row_bytes = 3 * 8 * (len(PER_COORDINATE) * len(coords) + len(columns) + 10)
    _memory.require(n_runs * row_bytes, f"runs: {n_runs:,} runs (the table of their results)",
                    "split the campaign into several of fewer runs (or a coarser grid)")
    # requirement and report
    req = parse_requirement(spec.requirement, coords)
    if spec.report.worst_by not in PER_COORDINATE and spec.report.worst_by != "status_time":
        raise ConfigError(f"report.worst_by: unknown metric {spec.report.worst_by!r} (one of "
                          f"{', '.join(JOINT_METRICS)})")
    traj = None
    if spec.trajectories is not None:
        traj = _trajectories(spec.trajectories)
        if "z" in traj[0] and base.controller.state_size(len(coords)) == 0:
            raise ConfigError(f"trajectories.variables: 'z' is the controller's internal state, and the base "
                              f"scenario's {base.controller_type} controller has none")
    data["runs"] = n_runs
    notes = ()
    if any(canonical(t.path).startswith("robot.") for c in columns for t in c.targets):
        note = preset_per_plant_note(base, "run")
        notes = (note,) if note else ()
    return CampaignSpec(name=spec.name, title=spec.title, description=spec.description, scenario=spec.scenario,
                        base=base, columns=tuple(columns), runs=n_runs, seed=spec.seed, chunk_size=spec.chunk_size,
                        sampling=spec.sampling, requirement=req, worst_by=spec.report.worst_by,
                        n_worst=spec.report.n_worst, raw=_plain(data), base_raw=_plain(braw), source=source,
                        coordinates=coords, trajectories=traj, notes=notes)


def _method_given(raw: Mapping[str, Any]) -> bool:
    solver = raw.get("solver")
    return isinstance(solver, Mapping) and solver.get("method") is not None


#: runs, spread over the campaign (grid corners included), whose scenarios refuse_chatter checks besides the base
CHATTER_PROBES = 8


#: the quantiles a random parameter's extremes are probed at (its bounds, for a bounded distribution)
_EXTREME_U = (1e-3, 1.0 - 1e-3)


def _extreme_rows(sp: CampaignSpec) -> Iterator[tuple[str, np.ndarray]]:
    """Draws at the ends of the ranges: every column at its low end, at its high end, and each column alone at
    either end with the others at their middle. A jump of the applied torque often appears at one end only (a
    plant dead zone drawn below the one MBFT inverts), which runs spread over the campaign can all miss."""
    cols = sp.columns
    if not cols:
        return
    lo, mid, hi = [], [], []
    for c in cols:
        if c.is_grid:
            g = np.asarray(c.grid, dtype=float)
            lo.append(float(g.min()))
            mid.append(float(g[len(g) // 2]))
            hi.append(float(g.max()))
        else:
            d = c.distribution
            a, b = (float(x) for x in d.ppf(np.array(_EXTREME_U)))
            lo.append(a)
            mid.append(float(d.ppf(np.array([0.5]))[0]))
            hi.append(b)
    yield "the draw with every parameter at its low end", np.array(lo)
    yield "the draw with every parameter at its high end", np.array(hi)
    for j, c in enumerate(cols):
        for end, vals in (("low", lo), ("high", hi)):
            row = np.array(mid)
            row[j] = vals[j]
            yield f"the draw with {c.name} at its {end} end ({vals[j]:g})", row


def _sample_variants(sp: CampaignSpec) -> Iterator[tuple[str, Scenario]]:
    """A few of the campaign's variants, and draws at the ends of its ranges (:func:`_extreme_rows`); an
    invalid one is skipped (a run like it becomes a row with its status)."""
    if sp.base.solver.method != "dopri5":
        return
    ids = np.unique(np.linspace(0, sp.runs - 1, min(sp.runs, CHATTER_PROBES)).astype(int))
    probes: list[tuple[str, int, np.ndarray]] = [(f"run {i}", int(i), row) for i, row in
                                                 zip(ids, sp.draws(ids), strict=True)]
    probes += [(what, 0, row) for what, row in _extreme_rows(sp)]
    for what, run_id, row in probes:
        try:
            yield what, sp.variant(run_id, row)
        except ConfigError:
            continue


def refuse_chatter(base: Scenario, method_given: bool, variants: Iterable[tuple[str, Scenario]] = ()) -> None:
    """ConfigError if dopri5 would chatter on the base scenario or on one of ``variants`` (sim/chatter.py): a
    campaign of such runs would crawl and end in "step size too small" or "too many steps" rows that blame the
    controller (the shipped SMC: "step size too small" at t = 1.1 s, after 1.2 million steps), so it is refused
    before it starts."""
    for where, sc in (("the base scenario", base), *variants):
        reason = chatter_reason(sc.controller, sc.actuator, sc.solver.method)
        if reason:
            said = "" if method_given else " (the default)"
            raise ConfigError(f"[solver] method = \"dopri5\"{said}, {where}: {reason} (the scenario's dt is "
                              f"{sc.solver.dt:g} s)")


#: the variables a campaign can store per run (each (records, coordinates), float32; ``z``, the controller's
#: internal state, (records, state size))
TRAJECTORY_VARIABLES = ("q", "dq", "qd", "e", "v", "tau", "z")


def _trajectories(t: TrajectorySpec) -> tuple[tuple[str, ...], int]:
    if t.stride < 1:
        raise ConfigError(f"trajectories.stride: must be >= 1 (keep every stride-th record), got {t.stride}")
    if not t.variables or len(set(t.variables)) != len(t.variables):
        raise ConfigError("trajectories.variables: must name at least one variable, each once")
    for v in t.variables:
        if v not in TRAJECTORY_VARIABLES:
            raise ConfigError(f"trajectories.variables: {v!r} is not one of {', '.join(TRAJECTORY_VARIABLES)}")
    return tuple(t.variables), int(t.stride)  # zarr itself is needed to run it (store.zarr_module), not to read it


def _plain(x: Any) -> Any:
    """A JSON-able deep copy (tuples as lists; finite floats only)."""
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        raise ConfigError(f"non-finite number {x} in the campaign")
    return x


def loads(text: str, *, source: str = "<string>", base_dir: str | Path | None = None,
          runs: int | None = None) -> CampaignSpec:
    """Parse and validate campaign TOML text (see :func:`from_dict`)."""
    return from_dict(parse_toml(text, source, "a campaign"), source=source, base_dir=base_dir, runs=runs)


def load(path: str | Path, *, runs: int | None = None) -> CampaignSpec:
    """Read and validate a campaign file; a relative ``scenario`` file is read from the campaign file's folder."""
    p = Path(path)
    return loads(read_text(p), source=p.name, base_dir=p.resolve().parent, runs=runs)


# -- shipped campaigns -----------------------------------------------------------------------------------------
def shipped_campaigns() -> list[str]:
    """Names of the campaigns shipped with the package."""
    return shipped_stems("spacerobot.campaigns")


def shipped_campaign_path(name: str) -> Path:
    """Path of a shipped campaign; an unknown name raises ConfigError listing the known ones."""
    return shipped_file("spacerobot.campaigns", name, "campaign")


def shipped_campaign_text(name: str) -> str:
    """The TOML text of a shipped campaign (with its comments), to copy and edit."""
    return shipped_campaign_path(name).read_text(encoding="utf-8")


def load_shipped(name: str, *, runs: int | None = None) -> CampaignSpec:
    """Load a shipped campaign by name."""
    return load(shipped_campaign_path(name), runs=runs)


def resolve(spec: str | Path | CampaignSpec, *, runs: int | None = None) -> CampaignSpec:
    """A spec object from a spec, a file path or a shipped campaign name (``runs`` replaces the run count)."""
    if isinstance(spec, CampaignSpec):
        if runs is None or runs == spec.runs:
            return spec
        return from_dict(spec.raw, source=spec.source, runs=runs, base_raw=spec.base_raw)
    p = Path(spec)
    if p.suffix == "" and not p.exists() and str(spec) in shipped_campaigns():
        return load_shipped(str(spec), runs=runs)
    if not p.exists():
        from ..scenarios.load import no_such_input

        raise no_such_input(str(spec), "campaign", shipped_campaigns(), "spacerobot campaign list", (
            ("scenario", "spacerobot run", shipped_names()),
            ("tuning spec", "spacerobot tune", shipped_stems("spacerobot.tuning"))))
    return load(p, runs=runs)
