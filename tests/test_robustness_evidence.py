"""The report's section "How robust are the conclusions?" (report/robustness.py) and ``robustness.json``.

The sentences are generated from the numbers: each test feeds the finding functions a record and then the same
record with one number changed (a fabricated number, the negative control), and the sentence must follow. The
ablation's frozen run really freezes the network (its weights and output stay nil; the learning run's do not).
The section and the file exist in a quick reproduction (conftest.py's session fixture), next to the unchanged
outputs.
"""

from __future__ import annotations

import copy
import json
from html import escape as html_escape

import numpy as np
import pytest

from spacerobot.experiments import robust_task
from spacerobot.paper import (
    ABLATION_TOLERANCE,
    FROZEN_GAMMA,
    STEP_STUDY_DTS,
    SWEEP_K,
    TV_SCENARIOS,
    check_funnel,
    load_runs,
    robustness_runs,
    run_names,
    step_study_name,
)
from spacerobot.report.robustness import (
    ABLATION_METRICS,
    ablation_findings,
    chattering_findings,
    draw_sweep_figure,
    sweep_findings,
)

NAMES = ["base", "joint1", "joint2"]


# -- the sentences follow the numbers ---------------------------------------------------------------------------
def _ablation_entry() -> dict:
    run = {"status": "ok", "rmse_after_ts": [2.16e-3, 2.02e-3, 1.12e-3], "settling_time": [0.878, 0.831, 0.816],
           "peak_torque": [3023.5, 1174.5, 299.4], "nn_output_max": [1.2, 0.9, 0.5], "weight_abs_max": 0.7}
    frozen = {**copy.deepcopy(run), "rmse_after_ts": [2.16e-3, 2.06e-3, 1.14e-3], "nn_output_max": [3e-9] * 3,
              "weight_abs_max": 1e-9}
    return {"label": "NNFT (strong gains)", "normal": run, "frozen": frozen,
            "spread": {k: [0.0, 0.0, 0.0] for k in ABLATION_METRICS}, "spread_runs": ["main", "dopri5"]}


def test_ablation_sentence_follows_its_numbers():
    e = _ablation_entry()
    s = ablation_findings(e, ABLATION_TOLERANCE, NAMES)
    assert "unchanged on every coordinate" in s and "not by the network" in s and "1.2 N·m" in s
    bad = copy.deepcopy(e)
    bad["frozen"]["peak_torque"][1] = 2.0 * bad["normal"]["peak_torque"][1]  # fabricated: freezing doubles it
    s2 = ablation_findings(bad, ABLATION_TOLERANCE, NAMES)
    assert "unchanged but changes the peak |τ| on joint1" in s2 and "not by the network" not in s2
    assert "not ruled out" in s2 and "RMSE after Ts and settling time unchanged" in s2
    # the same change inside the spread between integrators counts as unchanged (the chaotic case)
    bad["spread"]["peak_torque"][1] = 2000.0
    assert "unchanged on every coordinate" in ablation_findings(bad, ABLATION_TOLERANCE, NAMES)
    never = copy.deepcopy(e)
    never["frozen"]["settling_time"][0] = None  # never settles when frozen
    assert "settling time on base" in ablation_findings(never, ABLATION_TOLERANCE, NAMES)


def _sweep() -> dict:
    st = [0.24, 0.55, 1.42, 2.25, 2.22, 2.06]
    pk = [3.5e3, 2e3, 8.1e2, 3e3, 6e3, 1.3e4]
    return {"label": "MBFT", "Ts": 15.0, "t_final": 6.0,
            "runs": [{"k": k, "settling_time_max": s, "peak_torque_max": p}
                     for k, s, p in zip(SWEEP_K, st, pk, strict=True)]}


def test_sweep_sentence_follows_its_numbers():
    c = _sweep()
    s = sweep_findings(c)
    assert "0.24 to 2.25 s, every time before Ts = 15 s" in s and "stays bounded" in s and "1.3e+04 N·m" in s
    late = copy.deepcopy(c)
    late["runs"][-1]["settling_time_max"] = 20.0  # fabricated: settles after Ts from the largest error
    s2 = sweep_findings(late)
    assert "does not settle into the funnel by Ts = 15 s" in s2 and "k = 2.5" in s2 and "stays bounded" not in s2
    late["runs"][-1]["settling_time_max"] = None  # never settles
    assert "does not settle" in sweep_findings(late)


def test_chattering_sentence_follows_its_numbers():
    smc = {"dt": 1e-4, "record_dt_main": 1e-3, "ratio": [5.8, 11.1, 5.6]}
    nn = {"ratio": [1.01, 1.06, 1.2]}
    c9 = {"label": "NNFT (paper gains)", "smc_more_record_grid": [False, False, False],
          "smc_more_step": [False, True, True]}
    s = chattering_findings(smc, nn, c9, NAMES)
    assert "5.6-11.1x" in s and "1.01-1.20x" in s
    assert "depends on the grid: at the integration step SMC chatters more on joint1 and joint2." in s
    both = {**c9, "smc_more_record_grid": [False, False, True]}
    assert "SMC chatters more on joint1 as well." in chattering_findings(smc, nn, both, NAMES)
    same = {**c9, "smc_more_step": [False, False, False]}  # fabricated: the step changes nothing
    s2 = chattering_findings(smc, nn, same, NAMES)
    assert "does not depend on the grid" in s2 and "depends on the grid:" not in s2
    less = {**c9, "smc_more_record_grid": [True, False, False], "smc_more_step": [False, False, False]}
    assert "no longer chatters more on base" in chattering_findings(smc, nn, less, NAMES)


