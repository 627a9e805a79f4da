"""The paper's section-4 claims, each with a verdict computed from the metrics by a rule written here.

A claim is evaluated on a mapping *role -> RunMetrics* (roles: ``mbft``, ``nnft`` (= NNFT at the first initial
condition), ``case1``..``case3`` (NNFT at the three initial conditions), ``pd``, ``smc``, ``pnn``). The verdict is
one of :data:`VERDICTS`; nothing is typed in: change a metric and the verdict follows.

General rules (each claim's own rule is in its ``rule`` text, shown in the report):

* a claim is a set of per-joint comparisons; all hold -> "reproduced", some -> "partly", none -> "not
  reproduced";
* a controller that the claim credits with good behaviour must have *completed* its run: a run that stopped
  ("left the funnel", "diverged") cannot "track better", and the claim is "not reproduced" for that reason;
* a settling time of NaN (never settled) counts as infinitely late;
* "not evaluable" only when a metric the rule needs is missing (e.g. no sample after Ts in a shortened run).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..metrics import RunMetrics

REPRODUCED = "reproduced"
PARTLY = "partly"
NOT_REPRODUCED = "not reproduced"
NOT_EVALUABLE = "not evaluable"
VERDICTS = (REPRODUCED, PARTLY, NOT_REPRODUCED, NOT_EVALUABLE)


@dataclass(frozen=True)
class ReportParameters:
    """Thresholds the verdict rules use: the paper gives none of them, so each is a stated choice.

    Attributes:
        actuator_limit: torque an actuator is taken to deliver on every coordinate [N m]. The paper says PD's
            and PNN's torques "cannot be output" / "exceed the limit of the actuator" without a number; 100 N m
            is about twice what steady tracking of q_d = sin t needs on the base (the report computes it).
        initial_window: the "initial stage" of Example 4 [s].
        period: the reference's period [s] (2 pi for q_d = sin t): converged weights repeat with it.
        weight_growth_max: weights are "bounded" if max |W_i| over the last third of the run is at most this
            times the max over the middle third.
        weight_change_max: weights have "converged" (to the periodic steady state of the periodic reference)
            if |W_i| changes by at most this fraction of its size from one period to the next at the end.
        small_error: an RMSE after Ts at most this counts as "tracks well / a small error" [rad]; the default is
            a quarter of the paper funnel's narrowest bound (min over t of Y_l, Y_u = 0.075 rad).
    """

    actuator_limit: float = 100.0
    initial_window: float = 2.0
    period: float = 2 * math.pi
    weight_growth_max: float = 1.1
    weight_change_max: float = 0.1
    small_error: float = 0.25 * 0.075

    def to_dict(self) -> dict[str, float]:
        return {"actuator_limit": self.actuator_limit, "initial_window": self.initial_window,
                "period": self.period, "weight_growth_max": self.weight_growth_max,
                "weight_change_max": self.weight_change_max, "small_error": self.small_error}


@dataclass(frozen=True)
class Verdict:
    """A verdict, the comparisons behind it and a one-sentence reason."""

    verdict: str
    reason: str
    checks: tuple[tuple[str, bool], ...] = ()
    numbers: tuple[tuple[str, str], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"verdict": self.verdict, "reason": self.reason,
                "checks": [{"check": c, "holds": bool(h)} for c, h in self.checks],
                "numbers": [{"quantity": k, "value": v} for k, v in self.numbers]}


@dataclass(frozen=True)
class Claim:
    """One claim of the paper's section 4."""

    id: str
    text: str
    where: str
    rule: str
    roles: tuple[str, ...]
    evaluate: Callable[[Mapping[str, RunMetrics], ReportParameters], Verdict] = field(repr=False)
    uses_nnft: bool = True


@dataclass(frozen=True)
class ClaimResult:
    claim: Claim
    setting: str
    verdict: Verdict

    def to_dict(self) -> dict[str, Any]:
        c = self.claim
        return {"id": c.id, "claim": c.text, "where": c.where, "rule": c.rule, "setting": self.setting,
                **self.verdict.to_dict()}


# -- helpers -----------------------------------------------------------------------------------------------------
def _fmt(x: float, unit: str = "") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    s = f"{x:.3g}"
    return f"{s} {unit}".strip()


