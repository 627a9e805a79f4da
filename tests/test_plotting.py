"""The generic views (spacerobot.plotting, behind SimulationResult.plot and the report): unregistered figures, the
user's backend left alone, axes the user passes, the result's own funnel, a per-joint Ts, overlays, and any
number of coordinates."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

from spacerobot.control.funnel import Funnel
from spacerobot.errors import ConfigError
from spacerobot.plotting import FUNNEL_COLOR, KINDS, Curve, error_figure, overlay
from spacerobot.result import SimulationResult

DT = 0.01


def fake(m: int = 3, *, t_end: float = 12.0, funnel: Funnel | None = None, weights: bool = False,
         controller: str = "mbft", status: str = "ok") -> SimulationResult:
    t = np.arange(0.0, t_end + DT / 2, DT)
    qd = np.sin(t)[:, None] * np.ones(m)
    e = 0.8 * np.exp(-t)[:, None] * np.linspace(1.0, 0.5, m)
    v = 20 * np.cos(t)[:, None] * np.ones(m)
    z = np.zeros((t.size, 0))
    labels: tuple[str, ...] = ()
    if weights:
        z = np.stack([(1 - np.exp(-t)) * (a + 1) * (b + 1) for a in range(4) for b in range(m)], axis=1)
        labels = tuple(f"W[{a},{b}]" for a in range(4) for b in range(m))
    ctrl: dict = {"type": controller}
    if funnel is not None:
        ctrl["funnel"] = funnel.to_dict()
    zeros = np.zeros_like(qd)
    return SimulationResult(t=t, q=qd + e, dq=zeros, z=z, qd=qd, dqd=zeros, ddqd=zeros, v=v, tau=0.9 * v,
                            status=status, status_time=float(t[-1]), meta={"controller": ctrl},
                            state_labels=labels)


def _funnel_lines(ax) -> list:
    return [ln for ln in ax.get_lines() if ln.get_color() == FUNNEL_COLOR]


def test_plots_are_plain_figures_not_registered_with_pyplot_so_thirty_give_no_warning():
    import matplotlib.pyplot as plt

    res = fake(funnel=Funnel(Ts=5.0), weights=True)
    before = plt.get_fignums()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "More than 20 figures have been opened" would raise here
        figs = [res.plot(KINDS[i % len(KINDS)]) for i in range(30)]
    assert all(type(f) is Figure for f in figs)
    assert plt.get_fignums() == before
    # negative control: the same 30 figures through pyplot do warn
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        opened = [plt.figure() for _ in range(30)]
    plt.close("all")
    assert len(opened) == 30 and any("More than 20 figures" in str(w.message) for w in caught)


def test_drawing_leaves_the_users_backend_alone_and_never_imports_pyplot():
    """In a fresh interpreter with a backend outside {agg, svg, pdf, cairo} (the old code forced Agg over it)."""
    code = textwrap.dedent("""
        import sys, matplotlib
        matplotlib.use("ps")
        import numpy as np
        import spacerobot
        from spacerobot import plotting
        from spacerobot.paper import FIGURE_SPECS
        from spacerobot.report.figures import FigureOptions, draw_figure
        from spacerobot.result import SimulationResult
        t = np.linspace(0, 3, 301); q = np.sin(t)[:, None] * np.ones(3); z = np.zeros((301, 0))
        r = SimulationResult(t=t, q=q, dq=q, z=z, qd=0 * q, dqd=q, ddqd=q, v=q, tau=q)
        for kind in plotting.KINDS:
            r.plot(kind)
        plotting.overlay([r, r], "errors", funnel=spacerobot.Funnel(Ts=1.0))
        draw_figure(FIGURE_SPECS[6], {"mbft": r}, FigureOptions(funnel=spacerobot.Funnel(Ts=1.0)))
        print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.split() == ["ps", "False"]


def test_drawing_in_this_process_leaves_the_backend_unchanged():
    backend = matplotlib.get_backend()
    fake(funnel=Funnel(Ts=5.0)).plot("errors")
    overlay([fake(), fake()], "tracking")
    assert matplotlib.get_backend() == backend


def test_plot_into_one_axes_or_one_axes_per_coordinate():
    res = fake(funnel=Funnel(Ts=5.0))
    fig = Figure()
    ax = fig.add_subplot()
    assert res.plot("tracking", ax=ax) is fig
    assert len(fig.axes) == 1
    # every coordinate drawn into the one panel, named in the legend
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {s.split(":")[0] for s in legend} == {"base", "joint1", "joint2"}
    for kind in ("errors", "command", "states", "weights"):
        res.plot(kind, ax=Figure().add_subplot())
    # one selected coordinate in one panel: a single-panel view
    ax1 = Figure().add_subplot()
    res.plot("errors", ax=ax1, coordinates="joint1")
    (line,) = [ln for ln in ax1.get_lines() if ln.get_label().startswith("MBFT")]
    np.testing.assert_array_equal(line.get_ydata(), res.e[:, 1])
    # a sequence of m axes: one per coordinate
    fig3 = Figure()
    axes = fig3.subplots(3, 1)
    res.plot("errors", ax=axes)
    for j, a in enumerate(axes):
        assert a.get_ylabel() == f"{res.names[j]} error [rad]"
    with pytest.raises(ConfigError, match="one matplotlib Axes or a sequence of 3 axes"):
        res.plot("tracking", ax=Figure().subplots(2, 1))
    with pytest.raises(ConfigError, match="unknown coordinate"):
        res.plot("tracking", coordinates="joint7")
    with pytest.raises(ConfigError, match="kind must be one of"):
        res.plot("bode")


