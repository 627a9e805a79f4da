"""spacerobot tune: the tuner on problems with a known answer (built on the real simulator), constraint
handling, resuming, bad specs and the tuned scenario.

The analytic problem: one link on a base a million times heavier, PD without dead zone, regulation from
e0 = 0.2 rad to q_d = 0. The link is then J e'' + kd e' + kp e = 0 with J = I + m c^2 (about the joint), and
the integral of e^2 (the cost: RMSE^2 x T) is e0^2 (1 + 4 zeta^2) / (4 zeta wn): smallest at zeta = 1/2, i.e.
kd* = sqrt(kp J) (not the critically damped 2 sqrt(kp J), which is the negative control).
"""

from __future__ import annotations

import math
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spacerobot.errors import ConfigError
from spacerobot.scenarios import load as load_scenario
from spacerobot.tuning import load, loads, tune
from spacerobot.tuning.outputs import pareto_mask

KP, I_LINK, M_LINK, C_LINK, E0 = 10.0, 0.5, 4.0, 0.5, 0.2
J = I_LINK + M_LINK * C_LINK**2
KD_STAR = math.sqrt(KP * J)  # ISE optimum, zeta = 1/2
KD_CRIT = 2.0 * math.sqrt(KP * J)  # critical damping, zeta = 1

LINK = f"""
schema_version = 1
name = "link"
title = "one link on a very heavy base, PD, no dead zone"
[robot]
masses = [1.0e6, {M_LINK}]
inertias = [1.0e6, {I_LINK}]
lengths = [1.0, 1.0]
com_offsets = [0.5, {C_LINK}]
[actuator.dead_zone]
b_right = 0.0
b_left = 0.0
h_right = 1.0
h_left = 1.0
[controller]
type = "pd"
kp = [1.0e6, {KP}]
kd = [2.0e6, 1.0]
[reference]
type = "sum_of_sines"
amplitude = [[0.0]]
frequency = [[1.0]]
phase = [[0.0]]
offset = 0.0
[initial_state]
q0 = [0.0, {E0}]
dq0 = 0.0
[solver]
method = "dopri5"
t_final = 8.0
dt = 0.001
rtol = 1e-9
atol = 1e-11
record_dt = 0.002
"""

SPEC = """
schema_version = 1
name = "pd_link"
title = "PD link"
scenario = "link.toml"
budget = {budget}
seed = 3
[solver]
t_final = 8.0
rtol = 1e-9
atol = 1e-11
record_dt = 0.002
{gains}
[cost]
weights = {{ rmse = 1.0 }}
[optimiser]
method = "{method}"
{constraints}
"""

KD_GAIN = """
[[gain]]
path = "controller.kd[1]"
name = "kd"
low = 0.1
high = 100.0
initial = 30.0
"""
KP_GAIN = """
[[gain]]
path = "controller.kp[1]"
name = "kp"
low = 1.0
high = 100.0
"""


def _spec(tmp: Path, *, budget: int = 40, method: str = "cma", gains: str = KD_GAIN, constraints: str = "",
          name: str = "spec.toml") -> Path:
    (tmp / "link.toml").write_text(LINK, encoding="utf-8")
    p = tmp / name
    p.write_text(SPEC.format(budget=budget, method=method, gains=gains, constraints=constraints), encoding="utf-8")
    return p


@pytest.fixture()
def executor():
    with ThreadPoolExecutor(1) as ex:  # in this process: no worker start-up in the tests
        yield ex


def _cost_at(tmp: Path, kd: float) -> float:
    sc = load_scenario(tmp / "link.toml").override({"controller.kd": [2.0e6, kd]})
    res = sc.simulate()
    e = res.q[:, 1]
    return float(np.sqrt(np.mean(e**2)))


