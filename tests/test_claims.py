"""The claims' verdicts follow from the metrics: a set of metrics that satisfies every claim gives "reproduced"
everywhere, and changing one metric moves exactly the verdicts that depend on it."""

from __future__ import annotations

import dataclasses
import math

import pytest

from spacerobot.metrics import JointMetrics, RunMetrics
from spacerobot.paper import NNFT_ROLES, SETTINGS, roles, uses_nnft
from spacerobot.report.claims import (
    CLAIMS,
    NOT_EVALUABLE,
    NOT_REPRODUCED,
    PARTLY,
    REPRODUCED,
    Claim,
    ReportParameters,
    evaluate,
)

NAN = math.nan


def rm(run, controller, *, status="ok", **metrics) -> RunMetrics:
    """RunMetrics with the same values on the three joints unless a metric is given as a list."""
    base = dict(rmse=0.1, rmse_after_ts=1e-3, variance=0.01, max_abs_error_after_ts=2e-3, settling_time=1.5,
                in_funnel_after_ts=True, peak_command=50.0, peak_torque=45.0, peak_torque_initial=45.0, effort=1e3,
                total_variation=100.0)
    base.update(metrics)
    joints = {}
    for j, name in enumerate(("base", "joint1", "joint2")):
        joints[name] = JointMetrics(**{k: (v[j] if isinstance(v, list) else v) for k, v in base.items()})
    return RunMetrics(run=run, controller=controller, status=status, status_time=30.0 if status == "ok" else 12.0,
                      t_end=30.0 if status == "ok" else 12.0, t_final=30.0, Ts=15.0, joints=joints)


def good() -> dict[str, RunMetrics]:
    """Metrics under which every claim of the paper holds."""
    nn = dict(rmse=0.05, rmse_after_ts=5e-4, variance=0.005, settling_time=1.0, peak_torque=40.0,
              peak_torque_initial=40.0, total_variation=50.0, weight_norm_max=2.0, weight_growth=1.0,
              weight_period_change=0.05)
    return {
        "mbft": rm("mbft", "mbft", rmse=0.19, rmse_after_ts=1e-3, settling_time=1.4, peak_torque=800.0),
        "nnft": rm("nnft_case1", "nnft", **nn),
        "case1": rm("nnft_case1", "nnft", **nn),
        "case2": rm("nnft_case2", "nnft", **nn),
        "case3": rm("nnft_case3", "nnft", **nn),
        "pd": rm("pd", "pd", rmse=0.14, variance=0.02, peak_torque=900.0, peak_torque_initial=900.0,
                 settling_time=NAN, in_funnel_after_ts=False),
        "smc": rm("smc", "smc", rmse=0.15, variance=0.03, peak_torque=[500.0, 90.0, 60.0], total_variation=5000.0),
        "pnn": rm("pnn", "pnn", settling_time=5.0, peak_torque=300.0, peak_torque_initial=300.0),
    }


def verdicts(ms, params=None) -> dict[str, str]:
    return {r.claim.id: r.verdict.verdict for r in evaluate(ms, params)}


def test_the_claims_cover_the_paper_section_4_statements():
    ids = {c.id for c in CLAIMS}
    assert {"mbft_fixed_time", "nnft_better_than_mbft", "nnft_faster_than_mbft", "nn_weights_bounded",
            "nnft_three_initial_conditions", "nnft_rmse_variance_vs_pd_smc", "nnft_torque_vs_pd_smc",
            "pnn_exceeds_limit_at_start", "nnft_faster_than_pnn"} <= ids
    assert len(ids) == len(CLAIMS)


def test_metrics_that_satisfy_every_claim_give_reproduced_everywhere():
    v = verdicts(good())
    assert set(v.values()) == {REPRODUCED}, v