def _vec(rm: RunMetrics, metric: str, unit: str = "") -> str:
    vals = rm.values(metric)
    if metric == "in_funnel_after_ts":
        return "(" + ", ".join("n/a" if math.isnan(v) else "yes" if v else "no" for v in vals) + ")"
    if metric == "settling_time":
        return "(" + ", ".join("never" if math.isnan(v) else _fmt(v) for v in vals) + f") {unit}".rstrip()
    return "(" + ", ".join(_fmt(float(v)) for v in vals) + f") {unit}".rstrip()


def _late(x: float) -> float:
    """Settling time with 'never' as +inf."""
    return math.inf if math.isnan(x) else x


def _from_checks(checks: Sequence[tuple[str, bool]], numbers: Sequence[tuple[str, str]], what: str) -> Verdict:
    checks = [(c, bool(h)) for c, h in checks]
    n_ok = sum(1 for _, h in checks if h)
    n = len(checks)
    if n == 0:
        return Verdict(NOT_EVALUABLE, "no comparison could be made", tuple(checks), tuple(numbers))
    if n_ok == n:
        v, reason = REPRODUCED, f"all {n} comparisons hold ({what})"
    elif n_ok:
        v, reason = PARTLY, f"{n_ok} of {n} comparisons hold ({what})"
    else:
        v, reason = NOT_REPRODUCED, f"none of the {n} comparisons holds ({what})"
    return Verdict(v, reason, tuple(checks), tuple(numbers))


def _stopped(rm: RunMetrics, label: str, numbers: Sequence[tuple[str, str]]) -> Verdict | None:
    if rm.completed:
        return None
    return Verdict(NOT_REPRODUCED, f"the {label} run did not complete: {rm.status} at t = {rm.status_time:.4g} s",
                   ((f"{label} run completed", False),), tuple(numbers))


def _missing(rm: RunMetrics, metric: str) -> bool:
    return bool(np.isnan(rm.values(metric)).all())


def _joint_names(rm: RunMetrics) -> list[str]:
    return rm.names