def test_finds_the_analytic_optimum(tmp_path: Path, executor) -> None:
    res = tune(_spec(tmp_path), tmp_path / "out", executor=executor, report=False)
    kd = res.best_gains["kd"]
    assert res.feasible and res.n_feasible == len(res.evals)
    assert abs(kd / KD_STAR - 1) < 0.03, (kd, KD_STAR)
    # negative control: the critically damped kd is far outside the tolerance, and worse on the simulator
    assert abs(KD_CRIT / KD_STAR - 1) > 0.5
    assert _cost_at(tmp_path, KD_CRIT) > 1.05 * float(res.best["cost"])
    # the optimum is where the theory puts it (the simulator, not the tuner): lower than on either side
    c = {f: _cost_at(tmp_path, f * KD_STAR) for f in (0.8, 1.0, 1.25)}
    assert c[1.0] < c[0.8] and c[1.0] < c[1.25]
    # the outputs exist; the tuned scenario holds the best gain
    for f in ("tuned.toml", "top.csv", "convergence.png", "tradeoff.png", "manifest.json"):
        assert (tmp_path / "out" / f).is_file(), f
    tuned = load_scenario(tmp_path / "out" / "tuned.toml")
    assert tuned.raw["controller"]["kd"][1] == pytest.approx(kd, rel=1e-5)


def test_constraint_never_returns_an_infeasible_best(tmp_path: Path, executor) -> None:
    limit = 1.0  # N m; the peak is kp e0 at t = 0, so feasible means kp <= 5, while the cost wants kp at 100
    cons = f"[constraints]\npeak_torque = {limit}\n"
    res = tune(_spec(tmp_path, budget=120, gains=KP_GAIN + KD_GAIN, constraints=cons), tmp_path / "out",
               executor=executor, report=False)
    ev = res.evals
    assert res.feasible and bool(res.best["feasible"]) and float(res.best["worst_peak_torque"]) <= limit
    # the constraint was active: infeasible candidates with a lower cost were evaluated, and not chosen
    infeasible = ev[~ev["feasible"]]
    assert len(infeasible) > 0 and (infeasible["cost"] < float(res.best["cost"])).any()
    assert res.best_gains["kp"] == pytest.approx(limit / E0, rel=0.1)
    # the flags agree with the stored runs: feasible iff every coordinate's peak is within the limit
    runs = pd.read_parquet(tmp_path / "out" / "runs")
    peak = runs[["peak_torque.base", "peak_torque.joint1"]].max(axis=1).to_numpy()
    np.testing.assert_array_equal(ev["feasible"].to_numpy(), peak <= limit)
    # the written scenario meets the limit when simulated again
    r = load_scenario(tmp_path / "out" / "tuned.toml").simulate()
    assert np.abs(r.tau).max() <= limit * (1 + 1e-9)


def test_no_feasible_candidate_is_said_so(tmp_path: Path, executor) -> None:
    cons = "[constraints]\npeak_torque = 0.01\n"  # below kp e0 for every kp in the bounds
    res = tune(_spec(tmp_path, budget=12, gains=KP_GAIN + KD_GAIN, constraints=cons), tmp_path / "out",
               executor=executor, report=False)
    assert not res.feasible and res.n_feasible == 0 and not bool(res.best["feasible"])
    assert res.scenario is not None and res.scenario.name == "least_violating.toml"
    assert not (tmp_path / "out" / "tuned.toml").exists()
    text = res.scenario.read_text(encoding="utf-8")
    assert "NOT feasible" in text and "LEAST VIOLATING" in text
    assert float(res.best["violation"]) == pytest.approx(float(res.evals["violation"].min()))


