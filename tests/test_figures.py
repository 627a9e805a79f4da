"""The paper's Figures 5-22 are drawn from the catalogue's figure specs (synthetic runs here, fast): each draws
its roles' data, labels its axes with units, shows the funnel on error plots, marks runs that stopped early, and
writes PNG and SVG; the figure follows its spec (change the spec, the figure changes)."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from spacerobot.control.funnel import Funnel
from spacerobot.errors import ConfigError
from spacerobot.metrics import compute_metrics
from spacerobot.paper import FIGURE_SPECS, FIGURES, NNFT_ROLES, SETTINGS, FigureSpec, figure_jobs, roles
from spacerobot.plotting import FUNNEL_COLOR, envelope, save_figure
from spacerobot.report.figures import FigureOptions, draw_figure
from spacerobot.result import SimulationResult

T_END = 20.0
DT = 0.01


def fake(e0: float, rate: float, *, status="ok", t_stop=None, weights=False, torque=50.0, m=3) -> SimulationResult:
    """A run whose error decays like e0 exp(-rate t) from q0 = qd(0) + e0; optional weights W[node,joint]."""
    t_end = T_END if t_stop is None else t_stop
    t = np.arange(0.0, t_end + DT / 2, DT)
    qd = np.sin(t)[:, None] * np.ones(m)
    e = e0 * np.exp(-rate * t)[:, None] * np.linspace(1.0, 0.5, m)
    v = torque * np.cos(t)[:, None] * np.ones(m) + torque * 10 * np.exp(-5 * t)[:, None]
    z = np.zeros((t.size, 0))
    labels: tuple[str, ...] = ()
    if weights:
        z = np.stack([(1 - np.exp(-t)) * (a + 1) * 0.1 * (b + 1) for a in range(5) for b in range(m)], axis=1)
        labels = tuple(f"W[{a},{b}]" for a in range(5) for b in range(m))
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
OPTS = FigureOptions(funnel=FUNNEL, actuator_limit=100.0, setting="paper")


def draw(spec: FigureSpec, opts: FigureOptions = OPTS, runs=None):
    source = METRICS if spec.uses_metrics else (runs or RUNS)
    return draw_figure(spec, {r: source[r] for r in spec.roles}, opts)


def _legend_texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def test_the_catalogue_has_one_spec_per_paper_figure_5_to_22_whose_roles_are_runs_of_the_reproduction():
    assert sorted(FIGURE_SPECS) == list(range(5, 23)) == [f.number for f in FIGURES]
    for spec in FIGURES:
        for setting in SETTINGS:
            assert set(spec.roles) <= set(roles(setting)), spec.number
        assert spec.uses_nnft == any(r in NNFT_ROLES for r in spec.roles)
    jobs = figure_jobs()
    assert len(jobs) == len(FIGURES) + sum(f.uses_nnft for f in FIGURES) == 30
    assert len({spec.stem(s) for spec, s in jobs}) == 30  # every job writes its own files


def test_a_spec_that_cannot_be_drawn_is_refused():
    with pytest.raises(ConfigError, match="view must be one of"):
        FigureSpec(99, "x", "x", ("mbft",), "pie", "x")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="metric"):
        FigureSpec(99, "x", "x", ("mbft",), "bars", "x")
    with pytest.raises(ConfigError, match="draws one run"):
        FigureSpec(99, "x", "x", ("mbft", "pd"), "commands", "x")
    with pytest.raises(ConfigError, match="missing"):
        draw_figure(FIGURE_SPECS[9], {"nnft": RUNS["nnft"]}, OPTS)
    with pytest.raises(ConfigError, match="setting"):
        FigureOptions(setting="weak")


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
    title = fig._suptitle.get_text()
    assert title == spec.full_title("paper") and title.startswith(f"Fig. {spec.number}: ")
    assert ("NNFT paper gains" in title) == spec.uses_nnft
    paths = save_figure(fig, tmp_path, spec.stem("paper"))
    png, svg = paths["png"].read_bytes(), paths["svg"].read_text()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    assert svg.lstrip().startswith("<?xml") and "</svg>" in svg


@pytest.mark.parametrize("spec", [f for f in FIGURES if f.view in ("tracking", "errors")],
                         ids=lambda f: f"fig{f.number}")
def test_line_figures_draw_the_data_of_their_roles_in_spec_order(spec):
    """The legend lists the roles' runs in the spec's drawing order, and the first panel's curves are their q
    or e1 (the envelope of it), so a figure cannot silently draw another run."""
    fig = draw(spec)
    ax = fig.axes[0]
    legend = _legend_texts(fig)
    labels = [OPTS.label(r) if not r.startswith("case") else f"Case {r[-1]}" for r in spec.roles]
    pos = [next(i for i, s in enumerate(legend) if s.startswith(lab)) for lab in labels]
    assert pos == sorted(pos), (legend, labels)
    for lab, role in zip(labels, spec.roles, strict=True):
        (ln,) = [ln for ln in ax.get_lines() if ln.get_label().startswith(lab)]
        r = RUNS[role]
        y = r.q[:, 0] if spec.view == "tracking" else r.e[:, 0]
        tt, yy = envelope(r.t, y)
        np.testing.assert_array_equal(ln.get_xdata(), tt)
        np.testing.assert_array_equal(ln.get_ydata(), yy)


def test_changing_a_spec_changes_the_figure():
    spec = FIGURE_SPECS[6]  # MBFT errors
    errors = draw(spec)
    tracking = draw(dataclasses.replace(spec, view="tracking", title="retitled"))
    assert "error" in errors.axes[0].get_ylabel() and "angle" in tracking.axes[0].get_ylabel()
    assert tracking._suptitle.get_text() == "Fig. 6: retitled"
    swapped = draw(dataclasses.replace(FIGURE_SPECS[9], roles=("nnft", "mbft")))
    assert _legend_texts(swapped)[0].startswith("NNFT") and _legend_texts(draw(FIGURE_SPECS[9]))[0] == "MBFT"


def test_nnft_figures_name_their_setting_and_shared_figures_do_not():
    strong = dataclasses.replace(OPTS, setting="strong")
    assert draw(FIGURE_SPECS[8], strong)._suptitle.get_text() == "Fig. 8: NNFT tracking errors (NNFT strong gains)"
    assert draw(FIGURE_SPECS[5], strong)._suptitle.get_text() == "Fig. 5: MBFT tracking"


def test_error_figures_show_the_funnel_bounds_after_ts_and_the_effective_bounds_before():
    fig = draw(FIGURE_SPECS[9])
    texts = " ".join(_legend_texts(fig))
    assert "funnel" in texts and "effective bounds" in texts
    ax = fig.axes[0]
    # the upper bound line after Ts is the funnel's Y_u: compare the drawn curve with Funnel.bounds
    lines = [ln for ln in ax.get_lines() if ln.get_color() == FUNNEL_COLOR]
    assert len(lines) == 2
    x, y = lines[1].get_data()
    assert x.min() >= FUNNEL.Ts
    np.testing.assert_allclose(y, FUNNEL.bounds(x, 3)[1][:, 0], rtol=1e-12)
    # negative control: without a funnel nothing of the kind is drawn
    fig2 = draw(FIGURE_SPECS[9], dataclasses.replace(OPTS, funnel=None))
    assert not [s for s in _legend_texts(fig2) if s.startswith("funnel") or "effective bounds" in s]
    assert not [ln for ln in fig2.axes[0].get_lines() if ln.get_color() == FUNNEL_COLOR]


def test_a_run_that_stopped_early_says_so_in_the_legend_and_ends_with_a_cross():
    fig = draw(FIGURE_SPECS[8])
    assert any("left the funnel at t = 12.3 s" in s for s in _legend_texts(fig))
    crosses = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "x"]
    assert len(crosses) == 1
    assert crosses[0].get_xdata()[0] == pytest.approx(RUNS["nnft"].t[-1])
    # negative control: a completed run has no cross and no status in its legend
    fig_ok = draw(FIGURE_SPECS[6])
    assert not [ln for ln in fig_ok.axes[0].get_lines() if ln.get_marker() == "x"]
    assert _legend_texts(fig_ok)[0] == "MBFT"


def test_torque_figures_show_the_actuator_limit_and_the_peak():
    fig = draw(FIGURE_SPECS[15])
    assert any("actuator limit ±100 N·m" in s for s in _legend_texts(fig))
    for j, ax in enumerate(fig.axes):
        expected = float(np.max(np.abs(RUNS["pd"].tau[:, j])))
        assert any(f"{expected:.4g}" in t.get_text() for t in ax.texts), j
    assert not any("actuator limit" in s for s in _legend_texts(draw(FIGURE_SPECS[15],
                                                                     dataclasses.replace(OPTS, actuator_limit=None))))


def test_bar_figures_show_one_bar_per_run_and_joint_with_the_metric_values():
    for number, metric in ((18, "variance"), (19, "rmse")):
        fig = draw(FIGURE_SPECS[number])
        ax = fig.axes[0]
        heights = [p.get_height() for p in ax.patches]
        assert len(heights) == 9
        for i, role in enumerate(FIGURE_SPECS[number].roles):
            np.testing.assert_allclose(heights[3 * i: 3 * i + 3], METRICS[role].values(metric))
        assert any("left the funnel" in s for s in _legend_texts(fig))  # the stopped NNFT run is flagged
        assert [p.get_hatch() for p in ax.patches[:3]] == ["//"] * 3 and ax.patches[3].get_hatch() is None


def test_the_envelope_thinning_keeps_every_peak():
    t = np.linspace(0, 30, 30001)
    y = np.sin(t)
    y[12345] = 1e4  # a one-sample spike
    y[20000] = -5e3
    tt, yy = envelope(t, y, max_points=1000)
    assert len(tt) <= 1000
    assert yy.max() == 1e4 and yy.min() == -5e3
    assert np.all(np.diff(tt) >= 0)


def _cases() -> list[tuple[np.ndarray, np.ndarray, int]]:
    rng = np.random.default_rng(7)
    t = np.linspace(0, 30, 30001)
    ties = np.round(rng.normal(size=30001), 1)  # many equal extremes within a bucket: the first must win
    flat = np.repeat(rng.normal(size=301), 100)[:30001]  # constant buckets: one point each
    zeros = np.where(rng.random(30001) < 0.5, 0.0, -0.0)  # signed zeros compare equal
    column = rng.normal(size=(30001, 3))[:, 1]  # a strided view, as the figures pass r.q[:, j]
    odd = rng.normal(size=7777)
    return [(t, ties, 3000), (t, flat, 3000), (t, zeros, 1000), (t, column, 3000),
            (np.linspace(0, 1, 7777), odd, 1001), (t, np.sin(t), 2)]


@pytest.mark.parametrize("case", range(6))
def test_the_vectorised_envelope_equals_the_per_bucket_loop(case):
    from spacerobot.plotting import _envelope_loop

    t, y, m = _cases()[case]
    tt, yy = envelope(t, y, max_points=m)
    edges = np.linspace(0, t.shape[0], max(1, m // 2) + 1).astype(int)
    rt, ry = _envelope_loop(t, y, edges)
    assert tt.dtype == rt.dtype and yy.dtype == ry.dtype
    np.testing.assert_array_equal(tt, rt)
    np.testing.assert_array_equal(yy, ry)
    assert np.array_equal(np.signbit(yy), np.signbit(ry))
    # negative control: the last (not the first) of tied extremes gives other points, so the check can fail
    if case == 0:
        last = []
        for a, b in itertools.pairwise(edges):
            seg = y[a:b]
            last += sorted({a + len(seg) - 1 - int(np.argmin(seg[::-1])), a + len(seg) - 1 - int(np.argmax(seg[::-1]))})
        assert not np.array_equal(t[last], tt)


def test_a_record_with_nan_takes_the_loop_and_keeps_its_first_nan():
    t = np.linspace(0, 30, 30001)
    y = np.sin(t)
    y[5000] = np.nan
    tt, yy = envelope(t, y, max_points=1000)
    assert np.isnan(yy).sum() == 1 and tt[np.isnan(yy)][0] == t[5000]


def test_the_weights_figure_draws_every_weight_and_the_column_norms():
    fig = draw(FIGURE_SPECS[10], runs={"nnft": RUNS["case1"]})
    norms_ax, weights_ax = fig.axes[0], fig.axes[1]
    assert len(norms_ax.get_lines()) == 3
    assert len(weights_ax.get_lines()) == 15
    W = RUNS["case1"].z[-1].reshape(5, 3)
    np.testing.assert_allclose(norms_ax.get_lines()[0].get_ydata()[-1], np.linalg.norm(W[:, 0]), rtol=1e-12)


def test_a_run_shorter_than_ts_draws_its_errors_without_the_zoom_column():
    short = fake(1.5, 3.0, t_stop=2.0)
    fig = draw(FIGURE_SPECS[6], runs={"mbft": short})
    assert len(fig.axes) == 3  # one column: nothing to zoom on before Ts - 3 s
    assert len(draw(FIGURE_SPECS[6]).axes) == 6


@pytest.mark.parametrize("m", [2, 4, 6])
def test_the_paper_figures_adapt_to_the_number_of_coordinates(m):
    runs = {k: fake(1.5, 2.0, weights=k in NNFT_ROLES, m=m) for k in RUNS}
    metrics = {k: compute_metrics(r, run=k, funnel=FUNNEL, t_final=T_END) for k, r in runs.items()}
    names = ["base"] + [f"joint{i}" for i in range(1, m)]
    for spec in FIGURES:
        source = metrics if spec.uses_metrics else runs
        fig = draw_figure(spec, {r: source[r] for r in spec.roles}, OPTS)
        if spec.view in ("tracking", "errors", "commands"):
            first_column = [ax for ax in fig.axes if "zoom" not in ax.get_ylabel()]
            assert [ax.get_ylabel().split()[0] for ax in first_column] == names, spec.number
        elif spec.view == "bars":
            assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == names
            assert len(fig.axes[0].patches) == 3 * m
        else:
            assert len(fig.axes[0].get_lines()) == m


def test_save_figure_writes_the_svg_with_the_png_layout_and_keeps_the_engine(tmp_path):
    """save_figure lays the figure out once: the SVG's axes sit where the PNG's are (a second constrained layout
    for the SVG's renderer moved them by ~0.6 pt and cost ~0.3 s a figure), and the layout engine is restored."""
    import re

    fig = draw(FIGURE_SPECS[6])
    engine = fig.get_layout_engine()
    assert engine is not None
    fig.savefig(tmp_path / "layout.png", dpi=110)  # what the PNG is drawn with
    png_boxes = [ax.get_position().bounds for ax in fig.axes]
    paths = save_figure(fig, tmp_path, "fig")
    assert fig.get_layout_engine() is engine
    W, H = fig.get_size_inches() * 72.0  # SVG user units are points
    rects = [tuple(map(float, r)) for r in re.findall(
        r'<rect x="([-\d.e]+)" y="([-\d.e]+)" width="([-\d.e]+)" height="([-\d.e]+)"', paths["svg"].read_text())]
    for x0, y0, w, h in png_boxes:
        want = np.array([x0 * W, (1.0 - y0 - h) * H, w * W, h * H])
        assert min(np.max(np.abs(np.array(r) - want)) for r in rects) < 1e-2, (want, rects[:8])


def test_save_figure_writes_the_bytes_savefig_writes_with_the_layout_engine(tmp_path, monkeypatch):
    """save_figure lays a figure out itself and draws both files without the engine (two draws fewer than
    savefig with the engine set): the PNG and the SVG are the bytes that savefig with the engine writes (PNG) and
    the SVG drawn with the PNG's layout (the previous save_figure). Negative control: the same comparison tells
    a figure saved without its layout apart."""
    import matplotlib

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")  # the SVG's date
    spec = FIGURE_SPECS[6]

    def reference(fig, stem):
        fig.savefig(tmp_path / f"{stem}.png", dpi=110)
        engine = fig.get_layout_engine()
        fig.set_layout_engine("none")
        fig.savefig(tmp_path / f"{stem}.svg")
        fig.set_layout_engine(engine)
        return {k: tmp_path / f"{stem}.{k}" for k in ("png", "svg")}

    with matplotlib.rc_context({"svg.hashsalt": "test"}):  # the SVG's element ids
        want = reference(draw(spec), "reference")
        got = save_figure(draw(spec), tmp_path, "ours")
        unlaid = draw(spec)
        unlaid.set_layout_engine("none")
        bare = reference(unlaid, "unlaid")
    for kind in ("png", "svg"):
        assert got[kind].read_bytes() == want[kind].read_bytes(), kind
        assert bare[kind].read_bytes() != want[kind].read_bytes(), kind  # negative control
