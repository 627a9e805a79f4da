"""Plot keywords: one a view does not use is a one-line ConfigError naming what the view takes (it was silently
ignored), ``limit`` must be a positive number (``"5"`` was a bare ValueError, ``-5`` was drawn), an unknown keyword
is an UnknownKeywordError listing the valid ones (it was a bare TypeError), and overlay compares torques."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from spacerobot.control.funnel import Funnel
from spacerobot.errors import ConfigError, UnknownKeywordError
from spacerobot.plotting import KINDS, OVERLAY_KEYWORDS, PLOT_KEYWORDS, overlay, plot_result
from spacerobot.result import SimulationResult

DT = 0.01


def fake(m: int = 3, *, scale: float = 1.0, weights: bool = True, status: str = "ok") -> SimulationResult:
    t = np.arange(0.0, 6.0 + DT / 2, DT)
    qd = np.sin(t)[:, None] * np.ones(m)
    e = 0.8 * np.exp(-t)[:, None] * np.linspace(1.0, 0.5, m)
    v = scale * 20 * np.cos(t)[:, None] * np.linspace(1.0, 2.0, m)
    z = np.stack([(1 - np.exp(-t)) * (a + 1) * (b + 1) for a in range(4) for b in range(m)], axis=1)
    labels = tuple(f"W[{a},{b}]" for a in range(4) for b in range(m))
    if not weights:
        z, labels = np.zeros((t.size, 0)), ()
    zeros = np.zeros_like(qd)
    return SimulationResult(t=t, q=qd + e, dq=zeros, z=z, qd=qd, dqd=zeros, ddqd=zeros, v=v, tau=0.9 * v,
                            status=status, status_time=float(t[-1]),
                            meta={"controller": {"type": "nnft", "funnel": Funnel(Ts=3.0).to_dict()}},
                            state_labels=labels)


RES = fake()


@pytest.mark.parametrize(("kind", "kw", "message"), [
    ("tracking", {"limit": 5}, "plot: kind 'tracking' does not use limit (limit is for 'command'); 'tracking' takes "
                               "ax, coordinates, title"),
    ("tracking", {"funnel": Funnel(Ts=2.0)}, "plot: kind 'tracking' does not use funnel (funnel is for 'errors')"),
    ("command", {"funnel": False}, "plot: kind 'command' does not use funnel (funnel is for 'errors'); 'command' "
                                   "takes limit, ax, coordinates, title"),
    ("errors", {"limit": 5}, "plot: kind 'errors' does not use limit (limit is for 'command')"),
    ("states", {"coordinates": "base"}, "plot: kind 'states' does not use coordinates (coordinates is for "
                                        "'tracking' and 'errors' and 'command' and 'weights'); 'states' takes ax, "
                                        "title"),
    ("states", {"coordinates": [0], "limit": 1}, "plot: kind 'states' does not use coordinates, limit ("),
    ("weights", {"funnel": False}, "plot: kind 'weights' does not use funnel"),
    ("torque", {"funnel": False}, "plot: kind 'command' does not use funnel"),  # an alias: named as the kind
])
def test_a_keyword_the_kind_does_not_use_is_a_one_line_error(kind, kw, message):
    with pytest.raises(ConfigError) as info:
        RES.plot(kind, **kw)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)
    assert not isinstance(info.value, UnknownKeywordError)


def test_every_kind_accepts_the_keywords_it_takes():  # negative control
    given = {"funnel": Funnel(Ts=2.0), "coordinates": ["base", 2], "title": "t", "limit": 25.0}
    for kind in KINDS:
        kw = {k: v for k, v in given.items() if k in PLOT_KEYWORDS[kind]}
        assert isinstance(RES.plot(kind, **kw), Figure)
        assert isinstance(RES.plot(kind, ax=Figure().add_subplot(), **kw), Figure)


def test_weights_draw_the_selected_coordinates():
    """`coordinates` was ignored by "weights"; it now selects the weight columns, as it selects panels elsewhere."""
    fig = RES.plot("weights", coordinates="joint2")
    norms, every = fig.axes[0].get_lines(), fig.axes[1].get_lines()
    assert [ln.get_label() for ln in norms] == ["$|W_{joint2}|$"]
    W = RES.weights()
    np.testing.assert_allclose(norms[0].get_ydata(), np.linalg.norm(W[:, :, 2], axis=1))
    assert len(every) == 4 and all(ln.get_color() == "C2" for ln in every)
    assert len(RES.plot("weights").axes[0].get_lines()) == 3  # negative control: all by default
    with pytest.raises(ConfigError, match="unknown coordinate 'joint7'"):
        RES.plot("weights", coordinates="joint7")


@pytest.mark.parametrize("limit", ["5", -5, 0, 0.0, float("nan"), float("inf"), True, [5.0], np.array([5.0])])
def test_a_bad_limit_is_a_one_line_config_error(limit):
    for call in (lambda: RES.plot("command", limit=limit), lambda: overlay([RES, RES], "command", limit=limit)):
        with pytest.raises(ConfigError, match=r"^limit must be a positive (finite )?number \[N m\]") as info:
            call()
        assert "\n" not in str(info.value)


@pytest.mark.parametrize("limit", [5, 5.5, np.float32(5.0), np.int64(5)])
def test_a_positive_limit_is_drawn(limit):  # negative control
    ax = RES.plot("command", limit=limit).axes[0]
    drawn = sorted(float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_color() == "r")
    assert drawn == [-float(limit), float(limit)]


def test_an_unknown_keyword_lists_the_valid_ones():
    with pytest.raises(UnknownKeywordError) as info:
        overlay([RES], "errors", foo=1)
    msg = str(info.value)
    assert isinstance(info.value, TypeError) and isinstance(info.value, ConfigError) and "\n" not in msg
    assert msg.startswith("overlay: unknown keyword(s) ['foo']; the keywords are ['kind', 'labels', 'colors', ")
    assert "'zoom_before_ts'" in msg and "'limit'" in msg
    with pytest.raises(UnknownKeywordError, match=r"^overlay: unknown keyword\(s\) \['coordinate'\] \(did you mean "
                                                  r"'coordinates'\?\)"):
        overlay([RES], "tracking", coordinate=1)
    # plot_result, behind SimulationResult.plot, says the same for anything that reaches it
    with pytest.raises(UnknownKeywordError, match=r"^plot: unknown keyword\(s\) \['xlim'\]; the keywords are "
                                                  r"\['kind', 'ax', 'coordinates', 'title', 'funnel', 'limit'\]$"):
        plot_result(RES, "errors", xlim=(0, 1))


@pytest.mark.parametrize(("kind", "kw", "message"), [
    ("tracking", {"funnel": False}, "overlay: kind 'tracking' does not use funnel (funnel is for 'errors')"),
    ("tracking", {"zoom_before_ts": 3.0}, "overlay: kind 'tracking' does not use zoom_before_ts"),
    ("errors", {"limit": 5}, "overlay: kind 'errors' does not use limit (limit is for 'command'); 'errors' takes "
                             "labels, colors, funnel, title, ax, coordinates, zoom_before_ts"),
    ("command", {"zoom_before_ts": 3.0, "funnel": False}, "overlay: kind 'command' does not use funnel, "
                                                          "zoom_before_ts"),
])
def test_overlay_refuses_a_keyword_its_kind_does_not_use(kind, kw, message):
    with pytest.raises(ConfigError) as info:
        overlay([RES, RES], kind, **kw)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_overlay_accepts_every_keyword_its_kind_takes():  # negative control
    given = {"labels": ["a", "b"], "colors": ["C3", None], "funnel": Funnel(Ts=2.0), "title": "x",
             "coordinates": "joint1", "zoom_before_ts": 2.0, "limit": 30.0}
    for kind, takes in OVERLAY_KEYWORDS.items():
        kw = {k: given[k] for k in takes if k in given}
        assert isinstance(overlay([RES, fake(scale=2.0)], kind, **kw), Figure)
        assert isinstance(overlay([RES, fake(scale=2.0)], kind, ax=Figure().add_subplot(), **kw), Figure)


def test_overlay_compares_the_torques_of_several_runs():
    a, b = fake(), fake(scale=2.0, weights=False, status="diverged")
    fig = overlay([a, b], "torques", labels=["A", "B"], limit=30.0)
    assert [ax.get_ylabel() for ax in fig.axes] == ["base torque [N·m]", "joint1 torque [N·m]",
                                                     "joint2 torque [N·m]"]
    for j, ax in enumerate(fig.axes):
        by_label = {ln.get_label(): ln for ln in ax.get_lines()}
        np.testing.assert_array_equal(by_label["A: $\\tau$ (thin: $v$)"].get_ydata(), a.tau[:, j])
        np.testing.assert_array_equal(by_label["B: diverged at t = 6 s: $\\tau$ (thin: $v$)"].get_ydata(),
                                      b.tau[:, j])
        thin = [ln for ln in ax.get_lines() if ln.get_linewidth() == 0.6]  # the commands, in each run's colour
        assert len(thin) == 2
        np.testing.assert_array_equal(thin[1].get_ydata(), b.v[:, j])
        assert thin[1].get_color() == by_label["B: diverged at t = 6 s: $\\tau$ (thin: $v$)"].get_color()
        (text,) = ax.texts
        assert text.get_text() == (f"peak |τ| [N·m]\nA: {np.abs(a.tau[:, j]).max():.4g}\n"
                                   f"B: {np.abs(b.tau[:, j]).max():.4g}")
        assert sorted(float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_color() == "r") == [-30.0, 30.0]
    # one Axes: every run and coordinate in it, one peak box
    ax = Figure().add_subplot()
    overlay([a, b], "command", ax=ax, coordinates=["base", "joint2"])
    assert len(ax.texts) == 1 and ax.texts[0].get_text().count("\n") == 4
    assert len([ln for ln in ax.get_lines() if ln.get_linewidth() == 1.1]) == 4


def test_overlay_of_an_unknown_kind_lists_the_kinds():
    with pytest.raises(ConfigError, match=r"overlay: kind must be one of \('tracking', 'errors', 'command', "
                                          r"'states'\)"):
        overlay([RES], "weights")