@pytest.mark.parametrize("method", ["cma", "de"])
def test_resume_gives_the_uninterrupted_history(tmp_path: Path, executor, method: str) -> None:
    budget = 24
    spec = _spec(tmp_path, budget=budget, method=method, gains=KP_GAIN + KD_GAIN)
    full = tune(spec, tmp_path / "a", executor=executor, report=False)
    calls = []

    def stop_after_two(done: int, total: int, info: dict) -> None:
        calls.append(done)
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tune(spec, tmp_path / "b", executor=executor, report=False, progress=stop_after_two)
    resumed = tune(spec, tmp_path / "b", executor=executor, report=False)
    assert resumed.batches_replayed == 2 and resumed.batches_run > 0
    cols = ["eval", "batch", "restart", "generation", "u.kp", "u.kd", "f", "cost", "feasible"]
    pd.testing.assert_frame_equal(full.evals[cols], resumed.evals[cols])
    # a larger budget continues the same history
    more = tune(spec, tmp_path / "a", executor=executor, report=False, budget=2 * budget)
    pd.testing.assert_frame_equal(more.evals[cols].head(len(full.evals)), full.evals[cols])
    assert len(more.evals) >= 2 * budget
    # negative control: another seed gives another history (the comparison can fail)
    other = tmp_path / "other.toml"
    other.write_text(spec.read_text().replace("seed = 3", "seed = 4"))
    diff = tune(other, tmp_path / "c", executor=executor, report=False)
    assert not np.array_equal(diff.evals["u.kp"].to_numpy()[:8], full.evals["u.kp"].to_numpy()[:8])


@pytest.mark.parametrize("damage", ["truncate-evals", "truncate-runs"])
def test_a_damaged_shard_is_one_line_naming_it_and_a_lost_runs_shard_is_run_again(tmp_path: Path, executor,
                                                                                  damage: str) -> None:
    """A truncated evals shard was "internal error (ArrowInvalid)", exit 3; a truncated or deleted runs shard was
    not noticed at all, and the folder read as complete (found by a user probe). Now: one line naming the shard,
    as a campaign says it; a deleted runs shard makes its batch run again, and the result is the undamaged one
    (the negative control)."""
    import shutil

    spec = _spec(tmp_path, budget=12)
    full = tune(spec, tmp_path / "a", executor=executor, report=False)
    kind = damage.removeprefix("truncate-")
    shutil.copytree(tmp_path / "a", tmp_path / "d")
    shard = tmp_path / "d" / kind / "batch-00001.parquet"
    shard.write_bytes(shard.read_bytes()[:200])
    with pytest.raises(ConfigError, match=rf"{kind}/batch-00001\.parquet: damaged shard, not readable as Parquet "
                                          r"\(.*\); delete it and run the same command again: the resume runs batch 1 "
                                          r"and the later ones \(the search goes on from it\) again") as info:
        tune(spec, tmp_path / "d", executor=executor, report=False)
    assert "\n" not in str(info.value)
    shard.unlink()  # as the message says
    again = tune(spec, tmp_path / "d", executor=executor, report=False)
    assert again.batches_run >= 1
    pd.testing.assert_frame_equal(again.evals, full.evals)
    from spacerobot.tuning import store as tstore

    pd.testing.assert_frame_equal(tstore.read_runs(tmp_path / "d"), tstore.read_runs(tmp_path / "a"))


def test_a_folder_with_another_spec_is_refused(tmp_path: Path, executor) -> None:
    tune(_spec(tmp_path, budget=4), tmp_path / "out", executor=executor, report=False)
    other = _spec(tmp_path, budget=4, name="other.toml", gains=KD_GAIN.replace("high = 100.0", "high = 50.0"))
    with pytest.raises(ConfigError, match="different spec"):
        tune(other, tmp_path / "out", executor=executor, report=False)