def test_the_result_knows_its_controllers_funnel_and_draws_it_unasked():
    f = Funnel(Ts=4.0, sigma=0.6)
    res = fake(funnel=f)
    assert res.funnel is not None and res.funnel.to_dict() == f.to_dict()
    fig = res.plot("errors")
    lines = _funnel_lines(fig.axes[0])
    assert lines and lines[-1].get_xdata().min() >= 4.0
    np.testing.assert_allclose(lines[-1].get_ydata(), f.bounds(lines[-1].get_xdata(), 3)[1][:, 0], rtol=1e-12)
    # negative controls: funnel=False draws none, a controller without a funnel has none
    assert not _funnel_lines(res.plot("errors", funnel=False).axes[0])
    pd = fake(controller="pd")
    assert pd.funnel is None and not _funnel_lines(pd.plot("errors").axes[0])
    # an explicit funnel wins
    g = Funnel(Ts=8.0)
    assert _funnel_lines(pd.plot("errors", funnel=g).axes[0])[-1].get_xdata().min() >= 8.0


def test_a_per_joint_ts_draws_each_joints_funnel_from_its_own_ts():
    ts = [3.0, 6.0, 9.0]
    f = Funnel(Ts=ts)
    res = fake(funnel=f)
    with pytest.raises(ValueError):  # what the old code did: compare t with a vector Ts
        _ = res.t >= np.asarray(f.Ts)
    for fig in (res.plot("errors"), error_figure([Curve(res, "x")], f, "zoomed", zoom_before_ts=3.0)):
        firsts = [ax for ax in fig.axes if "zoom" not in ax.get_ylabel()]
        assert len(firsts) == 3
        for j, ax in enumerate(firsts):
            after = _funnel_lines(ax)
            assert len(after) == 2
            x = after[0].get_xdata()
            assert x.min() >= ts[j] and x.min() < ts[j] + 0.05  # starts at this joint's Ts, not another's
            vlines = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-."]
            assert [float(ln.get_xdata()[0]) for ln in vlines] == [ts[j]]


def test_overlay_draws_several_runs_in_one_view_with_their_labels():
    a, b = fake(funnel=Funnel(Ts=5.0)), fake(controller="pd")
    fig = overlay([a, b], "errors", labels=["A", "B"], colors=["tab:blue", "tab:red"], title="two runs")
    assert fig._suptitle.get_text() == "two runs" and len(fig.axes) == 3
    ax = fig.axes[0]
    (la,) = [ln for ln in ax.get_lines() if ln.get_label() == "A"]
    (lb,) = [ln for ln in ax.get_lines() if ln.get_label() == "B"]
    np.testing.assert_array_equal(la.get_ydata(), a.e[:, 0])
    np.testing.assert_array_equal(lb.get_ydata(), b.e[:, 0])
    assert la.get_color() == "tab:blue" and lb.get_color() == "tab:red"
    assert _funnel_lines(ax)  # the first run's own funnel
    tr = overlay([a, b], "tracking")
    assert [t.get_text() for t in tr.axes[0].get_legend().get_texts()] == ["reference $q_d$", "MBFT #1", "PD #2"]
    with pytest.raises(ConfigError, match="kind must be one of"):
        overlay([a, b], "weights")
    with pytest.raises(ConfigError, match="different numbers of coordinates"):
        overlay([a, fake(m=4)])
    with pytest.raises(ConfigError, match="labels"):
        overlay([a, b], labels=["only one"])
    with pytest.raises(ConfigError, match="at least one"):
        overlay([])


@pytest.mark.parametrize("m", [1, 2, 4, 7])
def test_every_view_has_one_panel_per_coordinate_for_any_number_of_coordinates(m):
    res = fake(m=m, funnel=Funnel(Ts=5.0), weights=True)
    names = ["base"] + [f"joint{i}" for i in range(1, m)]
    for kind, word in (("tracking", "angle"), ("errors", "error"), ("command", "torque")):
        fig = res.plot(kind)
        assert [ax.get_ylabel() for ax in fig.axes] == [f"{n} {word} [{'N·m' if word == 'torque' else 'rad'}]"
                                                        for n in names], kind
    w = res.plot("weights")
    assert len(w.axes[0].get_lines()) == m and len(w.axes[1].get_lines()) == 4 * m
    assert len(overlay([res, res], "errors").axes) == m


def test_a_run_that_stopped_early_is_marked_in_the_generic_views():
    res = fake(status="diverged", t_end=4.0)
    fig = res.plot("tracking")
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("diverged at t = 4 s" in s for s in legend)
    assert [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "x"]
    assert not [ln for ln in fake().plot("tracking").axes[0].get_lines() if ln.get_marker() == "x"]


def test_a_simulated_run_carries_its_funnel_and_plots_without_being_told():
    import spacerobot as sr

    robot = sr.Robot.paper()
    ctrl = sr.MBFT.paper()
    res = sr.simulate(robot, ctrl, sr.SumOfSines.paper(), q0=[1.5, 1.0, 1.0], t_final=0.2,
                      actuator=sr.Actuator.paper())
    assert res.funnel is not None and res.funnel.to_dict() == ctrl.funnel.to_dict()
    ax = res.plot("errors").axes[0]  # t < Ts: the effective bounds Y/xi, drawn from the run's own funnel
    assert any("effective bounds" in t.get_text() for t in ax.get_legend().get_texts())
    assert not any("effective bounds" in t.get_text() for t in
                   res.plot("errors", funnel=False).axes[0].get_legend().get_texts())
