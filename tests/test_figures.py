"""The paper's Figures 5-22: every function draws from results (synthetic here, fast), labels its axes with units,
shows the funnel on error plots, marks runs that stopped early, and writes PNG and SVG."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from spacerobot.experiments import FIGURES
from spacerobot.metrics import compute_metrics
from spacerobot.report import figures as figs
from spacerobot.result import SimulationResult
from spacerobot.scenarios.schema import control_class

Funnel = control_class("Funnel")
T_END = 20.0
DT = 0.01


def fake(e0: float, rate: float, *, status="ok", t_stop=None, weights=False, torque=50.0) -> SimulationResult:
    """A run whose error decays like e0 exp(-rate t) from q0 = qd(0) + e0; optional weights W[node,joint]."""
    t_end = T_END if t_stop is None else t_stop
    t = np.arange(0.0, t_end + DT / 2, DT)
    qd = np.sin(t)[:, None] * np.ones(3)
    e = e0 * np.exp(-rate * t)[:, None] * np.array([1.0, 0.7, 0.5])
    v = torque * np.cos(t)[:, None] * np.ones(3) + torque * 10 * np.exp(-5 * t)[:, None]
    z = np.zeros((t.size, 0))
    labels: tuple[str, ...] = ()
    if weights:
        z = np.stack([(1 - np.exp(-t)) * (a + 1) * 0.1 * (b + 1) for a in range(5) for b in range(3)], axis=1)
        labels = tuple(f"W[{a},{b}]" for a in range(5) for b in range(3))
    zeros = np.zeros_like(qd)
    return SimulationResult(t=t, q=qd + e, dq=zeros, z=z, qd=qd, dqd=zeros, ddqd=zeros, v=v, tau=0.9 * v,
                            status=status, status_time=t_end,
                            meta={"controller": {"type": "x"}, "settings": {"q0": (qd[0] + e[0]).tolist()}},
                            state_labels=labels)


FUNNEL = Funnel(Ts=10.0)
RUNS = {
    "mbft": fake(1.5, 3.0),
    "nnft": fake(1.5, 1.0, status="left the funnel", t_stop=12.34, weights=True),
    "case1": fake(1.5, 1.0, weights=True),
    "case2": fake(1.2, 1.0, weights=True),
    "case3": fake(1.0, 1.0, weights=True),
    "pd": fake(1.5, 5.0, torque=400.0),
    "smc": fake(1.5, 4.0, torque=200.0),
    "pnn": fake(1.5, 0.5, torque=150.0),
}
METRICS = {k: compute_metrics(r, run=k, funnel=FUNNEL, t_final=T_END) for k, r in RUNS.items()}
OPTS = figs.FigureOptions(funnel=FUNNEL, actuator_limit=100.0, setting="NNFT paper gains")


def draw(spec):
    func = figs.FIGURE_FUNCTIONS[spec.number]
    source = METRICS if spec.uses_metrics else RUNS
    return func(*[source[r] for r in spec.roles], opts=OPTS)


def test_there_is_one_function_per_paper_figure_5_to_22_with_the_roles_the_experiments_give_it():
    assert sorted(figs.FIGURE_FUNCTIONS) == list(range(5, 23))
    for spec in FIGURES:
        params = [p for p in inspect.signature(figs.FIGURE_FUNCTIONS[spec.number]).parameters.values()
                  if p.kind is p.POSITIONAL_OR_KEYWORD]
        assert [p.name for p in params] == list(spec.roles), spec.number


@pytest.mark.parametrize("spec", FIGURES, ids=[f"fig{f.number}" for f in FIGURES])
def test_each_figure_draws_labels_its_axes_with_units_and_writes_png_and_svg(spec, tmp_path):
    fig = draw(spec)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert axes
    for ax in axes:
        if ax.get_ylabel():
            assert "[" in ax.get_ylabel() and "]" in ax.get_ylabel(), (spec.number, ax.get_ylabel())
    xlabels = [ax.get_xlabel() for ax in axes if ax.get_xlabel()]
    if not spec.uses_metrics:
        assert "time [s]" in xlabels
    assert any(ax.get_legend() is not None for ax in axes)
    assert f"Fig. {spec.number}" in fig._suptitle.get_text()
    paths = figs.save_figure(fig, tmp_path, spec.stem("paper"))
    png, svg = paths["png"].read_bytes(), paths["svg"].read_text()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    assert svg.lstrip().startswith("<?xml") and "</svg>" in svg


def _legend_texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def test_error_figures_show_the_funnel_bounds_after_ts_and_the_effective_bounds_before():
    fig = figs.fig09_nnft_vs_mbft_errors(RUNS["nnft"], RUNS["mbft"], opts=OPTS)
    texts = " ".join(_legend_texts(fig))
    assert "funnel" in texts and "effective bounds" in texts
    ax = fig.axes[0]
    # the upper bound line after Ts is the funnel's Y_u: compare the drawn curve with Funnel.bounds
    lines = [ln for ln in ax.get_lines() if ln.get_color() == "tab:green"]
    assert len(lines) == 2
    x, y = lines[1].get_data()
    assert x.min() >= FUNNEL.Ts
    np.testing.assert_allclose(y, FUNNEL.bounds(x, 3)[1][:, 0], rtol=1e-12)
    # negative control: without a funnel nothing of the kind is drawn
    fig2 = figs.error_figure([figs.Curve(RUNS["mbft"], "MBFT")], None, "no funnel")
    assert "funnel" not in " ".join(_legend_texts(fig2))


def test_a_run_that_stopped_early_says_so_in_the_legend_and_ends_with_a_cross():
    fig = figs.fig08_nnft_errors(RUNS["nnft"], opts=OPTS)
    assert any("left the funnel at t = 12.3 s" in s for s in _legend_texts(fig))
    crosses = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "x"]
    assert crosses and np.isclose(crosses[0].get_xdata()[0], 12.34)
    fig_ok = figs.fig06_mbft_errors(RUNS["mbft"], opts=OPTS)  # negative control
    assert not any("at t =" in s for s in _legend_texts(fig_ok))
    assert not [ln for ln in fig_ok.axes[0].get_lines() if ln.get_marker() == "x"]


def test_torque_figures_show_the_actuator_limit_and_the_peak():
    fig = figs.fig15_pd_input(RUNS["pd"], opts=OPTS)
    assert any("actuator limit ±100 N·m" in s for s in _legend_texts(fig))
    peaks = [t.get_text() for t in fig.axes[0].texts]
    expected = float(np.max(np.abs(RUNS["pd"].tau[:, 0])))
    assert any(f"{expected:.4g}" in s for s in peaks)


def test_bar_figures_show_one_bar_per_run_and_joint_with_the_metric_values():
    fig = figs.fig19_rmse_pd_smc_nnft(METRICS["nnft"], METRICS["pd"], METRICS["smc"], opts=OPTS)
    ax = fig.axes[0]
    heights = [p.get_height() for p in ax.patches]
    assert len(heights) == 9
    np.testing.assert_allclose(heights[:3], METRICS["nnft"].values("rmse"))
    np.testing.assert_allclose(heights[3:6], METRICS["pd"].values("rmse"))
    assert any("left the funnel" in s for s in _legend_texts(fig))  # the stopped NNFT run is flagged


def test_the_envelope_thinning_keeps_every_peak():
    t = np.linspace(0, 30, 30001)
    y = np.sin(t)
    y[12345] = 1e4  # a one-sample spike
    y[20000] = -5e3
    tt, yy = figs.envelope(t, y, max_points=1000)
    assert len(tt) <= 1000
    assert yy.max() == 1e4 and yy.min() == -5e3
    assert np.all(np.diff(tt) >= 0)


def test_the_weights_figure_draws_every_weight_and_the_column_norms():
    fig = figs.fig10_nnft_weights(RUNS["case1"], opts=OPTS)
    norms_ax, weights_ax = fig.axes[0], fig.axes[1]
    assert len(norms_ax.get_lines()) == 3
    assert len(weights_ax.get_lines()) == 15
    W = RUNS["case1"].z[-1].reshape(5, 3)
    np.testing.assert_allclose(norms_ax.get_lines()[0].get_ydata()[-1], np.linalg.norm(W[:, 0]), rtol=1e-12)


def test_a_run_shorter_than_ts_draws_its_errors_without_the_zoom_column():
    short = fake(1.5, 3.0, t_stop=2.0)
    fig = figs.fig06_mbft_errors(short, opts=OPTS)
    assert len(fig.axes) == 3  # one column: nothing to zoom on before Ts - 3 s
    assert len(figs.fig06_mbft_errors(RUNS["mbft"], opts=OPTS).axes) == 6