def test_sweep_figure_draws_one_line_per_controller():
    fig = draw_sweep_figure({"controllers": {"mbft": _sweep(), "nnft": {**_sweep(), "label": "NNFT (strong gains)"}}})
    ax1, ax2 = fig.axes
    assert len(ax1.lines) == 2 and len(ax2.lines) == 2 and ax2.get_yscale() == "log"
    assert "[s]" in ax1.get_ylabel() and "[N·m]" in ax2.get_ylabel()
    np.testing.assert_allclose(ax1.lines[0].get_ydata(), [r["settling_time_max"] for r in _sweep()["runs"]])


# -- the ablation freezes the network -----------------------------------------------------------------------------
def test_frozen_run_freezes_the_network_and_the_learning_run_does_not():
    runs = robustness_runs(load_runs(quick=True))
    ab = {(r.base, r.frozen): r for r in runs.values() if r.kind == "ablation"}
    assert set(ab) == {(b, f) for b in {b for b, _ in ab} for f in (True, False)} and len(ab) == 4
    for (_, frozen), r in ab.items():
        assert np.all(r.scenario.controller.gamma == (FROZEN_GAMMA if frozen else 1.0))
        assert r.scenario.solver.method == "dopri5"
    base = "nnft_strong_case1"
    out = {}
    for frozen in (False, True):
        sc = ab[(base, frozen)].scenario.override({"solver.t_final": 1.0})
        out[frozen] = robust_task(sc.name, "ablation", sc.to_toml(), check_funnel(sc, True).to_dict(), 0.5, 1.0)
    assert max(out[True]["nn_output_max"]) < 1e-6 and out[True]["weight_abs_max"] < 1e-6  # nil: frozen
    assert min(out[False]["nn_output_max"]) > 1e-3 and out[False]["weight_abs_max"] > 1e-3  # learns


def test_tv_runs_record_every_integration_step():
    runs = robustness_runs(load_runs(quick=True))
    tv = [r for r in runs.values() if r.kind == "tv"]
    assert [r.base for r in tv] == list(TV_SCENARIOS)
    for r in tv:
        assert r.scenario.solver.record_dt == r.scenario.solver.dt and r.scenario.solver.method == "rk4"


# -- in the reproduction -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def quick(quick_reproduction):
    assert quick_reproduction.returncode == 0, quick_reproduction.stderr
    return quick_reproduction.out


def test_quick_reproduction_has_the_section_and_the_file(quick):
    rec = json.loads((quick / "robustness.json").read_text())
    assert {"units", "ablation", "initial_error_sweep", "chattering_at_step", "runs", "figure"} <= rec.keys()
    assert rec["quick"] is True and rec["units"]["settling_time"] == "s" and rec["units"]["peak_torque"] == "N m"
    assert set(rec["ablation"]["settings"]) == {"paper", "strong"} and set(rec["ablation"]["findings"]) == {
        "paper", "strong"}
    for e in rec["ablation"]["settings"].values():
        assert {"normal", "frozen", "main_run", "spread"} <= e.keys()
        assert {*ABLATION_METRICS, "nn_output_max", "weight_abs_max"} <= e["frozen"].keys()
        assert max(e["frozen"]["nn_output_max"]) < 1e-6 < min(e["normal"]["nn_output_max"])
    sw = rec["initial_error_sweep"]
    assert [r["k"] for c in sw["controllers"].values() for r in c["runs"]] == list(SWEEP_K) * 2
    assert len(sw["findings"]) == 2
    assert set(rec["chattering_at_step"]["runs"]) == set(TV_SCENARIOS)
    for r in rec["chattering_at_step"]["runs"].values():
        assert r["dt"] == 1e-4 and len(r["tv_step"]) == 3
    html = (quick / "report.html").read_text()
    assert '<section id="robustness">' in html and "How robust are the conclusions?" in html
    assert html.index('id="claims"') < html.index('id="robustness"') < html.index('id="runs"')
    for texts in (rec["ablation"]["findings"].values(), sw["findings"],
                  rec["chattering_at_step"]["findings"].values()):
        for t in texts:  # the generated sentences are in the report, as written to the file
            assert html_escape(t) in html
    assert "<code>robustness.json</code>" in html
    for k in ("png", "svg"):
        assert (quick / rec["figure"][k]).is_file() and rec["figure"][k].startswith("figures/robustness/")


def test_robustness_runs_leave_the_other_outputs_alone(quick):
    saved = sorted(p.stem for p in (quick / "runs").glob("*.npz"))
    expected = sorted([*run_names(), *(step_study_name(dt).lower() for dt in STEP_STUDY_DTS)])
    assert saved == expected  # no robustness run is saved among the runs
    assert sorted(p.stem for p in (quick / "scenarios").glob("*.toml")) == expected
    assert sorted(json.loads((quick / "metrics.json").read_text())["runs"]) == expected