# (role, metric, new values, claim, expected verdict): one metric changed, the verdict moves
CHANGES = [
    ("mbft", "settling_time", [1.4, 20.0, 1.4], "mbft_fixed_time", PARTLY),
    ("mbft", "in_funnel_after_ts", [False] * 3, "mbft_fixed_time", PARTLY),
    ("mbft", "settling_time", [NAN] * 3, "mbft_fixed_time", PARTLY),
    ("nnft", "rmse", [0.5] * 3, "nnft_better_than_mbft", PARTLY),
    ("nnft", "rmse_after_ts", [0.5, 0.5, 1e-4], "nnft_better_than_mbft", PARTLY),
    ("mbft", "rmse_after_ts", [1e-5] * 3, "nnft_better_than_mbft", PARTLY),
    ("nnft", "settling_time", [2.0, 1.0, 1.0], "nnft_faster_than_mbft", PARTLY),
    ("nnft", "settling_time", [NAN] * 3, "nnft_faster_than_mbft", NOT_REPRODUCED),
    ("nnft", "weight_period_change", [0.5] * 3, "nn_weights_bounded", PARTLY),
    ("nnft", "weight_growth", [3.0] * 3, "nn_weights_bounded", PARTLY),
    ("case2", "in_funnel_after_ts", [True, False, True], "nnft_three_initial_conditions", PARTLY),
    ("case3", "rmse_after_ts", [0.05, 1e-3, 1e-3], "nnft_three_initial_conditions", PARTLY),
    ("case1", "settling_time", [16.0, 1.0, 1.0], "nnft_three_initial_conditions", PARTLY),
    ("mbft", "rmse_after_ts", [0.05, 1e-3, 1e-3], "mbft_fixed_time", PARTLY),
    ("nnft", "variance", [1.0] * 3, "nnft_rmse_variance_vs_pd_smc", PARTLY),
    ("nnft", "rmse", [1.0] * 3, "nnft_rmse_variance_vs_pd_smc", PARTLY),
    ("pd", "rmse", [0.01] * 3, "nnft_rmse_variance_vs_pd_smc", PARTLY),
    ("nnft", "peak_torque", [40.0, 40.0, 95.0], "nnft_torque_vs_pd_smc", PARTLY),
    ("nnft", "peak_torque", [4000.0] * 3, "nnft_torque_vs_pd_smc", NOT_REPRODUCED),
    ("pd", "peak_torque", [90.0, 50.0, 20.0], "pd_torque_too_large", NOT_REPRODUCED),
    ("smc", "total_variation", [10.0] * 3, "smc_torque_large_unstable", PARTLY),
    ("nnft", "total_variation", [50.0, 50.0, 1e5], "smc_torque_large_unstable", PARTLY),
    ("smc", "peak_torque", [90.0] * 3, "smc_torque_large_unstable", PARTLY),
    ("pnn", "peak_torque_initial", [50.0] * 3, "pnn_exceeds_limit_at_start", PARTLY),
    ("pnn", "settling_time", [0.5] * 3, "nnft_faster_than_pnn", NOT_REPRODUCED),
    ("pnn", "settling_time", [0.5, 5.0, 5.0], "nnft_faster_than_pnn", PARTLY),
]


@pytest.mark.parametrize(("role", "metric", "values", "claim", "expected"), CHANGES,
                         ids=[f"{c[3]}:{c[0]}.{c[1]}" for c in CHANGES])
def test_changing_one_metric_changes_the_verdict_it_feeds(role, metric, values, claim, expected):
    ms = good()
    before = verdicts(ms)
    ms[role] = ms[role].replace_metric(metric, values)
    after = verdicts(ms)
    assert before[claim] == REPRODUCED
    assert after[claim] == expected
    # claims that do not read this role's metric are unaffected
    for c in CLAIMS:
        if role not in c.roles:
            assert after[c.id] == before[c.id], c.id


def test_pnn_within_the_limit_throughout_is_not_reproduced():
    ms = good()
    ms["pnn"] = ms["pnn"].replace_metric("peak_torque", [50.0] * 3).replace_metric("peak_torque_initial", [50.0] * 3)
    assert verdicts(ms)["pnn_exceeds_limit_at_start"] == NOT_REPRODUCED


def test_a_stopped_nnft_run_cannot_support_a_claim_in_its_favour():
    ms = good()
    stopped = ms["nnft"].with_status("left the funnel", 16.2)
    ms["nnft"] = ms["case1"] = stopped
    results = {r.claim.id: r.verdict for r in evaluate(ms)}
    for cid in ("nnft_better_than_mbft", "nnft_faster_than_mbft", "nn_weights_bounded",
                "nnft_rmse_variance_vs_pd_smc", "nnft_torque_vs_pd_smc", "nnft_faster_than_pnn"):
        assert results[cid].verdict == NOT_REPRODUCED, cid
        assert "did not complete: left the funnel at t = 16.2 s" in results[cid].reason
    assert results["nnft_three_initial_conditions"].verdict == PARTLY  # cases 2 and 3 still complete
    assert results["mbft_fixed_time"].verdict == REPRODUCED  # negative control: MBFT claims untouched


def test_the_actuator_limit_is_a_parameter_that_moves_the_torque_verdicts():
    ms = good()
    assert verdicts(ms, ReportParameters(actuator_limit=100.0))["pd_torque_too_large"] == REPRODUCED
    high = verdicts(ms, ReportParameters(actuator_limit=1000.0))
    assert high["pd_torque_too_large"] == NOT_REPRODUCED
    assert high["pnn_exceeds_limit_at_start"] == NOT_REPRODUCED
    low = verdicts(ms, ReportParameters(actuator_limit=10.0))
    assert low["nnft_torque_vs_pd_smc"] == PARTLY  # NNFT's 40 N m now exceeds the limit