BAD = [
    ("controller.kd[1]", "controller.kx[1]", "gain[0].path: controller.kx[1]: no key 'kx'"),
    ("high = 100.0\ninitial", "high = 0.01\ninitial", "gain[0].low: must be < high"),
    ("budget = 40", "budget = 0", "budget: must be >= 1"),
    ("rmse = 1.0", "rmsx = 1.0", "cost.weights: unknown metric 'rmsx'"),
    ("[optimiser]", "[optimiser]\nspeed = 2", "optimiser.speed: unknown key"),
    ("low = 0.1", "low = -1.0", "gain[0].low: a log-scale gain needs low > 0"),
    ('method = "cma"', 'method = "pso"', "optimiser.method"),
    # a quantile without plants = "quantile" used to be ignored without a word (the same search ran)
    ("rmse = 1.0 }", 'rmse = 1.0 }\nplants = "max"\nquantile = 0.5',
     'cost.quantile: only used by plants = "quantile" (here plants = "max")'),
    ("rmse = 1.0 }", "rmse = 1.0 }\nquantile = 0.5", 'cost.quantile: only used by plants = "quantile"'),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD)
def test_bad_specs_are_one_line_errors_with_exit_2(tmp_path: Path, capsys, old: str, new: str, message: str) -> None:
    from spacerobot.cli import main

    p = _spec(tmp_path)
    text = p.read_text()
    assert old in text
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(SystemExit) as exc:
        main(["tune", str(p), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_spec_values_are_checked_in_python_too(tmp_path: Path) -> None:
    _spec(tmp_path)
    with pytest.raises(ConfigError, match="gain"):
        loads(SPEC.format(budget=4, method="cma", gains="", constraints=""), base_dir=tmp_path)
    sp = load(_spec(tmp_path))
    g = sp.gains[0]
    assert g.value(g.unit(3.7)) == pytest.approx(3.7)
    assert g.initial == pytest.approx(g.unit(30.0))


def test_cli_writes_a_tuned_scenario_that_spacerobot_run_accepts(tmp_path: Path, capsys) -> None:
    from spacerobot.cli import main

    p = _spec(tmp_path, budget=8)
    with pytest.raises(SystemExit) as exc:
        main(["tune", str(p), "--out", str(tmp_path / "out"), "--workers", "1", "--no-report"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "best feasible" in out
    with pytest.raises(SystemExit) as exc:
        main(["run", str(tmp_path / "out" / "tuned.toml"), "--no-figures", "--out", str(tmp_path / "run")])
    assert exc.value.code == 0


def test_shipped_specs_list_show_and_load(capsys) -> None:
    from spacerobot.cli import main
    from spacerobot.tuning import load_shipped, shipped_specs

    names = shipped_specs()
    assert {"nnft_uncertain_100nm", "mbft_uncertain_100nm", "pd_uncertain_100nm", "smc_uncertain_100nm"} <= set(names)
    dims = {}
    for n in names:
        sp = load_shipped(n)
        assert sp.peak_torque == 100.0 and len(sp.plants) >= 4
        dims[n] = (sp.budget, len(sp.plants), sp.seed)
    assert len(set(dims.values())) == 1  # the same budget, plants and seed for every controller
    with pytest.raises(SystemExit) as exc:
        main(["tune", "show", names[0]])
    assert exc.value.code == 0 and "[[gain]]" in capsys.readouterr().out


def test_pareto_mask() -> None:
    x = np.array([1.0, 2.0, 3.0, 2.5, np.nan, 1.0])
    y = np.array([3.0, 2.0, 1.0, 2.5, 0.0, 4.0])
    np.testing.assert_array_equal(pareto_mask(x, y), [True, True, True, False, False, False])


def test_report_html_is_written_and_self_contained(tmp_path: Path, executor) -> None:
    res = tune(_spec(tmp_path, budget=8), tmp_path / "out", executor=executor, report=True)
    text = res.report.read_text(encoding="utf-8")
    assert "best feasible has cost" in text and "data:image/png;base64," in text
    assert "base scenario" in text and "rmse.joint1" in text  # the comparison on every metric
    assert "not the reproduction's problem" in text  # a one-link arm: the paper's claims do not apply
    assert "src=\"http" not in text and "<link" not in text


def test_reproduction_section_uses_the_shipped_tuned_scenarios() -> None:
    from spacerobot.paper import load_runs, report_parameters, roles
    from spacerobot.report.claims import REPRODUCED
    from spacerobot.report.tuned import TUNED_SCENARIOS, run_metrics, tuned_section
    from spacerobot.scenarios import from_dict, shipped_names

    assert set(TUNED_SCENARIOS.values()) <= set(shipped_names())
    params = report_parameters(True)
    fast = {}
    for role, name in roles("paper").items():  # the reproduction's runs, quick, on dopri5 to keep the test short
        raw = dict(load_runs(True)[name].raw)
        if raw["controller"]["type"] != "smc":  # SMC's sign switching makes dopri5 take 5.8e6 steps (12.7 s)
            raw["solver"] = {"method": "dopri5", "t_final": 3.0, "dt": 1e-4, "rtol": 1e-6, "atol": 1e-8,
                             "record_dt": 0.002, "state_limit": 1e6}
        fast[role] = from_dict(raw, source=name)
    baseline, _ = run_metrics(fast, params, quick=True)
    from spacerobot.report.claims import evaluate

    paper = evaluate(baseline, params, setting="paper")
    html, rec = tuned_section(baseline, paper, params, quick=True)
    assert "Same-limit comparison" in html and "QUICK MODE" in html
    assert {c.claim.id: c.verdict.verdict for c in paper} == {k: v["paper"] for k, v in rec["claims"].items()}
    # an independent check of one verdict: with every controller tuned, "PD's torque is too large" holds iff the
    # tuned PD's own run exceeds the limit somewhere
    pd_peak = max(j["peak_torque"] for j in rec["runs"]["pd"]["joints"].values())
    expected = pd_peak > params.actuator_limit
    assert (rec["claims"]["pd_torque_too_large"]["all_tuned"] == REPRODUCED) == expected
    assert set(rec["runs"]) >= {"nnft", "case1", "case2", "case3", "pd"}


def test_de_stops_within_one_generation_of_a_small_budget() -> None:
    """With a budget below one generation, scipy's DE evaluated its initial population and then a whole second
    generation before its first callback: `--budget 8` ran 60 candidates where the docs promise at most
    popsize - 1 beyond the budget (install probe). The objective now ends the search once the budget is spent;
    a budget of whole generations is met exactly (negative control: nothing changes there)."""
    from spacerobot.tuning.optimisers import default_popsize, run_de

    sizes: list[int] = []

    def evaluate(X, info):
        sizes.append(X.shape[0])
        return (X ** 2).sum(axis=1)

    pop = default_popsize("de", 2)
    for budget in (1, pop - 2, pop + 1, 3 * pop):
        sizes.clear()
        n = run_de(np.full(2, 0.5), evaluate, budget, seed=1, popsize=0)
        assert n == sum(sizes) and budget <= n <= budget + pop - 1, (budget, sizes)
    assert n == 3 * pop


@pytest.mark.parametrize(("second", "said"), [
    ('path = "controller.kd"\nname = "kd_all"', "gain[1].path: controller.kd overlaps controller.kd[1], which "
                                                 "gain[0] already tunes"),
    ('path = "controller.kd[1]"\nname = "kd_again"', "gain[1].path: controller.kd[1] is already tuned by gain[0]"),
])
def test_two_gains_on_the_same_number_are_refused(tmp_path: Path, second: str, said: str) -> None:
    """A gain on controller.kd and another on controller.kd[1] used to be accepted (the keys were compared as
    written): the whole value's write replaced the entry's gain in every candidate, which the search then tuned
    for nothing. Negative control: kd[1] with kp[1] (two numbers) loads."""
    other = KD_GAIN + "\n[[gain]]\n" + second + "\nlow = 0.1\nhigh = 100.0\n"
    with pytest.raises(ConfigError, match=re.escape(said)):
        load(_spec(tmp_path, gains=other))
    assert [g.name for g in load(_spec(tmp_path, gains=KD_GAIN + KP_GAIN)).gains] == ["kd", "kp"]
