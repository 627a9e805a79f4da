"""The paper's Figures 5-22, drawn from the figure specs of :mod:`spacerobot.paper` with the generic views.

:func:`draw_figure` takes a :class:`~spacerobot.paper.FigureSpec` and the runs of its roles (results, or metrics
for the bar figures 18-19) and returns a Matplotlib Figure; :func:`spacerobot.plotting.save_figure` writes it as
PNG and SVG. What each figure shows is data in the spec (roles in drawing order, view, title, metric); how a view
is drawn is :mod:`spacerobot.plotting`. Conventions:

* time in s, angles and errors in rad, torques in N m, on every axis label;
* error figures show the funnel (controllers without one are drawn against the paper's funnel) and a second
  column that zooms on ``t >= Ts - zoom_before_ts``;
* a run that stopped early ("left the funnel", "diverged") says so in its legend entry and ends with a cross at
  its stopping time (bar figures: hatched bars);
* torque figures show the report's actuator limit and the peak.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..errors import ConfigError
from ..metrics import RunMetrics
from ..paper import ROLE_COLORS, ROLE_NAMES, SETTINGS, FigureSpec
from ..plotting import Curve, error_figure, figure_grid, torque_figure, tracking_figure, weights_figure
from ..result import SimulationResult


@dataclass(frozen=True)
class FigureOptions:
    """Settings shared by the paper's figures.

    Attributes:
        funnel: the funnel drawn on error figures (``Ts`` [s], ``bounds(t, m)``, ``xi(t, m)``); None: no funnel.
        actuator_limit: the torque limit drawn on torque figures [N m] (the report's parameter; None: not drawn).
        setting: the NNFT setting the figure is drawn for ("paper" or "strong"; named in NNFT figures' titles).
        labels: display label per role (e.g. {"nnft": "NNFT (paper gains)"}); default: :data:`ROLE_NAMES`.
        zoom_before_ts: the zoom column of error figures starts this long before Ts [s].
    """

    funnel: Any = None
    actuator_limit: float | None = None
    setting: str = SETTINGS[0]
    labels: Mapping[str, str] = field(default_factory=dict)
    zoom_before_ts: float = 3.0

    def __post_init__(self) -> None:
        if self.setting not in SETTINGS:
            raise ConfigError(f"setting must be one of {SETTINGS}, got {self.setting!r}")

    def label(self, role: str) -> str:
        return self.labels.get(role, ROLE_NAMES.get(role, role))


def _case_label(role: str, res: SimulationResult) -> str:
    q0 = res.meta.get("settings", {}).get("q0", res.q[0].tolist() if res.t.shape[0] else [])
    return f"{role[:-1].title()} {role[-1]}: q0 = ({', '.join(f'{x:g}' for x in q0)})"


def _curve(role: str, res: SimulationResult, opts: FigureOptions) -> Curve:
    label = opts.labels.get(role) or (_case_label(role, res) if role.startswith("case") else opts.label(role))
    return Curve(res, label, ROLE_COLORS.get(role))


def bar_figure(metrics: Sequence[tuple[str, RunMetrics, str | None]], metric: str, ylabel: str, title: str) -> Figure:
    """Grouped bars of one per-joint metric for several runs (log scale if all positive); runs that stopped early
    are hatched and say so in the legend."""
    fig, axes = figure_grid(1, height=2.9)
    ax = axes[0, 0]
    names = metrics[0][1].names
    k = len(metrics)
    width = 0.8 / k
    x = np.arange(len(names))
    vals_all = []
    for i, (label, rm, color) in enumerate(metrics):
        vals = rm.values(metric)
        vals_all.append(vals)
        lab = label if rm.completed else f"{label} ({rm.status} at t = {rm.status_time:.3g} s)"
        bars = ax.bar(x + (i - (k - 1) / 2) * width, vals, width, label=lab, color=color,
                      hatch=None if rm.completed else "//", edgecolor="k", lw=0.5)
        for b, v in zip(bars, vals, strict=True):
            ax.text(b.get_x() + b.get_width() / 2, b.get_height(), f"{v:.3g}", ha="center", va="bottom",
                    fontsize="x-small", rotation=0)
    flat = np.concatenate(vals_all)
    if np.all(flat[np.isfinite(flat)] > 0) and np.isfinite(flat).any():
        ax.set_yscale("log")
        ax.set_ylim(float(np.nanmin(flat)) / 3, float(np.nanmax(flat)) * 4)
    ax.set_xticks(x, names)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize="small")
    fig.suptitle(title)
    return fig


def draw_figure(spec: FigureSpec, runs: Mapping[str, SimulationResult | RunMetrics], opts: FigureOptions) -> Figure:
    """Draw paper figure ``spec`` from ``runs`` (role -> result, or -> metrics for a bar figure)."""
    missing = [r for r in spec.roles if r not in runs]
    if missing:
        raise ConfigError(f"figure {spec.number} needs the runs of roles {list(spec.roles)}; missing {missing}")
    title = spec.full_title(opts.setting)
    if spec.view == "bars":
        rows = [(opts.label(r), runs[r], ROLE_COLORS.get(r)) for r in spec.roles]
        return bar_figure(rows, spec.metric or "", spec.ylabel or spec.metric or "", title)
    curves = [_curve(r, runs[r], opts) for r in spec.roles]
    if spec.view == "tracking":
        return tracking_figure(curves, title)
    if spec.view == "errors":
        return error_figure(curves, opts.funnel, title, opts.zoom_before_ts)
    if spec.view == "commands":
        return torque_figure(curves[0], title, opts.actuator_limit)
    return weights_figure(curves[0], title)