def test_a_missing_run_or_metric_makes_the_claim_not_evaluable():
    ms = good()
    del ms["pnn"]
    v = verdicts(ms)
    assert v["pnn_exceeds_limit_at_start"] == NOT_EVALUABLE and v["nnft_faster_than_pnn"] == NOT_EVALUABLE
    ms = good()
    ms["mbft"] = ms["mbft"].replace_metric("rmse_after_ts", [NAN] * 3)
    assert verdicts(ms)["mbft_fixed_time"] == NOT_EVALUABLE
    ms = good()
    ms["nnft"] = ms["nnft"].replace_metric("weight_norm_max", [NAN] * 3)
    assert verdicts(ms)["nn_weights_bounded"] == NOT_EVALUABLE


def test_every_verdict_carries_the_numbers_and_checks_behind_it():
    for r in evaluate(good()):
        d = r.to_dict()
        assert d["numbers"], r.claim.id
        assert d["checks"], r.claim.id
        assert d["rule"] == r.claim.rule
        if r.claim.id not in ("pd_torque_too_large", "pnn_exceeds_limit_at_start"):  # "on some coordinate"
            assert all(c["holds"] for c in d["checks"]), r.claim.id
        else:
            assert any(c["holds"] for c in d["checks"]), r.claim.id


# -- the claims and the catalogue ----------------------------------------------------------------------------------
def _catalogue_problems(claim: Claim) -> list[str]:
    """What is wrong with a claim against the catalogue (spacerobot.paper): unknown roles, or a uses_nnft flag
    that disagrees with its roles (the report then shows one verdict for two different runs, or two for one)."""
    problems = []
    for setting in SETTINGS:
        unknown = set(claim.roles) - set(roles(setting))
        if unknown:
            problems.append(f"{setting}: unknown roles {sorted(unknown)}")
    if claim.uses_nnft != uses_nnft(claim.roles):
        problems.append(f"uses_nnft={claim.uses_nnft} but roles {claim.roles}")
    return problems


def test_every_claim_names_roles_of_the_catalogue_and_says_whether_it_depends_on_the_nnft_setting():
    for c in CLAIMS:
        assert _catalogue_problems(c) == [], c.id
    # negative controls: the same check catches a wrong flag and an unknown role
    bad = dataclasses.replace(CLAIMS[1], uses_nnft=False)
    assert _catalogue_problems(bad) == [f"uses_nnft=False but roles {CLAIMS[1].roles}"]
    assert "unknown roles ['lqr']" in _catalogue_problems(dataclasses.replace(CLAIMS[0], roles=("lqr",)))[0]


def test_each_claim_reads_only_the_roles_it_declares():
    """Evaluated on its declared roles alone, every claim gives the verdict it gives on all runs; so ``roles``
    (which the report and the not-evaluable rule rely on) is the whole truth."""
    ms = good()
    ms["nnft"] = ms["nnft"].replace_metric("rmse", [0.5, 0.01, 0.01])  # some partly verdicts too
    full = {r.claim.id: r.verdict for r in evaluate(ms)}
    for c in CLAIMS:
        (alone,) = evaluate({r: ms[r] for r in c.roles}, claims=[c])
        assert alone.verdict == full[c.id], c.id
    # negative control: a claim that reads a role it does not declare fails under the same restriction
    sneaky = dataclasses.replace(CLAIMS[0], roles=("pd",), evaluate=lambda m, p: CLAIMS[0].evaluate(m, p))
    with pytest.raises(KeyError):
        evaluate({"pd": ms["pd"]}, claims=[sneaky])


def test_the_claims_are_evaluated_on_each_settings_runs():
    """The strong-gains verdicts come from the strong runs: giving the two settings different NNFT metrics moves
    exactly the claims that use NNFT."""
    by_name = {}
    base = good()
    for setting in SETTINGS:
        for role, name in roles(setting).items():
            rm_ = base[role]
            if setting == "strong" and role in NNFT_ROLES:
                rm_ = rm_.replace_metric("settling_time", [99.0] * 3)  # never in time: faster-than claims fail
            by_name[name] = rm_
    res = {s: {r.claim.id: r.verdict.verdict for r in evaluate({k: by_name[n] for k, n in roles(s).items()},
                                                                setting=s)} for s in SETTINGS}
    moved = {cid for cid in res["paper"] if res["paper"][cid] != res["strong"][cid]}
    assert moved == {"nnft_faster_than_mbft", "nnft_faster_than_pnn", "nnft_three_initial_conditions"}
    assert all(uses_nnft(next(c for c in CLAIMS if c.id == cid).roles) for cid in moved)