# -- the claims ----------------------------------------------------------------------------------------------------
def _mbft_fixed_time(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    mb = ms["mbft"]
    numbers = [("MBFT settling time per joint", _vec(mb, "settling_time", "s")), ("Ts", _fmt(mb.Ts, "s")),
               ("MBFT max |e| after Ts", _vec(mb, "max_abs_error_after_ts", "rad")),
               ("MBFT RMSE after Ts", _vec(mb, "rmse_after_ts", "rad")),
               ("MBFT in funnel after Ts", _vec(mb, "in_funnel_after_ts"))]
    stop = _stopped(mb, "MBFT", numbers)
    if stop:
        return stop
    if _missing(mb, "rmse_after_ts"):
        return Verdict(NOT_EVALUABLE, "the run has no sample after Ts", (), tuple(numbers))
    numbers.append(("small error (report parameter)", _fmt(p.small_error, "rad")))
    checks = []
    for j, name in enumerate(_joint_names(mb)):
        st = mb.values("settling_time")[j]
        checks.append((f"{name}: settles by Ts", _late(st) <= mb.Ts))
        checks.append((f"{name}: stays in the funnel after Ts", bool(mb.values("in_funnel_after_ts")[j] == 1)))
        checks.append((f"{name}: RMSE after Ts <= small error", mb.values("rmse_after_ts")[j] <= p.small_error))
    return _from_checks(checks, numbers, "settling by Ts, staying inside the funnel, small error after Ts")


def _nnft_better_than_mbft(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    nn, mb = ms["nnft"], ms["mbft"]
    numbers = [("NNFT RMSE", _vec(nn, "rmse", "rad")), ("MBFT RMSE", _vec(mb, "rmse", "rad")),
               ("NNFT RMSE after Ts", _vec(nn, "rmse_after_ts", "rad")),
               ("MBFT RMSE after Ts", _vec(mb, "rmse_after_ts", "rad"))]
    stop = _stopped(nn, "NNFT", numbers)
    if stop:
        return stop
    checks = []
    for j, name in enumerate(_joint_names(nn)):
        checks.append((f"{name}: NNFT RMSE < MBFT RMSE", nn.values("rmse")[j] < mb.values("rmse")[j]))
        a, b = nn.values("rmse_after_ts")[j], mb.values("rmse_after_ts")[j]
        if not (math.isnan(a) or math.isnan(b)):
            checks.append((f"{name}: NNFT RMSE after Ts < MBFT's", a < b))
    return _from_checks(checks, numbers, "RMSE over the run and after Ts, per joint")


def _faster(ms: Mapping[str, RunMetrics], fast: str, slow: str, fl: str, sl: str) -> Verdict:
    a, b = ms[fast], ms[slow]
    numbers = [(f"{fl} settling time", _vec(a, "settling_time", "s")),
               (f"{sl} settling time", _vec(b, "settling_time", "s"))]
    stop = _stopped(a, fl, numbers)
    if stop:
        return stop
    checks = []
    for j, name in enumerate(_joint_names(a)):
        ta, tb = _late(a.values("settling_time")[j]), _late(b.values("settling_time")[j])
        checks.append((f"{name}: {fl} settles before {sl}", ta < tb))
    return _from_checks(checks, numbers, "settling time into the funnel, per joint")


def _nnft_faster_than_mbft(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    return _faster(ms, "nnft", "mbft", "NNFT", "MBFT")


def _nnft_faster_than_pnn(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    return _faster(ms, "nnft", "pnn", "NNFT", "PNN")


def _weights_bounded(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    nn = ms["nnft"]
    numbers = [("max |W_i| over the run", _vec(nn, "weight_norm_max")),
               ("growth: max |W_i| last third / middle third", _vec(nn, "weight_growth")),
               ("change of |W_i| over the last reference period", _vec(nn, "weight_period_change")),
               ("thresholds", f"growth <= {p.weight_growth_max:g}, change <= {p.weight_change_max:g}")]
    stop = _stopped(nn, "NNFT", numbers)
    if stop:
        return stop
    if _missing(nn, "weight_norm_max"):
        return Verdict(NOT_EVALUABLE, "the run has no network weights", (), tuple(numbers))
    checks = []
    for j, name in enumerate(_joint_names(nn)):
        g = nn.values("weight_growth")[j]
        s = nn.values("weight_period_change")[j]
        wmax = nn.values("weight_norm_max")[j]
        checks.append((f"{name}: |W| bounded (finite, not growing)", bool(math.isfinite(wmax) and g <=
                                                                            p.weight_growth_max)))
        checks.append((f"{name}: |W| converged (repeats with the reference period)",
                       bool(s <= p.weight_change_max)))
    return _from_checks(checks, numbers, "boundedness and convergence of each weight column")


def _three_initial_conditions(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    numbers = []
    checks = []
    for role in ("case1", "case2", "case3"):
        rm = ms[role]
        numbers.append((f"{role}: status", rm.status if rm.completed else f"{rm.status} at t = {rm.status_time:.4g} s"))
        numbers.append((f"{role}: max |e| after Ts", _vec(rm, "max_abs_error_after_ts", "rad")))
        numbers.append((f"{role}: RMSE after Ts", _vec(rm, "rmse_after_ts", "rad")))
        numbers.append((f"{role}: settling time", _vec(rm, "settling_time", "s")))
        inside = rm.values("in_funnel_after_ts")
        settle = np.array([_late(x) for x in rm.values("settling_time")])
        checks.append((f"{role}: run completed and every joint in the funnel after Ts",
                       bool(rm.completed and np.all(inside == 1))))
        checks.append((f"{role}: every joint settles by Ts", bool(rm.completed and np.all(settle <= rm.Ts))))
        checks.append((f"{role}: small error (RMSE after Ts <= {p.small_error:.3g} rad) on every joint",
                       bool(rm.completed and np.all(rm.values("rmse_after_ts") <= p.small_error))))
    numbers.append(("small error (report parameter)", _fmt(p.small_error, "rad")))
    return _from_checks(checks, numbers, "funnel, settling by Ts and small error, per initial condition")


def _better_than_pd_smc(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    nn, pd, smc = ms["nnft"], ms["pd"], ms["smc"]
    numbers = []
    for lab, rm in (("NNFT", nn), ("PD", pd), ("SMC", smc)):
        numbers.append((f"{lab} RMSE", _vec(rm, "rmse", "rad")))
        numbers.append((f"{lab} variance", _vec(rm, "variance", "rad²")))
    stop = _stopped(nn, "NNFT", numbers)
    if stop:
        return stop
    checks = []
    for metric in ("rmse", "variance"):
        for lab, rm in (("PD", pd), ("SMC", smc)):
            for j, name in enumerate(_joint_names(nn)):
                checks.append((f"{name}: NNFT {metric} < {lab}'s", nn.values(metric)[j] < rm.values(metric)[j]))
    return _from_checks(checks, numbers, "RMSE and variance per joint against PD and SMC")


def _torque_smaller(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    nn, pd, smc = ms["nnft"], ms["pd"], ms["smc"]
    numbers = [(f"{lab} peak |tau|", _vec(rm, "peak_torque", "N·m")) for lab, rm in
               (("NNFT", nn), ("PD", pd), ("SMC", smc))]
    numbers.append(("actuator limit (report parameter)", _fmt(p.actuator_limit, "N·m")))
    stop = _stopped(nn, "NNFT", numbers)
    if stop:
        return stop
    checks = []
    for j, name in enumerate(_joint_names(nn)):
        a = nn.values("peak_torque")[j]
        checks.append((f"{name}: NNFT peak torque < PD's", a < pd.values("peak_torque")[j]))
        checks.append((f"{name}: NNFT peak torque < SMC's", a < smc.values("peak_torque")[j]))
        checks.append((f"{name}: NNFT peak torque <= actuator limit", a <= p.actuator_limit))
    return _from_checks(checks, numbers, "peak torque against PD, SMC and the actuator limit")


def _exceeds(rm: RunMetrics, label: str, p: ReportParameters, metric: str = "peak_torque") -> Verdict:
    numbers = [(f"{label} peak |tau|", _vec(rm, "peak_torque", "N·m")),
               (f"{label} peak |tau| for t <= {p.initial_window:g} s", _vec(rm, "peak_torque_initial", "N·m")),
               ("actuator limit (report parameter)", _fmt(p.actuator_limit, "N·m"))]
    vals = rm.values(metric)
    checks = tuple((f"{name}: {label} torque exceeds the limit", bool(v > p.actuator_limit))
                   for name, v in zip(_joint_names(rm), vals, strict=True))
    if any(h for _, h in checks):
        return Verdict(REPRODUCED, f"{label} exceeds {p.actuator_limit:g} N·m on at least one coordinate", checks,
                       tuple(numbers))
    return Verdict(NOT_REPRODUCED, f"{label} stays within {p.actuator_limit:g} N·m on every coordinate", checks,
                   tuple(numbers))


def _pd_torque_large(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    return _exceeds(ms["pd"], "PD", p)


def _smc_torque_large_unstable(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    smc, nn = ms["smc"], ms["nnft"]
    numbers = [("SMC peak |tau|", _vec(smc, "peak_torque", "N·m")),
               ("actuator limit (report parameter)", _fmt(p.actuator_limit, "N·m")),
               ("SMC total variation of v", _vec(smc, "total_variation", "N·m")),
               ("NNFT total variation of v", _vec(nn, "total_variation", "N·m"))]
    names = _joint_names(smc)
    checks = [(f"{names[0]}: SMC peak torque exceeds the limit", bool(smc.values("peak_torque")[0] > p.actuator_limit))]
    for j, name in enumerate(names):
        checks.append((f"{name}: SMC command chatters more than NNFT's (total variation)",
                       bool(smc.values("total_variation")[j] > nn.values("total_variation")[j])))
    return _from_checks(checks, numbers, "base torque against the limit, chattering against NNFT per joint")


def _pnn_exceeds_at_start(ms: Mapping[str, RunMetrics], p: ReportParameters) -> Verdict:
    pnn = ms["pnn"]
    v = _exceeds(pnn, "PNN", p, metric="peak_torque_initial")
    if v.verdict == REPRODUCED:
        return Verdict(REPRODUCED, f"PNN exceeds {p.actuator_limit:g} N·m within the first {p.initial_window:g} s",
                       v.checks, v.numbers)
    later = _exceeds(pnn, "PNN", p)
    if later.verdict == REPRODUCED:
        return Verdict(PARTLY, f"PNN exceeds the limit, but only after the first {p.initial_window:g} s",
                       later.checks, later.numbers)
    return v


CLAIMS: tuple[Claim, ...] = (
    Claim("mbft_fixed_time", "MBFT converges within the fixed time Ts and tracks well",
          "Example 1, Figs. 5-6", "per joint: settling time <= Ts, the error stays inside the funnel after Ts, and its "
          "RMSE after Ts is small (<= the small-error threshold)",
          ("mbft",), _mbft_fixed_time, uses_nnft=False),
    Claim("nnft_better_than_mbft", "NNFT tracks better than MBFT (smaller error)", "Example 1, Figs. 8-9",
          "per joint: NNFT's RMSE < MBFT's, over the run and after Ts; the NNFT run must complete",
          ("nnft", "mbft"), _nnft_better_than_mbft),
    Claim("nnft_faster_than_mbft", "NNFT converges faster than MBFT", "Example 1, Figs. 8-9",
          "per joint: NNFT's settling time into the funnel < MBFT's (never settling counts as infinitely late)",
          ("nnft", "mbft"), _nnft_faster_than_mbft),
    Claim("nn_weights_bounded", "The NN weights converge over time and stay within a bound", "Example 1, Fig. 10",
          "per weight column: bounded (max over the last third <= growth limit x max over the middle third) and "
          "converged (|W_i| repeats with the reference period: relative change over the last period <= limit)",
          ("nnft",), _weights_bounded),
    Claim("nnft_three_initial_conditions", "NNFT tracks quickly with a small error from all three initial "
          "conditions", "Example 2, Figs. 11-12",
          "per initial condition: the run completes, every joint stays inside the funnel after Ts, settles by Ts "
          "and has a small RMSE after Ts (<= the small-error threshold)",
          ("case1", "case2", "case3"), _three_initial_conditions),
    Claim("nnft_rmse_variance_vs_pd_smc", "NNFT has a smaller RMSE and variance than PD and SMC",
          "Example 3, Figs. 18-19", "per joint: NNFT's RMSE and error variance (over the run) < PD's and SMC's",
          ("nnft", "pd", "smc"), _better_than_pd_smc),
    Claim("nnft_torque_vs_pd_smc", "NNFT's torque is smaller than PD's and SMC's and stays within a reasonable "
          "range", "Example 3, Figs. 15-17",
          "per joint: NNFT's peak |tau| < PD's and < SMC's, and <= the actuator limit", ("nnft", "pd", "smc"),
          _torque_smaller),
    Claim("pd_torque_too_large", "PD's torque is excessively large (cannot be output in practice)",
          "Example 3, Fig. 15", "PD's peak |tau| exceeds the actuator limit on at least one coordinate", ("pd",),
          _pd_torque_large, uses_nnft=False),
    Claim("smc_torque_large_unstable", "SMC's base torque is excessively large and unstable",
          "Example 3, Fig. 16", "base: SMC's peak |tau| > actuator limit; per joint: SMC's total variation of the "
          "command v (chattering) > NNFT's",
          ("smc", "nnft"), _smc_torque_large_unstable),
    Claim("pnn_exceeds_limit_at_start", "PNN exceeds the actuator limit in the initial stage", "Example 4, Fig. 22",
          "PNN's peak |tau| over the initial window exceeds the actuator limit on some coordinate (partly: only "
          "later)", ("pnn",), _pnn_exceeds_at_start, uses_nnft=False),
    Claim("nnft_faster_than_pnn", "NNFT converges and settles faster than PNN", "Example 4, Fig. 21",
          "per joint: NNFT's settling time into the funnel < PNN's", ("nnft", "pnn"), _nnft_faster_than_pnn),
)


def evaluate(metrics_by_role: Mapping[str, RunMetrics], params: ReportParameters | None = None,
             setting: str = "paper", claims: Sequence[Claim] = CLAIMS) -> list[ClaimResult]:
    """Evaluate every claim on the given runs (missing roles make that claim "not evaluable")."""
    p = ReportParameters() if params is None else params
    out = []
    for c in claims:
        missing = [r for r in c.roles if r not in metrics_by_role]
        if missing:
            v = Verdict(NOT_EVALUABLE, f"no run for {', '.join(missing)}")
        else:
            v = c.evaluate(metrics_by_role, p)
        out.append(ClaimResult(c, setting, v))
    return out
