"""Matplotlib views of simulation results: the one plotting stack behind ``SimulationResult.plot`` and the report.

Views (each returns a :class:`matplotlib.figure.Figure`):

* :func:`tracking_figure`: q(t) against q_d(t) [rad];
* :func:`error_figure`: e1 = q - q_d [rad] with the funnel: the constraint ``-Y_l(t) < e < Y_u(t)`` for
  ``t >= Ts`` (shaded), and before ``Ts`` the effective bounds ``-Y_l/xi(t) < e < Y_u/xi(t)`` that the barrier
  imposes while xi(t) rises; a per-joint ``Ts`` is drawn per joint; optionally a second column that zooms on
  ``t >= Ts - zoom_before_ts``;
* :func:`torque_figure`: command v and applied torque tau [N m], the peak, optionally an actuator limit;
* :func:`weights_figure`: NN weight column norms and every weight [N m];
* :func:`states_figure`: any controller internal state;
* :func:`states_overlay_figure`: several runs' internal states (the same state labels), one panel per state;
* :func:`overlay`: several runs in one tracking, error, torque or states view (the report's comparison figures
  use it).

Each per-coordinate view draws one panel per coordinate (base, joint1, ..., jointn: any number), or into axes
you pass: one Axes (every selected coordinate in that one panel) or a sequence with one Axes per coordinate.

Each keyword belongs to some views (``funnel``: "errors"; ``limit``: "command"; ``coordinates``: every view but
"states", in plot and in overlay); a keyword given to a view that does not use it is a one-line ConfigError
naming the keywords that view takes (it was silently ignored), and an unknown keyword an
:class:`~spacerobot.errors.UnknownKeywordError`.

The figures are plain :class:`~matplotlib.figure.Figure` objects, not registered with pyplot: nothing here
imports pyplot or changes Matplotlib's backend, so drawing works under any backend (Jupyter inline included), and
figures are freed like any Python object (no "more than 20 figures" warning). Show one in Jupyter by leaving it
as a cell's value; save it with :func:`save_figure` or ``fig.savefig``. Long records are thinned for drawing by a
min/max envelope per pixel-sized bucket, which keeps every peak.

>>> fig = res.plot("errors")                                     # doctest: +SKIP
>>> fig = overlay([res_a, res_b], "errors", labels=["A", "B"])  # doctest: +SKIP

Layer: this module imports nothing of spacerobot but its errors; it reads results by their attributes, so
:mod:`spacerobot.result` can offer ``plot`` without an import cycle.
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ._validate import did_you_mean
from .control.base import controller_label
from .errors import ConfigError, UnknownKeywordError

if TYPE_CHECKING:  # pragma: no cover
    from .result import SimulationResult

KINDS = ("tracking", "errors", "command", "weights", "states")  #: views of SimulationResult.plot
_ALIASES = {"commands": "command", "torque": "command", "torques": "command", "error": "errors"}
OVERLAY_KINDS = ("tracking", "errors", "command", "states")  #: views of overlay
#: the keywords each view of SimulationResult.plot takes, besides ``kind``
PLOT_KEYWORDS = {
    "tracking": ("ax", "coordinates", "title"),
    "errors": ("funnel", "ax", "coordinates", "title"),
    "command": ("limit", "ax", "coordinates", "title"),
    "weights": ("ax", "coordinates", "title"),
    "states": ("ax", "title"),
}
#: the keywords each view of overlay takes, besides ``results`` and ``kind``
OVERLAY_KEYWORDS = {
    "tracking": ("labels", "colors", "title", "ax", "coordinates"),
    "errors": ("labels", "colors", "funnel", "title", "ax", "coordinates", "zoom_before_ts"),
    "command": ("labels", "colors", "limit", "title", "ax", "coordinates"),
    "states": ("labels", "colors", "title", "ax"),
}
#: overlay's "states" draws one panel per state up to this many states, and one panel per run (every state of
#: the run, as ``plot("states")`` draws it) beyond (NN weights: n_nodes x m of them)
MAX_STATE_PANELS = 12
MAX_POINTS = 3000  #: points per drawn line (min/max envelope)
FUNNEL_COLOR = "tab:green"  #: the funnel's bounds after Ts (and its shading)


@dataclass(frozen=True)
class Curve:
    """One run to draw: its result, a legend label and a colour (None: Matplotlib's colour cycle)."""

    result: SimulationResult
    label: str
    color: str | None = None

    @property
    def legend(self) -> str:
        """The label, plus the status and stopping time of a run that stopped early."""
        r = self.result
        if r.ok:
            return self.label
        return f"{self.label}: {r.status} at t = {r.status_time:.3g} s"


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Thin (t, y) to about ``max_points`` points keeping each bucket's min and max (in time order).

    The buckets split the samples into ``max_points // 2`` nearly equal runs; each contributes the first index
    of its minimum and the first index of its maximum (one point if they coincide), exactly as ``np.argmin`` /
    ``np.argmax`` per bucket would, but in a few array passes: 0.17 ms per 30,001-sample line at 3000 points,
    against 4.2 ms for a Python loop over the buckets (the report draws a few hundred lines). A record holding
    NaN takes the per-bucket loop, whose argmin/argmax pick the first NaN, so the result is the same either way.
    """
    n = t.shape[0]
    if n <= max_points:
        return t, y
    buckets = max(1, max_points // 2)
    edges = np.linspace(0, n, buckets + 1).astype(int)
    if np.isnan(y).any():
        return _envelope_loop(t, y, edges)
    starts = edges[:-1]  # n > max_points >= buckets, so every bucket holds at least one sample
    bucket = np.repeat(np.arange(buckets), np.diff(edges))
    first = [_first_hits(y == red.reduceat(y, starts)[bucket], bucket, buckets) for red in (np.minimum, np.maximum)]
    lo, hi = np.minimum(*first), np.maximum(*first)
    idx = np.stack([lo, hi], axis=1)
    keep = np.ones_like(idx, dtype=bool)
    keep[:, 1] = hi != lo
    idx = idx[keep]
    return t[idx], y[idx]


def _first_hits(hit: np.ndarray, bucket: np.ndarray, buckets: int) -> np.ndarray:
    """The first sample index per bucket where ``hit`` holds (every bucket has one)."""
    where = np.flatnonzero(hit)
    firsts = np.flatnonzero(np.diff(bucket[where], prepend=-1))
    if firsts.shape[0] != buckets:  # pragma: no cover - a bucket's own extreme always hits
        raise AssertionError("envelope: a bucket without its extreme")
    return where[firsts]


def _envelope_loop(t: np.ndarray, y: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The per-bucket reference of :func:`envelope` (used for records holding NaN, and by the tests)."""
    ts, ys = [], []
    for a, b in itertools.pairwise(edges):
        if b <= a:
            continue
        seg = y[a:b]
        i, k = int(np.argmin(seg)), int(np.argmax(seg))
        for idx in sorted({i, k}):
            ts.append(t[a + idx])
            ys.append(seg[idx])
    return np.asarray(ts), np.asarray(ys)


def figure_grid(nrows: int, ncols: int = 1, height: float = 2.1, width: float = 7.5) -> tuple[Figure, np.ndarray]:
    """A new (unregistered) Figure with an (nrows, ncols) array of axes sharing x per column; sizes in inches."""
    fig = Figure(figsize=(width if ncols == 1 else width * 1.55, height * nrows + 0.9), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex="col")
    return fig, axes


def save_figure(fig: Figure, directory: str | os.PathLike[str], stem: str, dpi: int = 110) -> dict[str, Path]:
    """Write ``stem.png`` and ``stem.svg`` into ``directory``; returns both paths.

    A figure with a layout engine (constrained layout) is laid out once, at the PNG's dpi, and both files are
    drawn with that layout and no engine (restored afterwards). ``savefig`` with an engine set first draws the
    whole figure once without output for the engine to lay it out; for two files that was two extra draws (the
    second one for the SVG, which kept the PNG's layout anyway), about a quarter of the reproduction's figure
    time. The files are the same bytes as ``savefig`` with the engine writes them (tests/test_figures.py).
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out = {"png": d / f"{stem}.png", "svg": d / f"{stem}.svg"}
    engine = fig.get_layout_engine()
    if engine is None:
        fig.savefig(out["png"], dpi=dpi)
        fig.savefig(out["svg"])
        return out
    dpi0 = fig.dpi
    try:
        fig.set_dpi(dpi)
        if fig.axes:  # what savefig's first, silent draw does for the engine (the first step of Figure.draw)
            with contextlib.suppress(ValueError):  # as Figure.draw: a figure too small to lay out is drawn as is
                engine.execute(fig)
        fig.set_dpi(dpi0)
        with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
            fig.set_layout_engine(None)  # None reads these two settings; both off means "no engine"
        fig.savefig(out["png"], dpi=dpi)
        fig.savefig(out["svg"])
    finally:
        fig.set_dpi(dpi0)
        fig.set_layout_engine(engine)
    return out


# -- keyword checks ----------------------------------------------------------------------------------------------
def check_limit(limit: Any) -> float | None:
    """``limit`` [N m], the actuator limit a torque view draws as ``±limit``: None, or a positive finite number."""
    if limit is None:
        return None
    if isinstance(limit, bool | np.bool_) or not isinstance(limit, int | float | np.integer | np.floating):
        raise ConfigError(f"limit must be a positive number [N m] (the actuator limit drawn as ±limit), got "
                          f"{limit!r}")
    x = float(limit)
    if not (np.isfinite(x) and x > 0):
        raise ConfigError(f"limit must be a positive finite number [N m] (the actuator limit drawn as ±limit), got "
                          f"{limit!r}")
    return x


def _check_keywords(where: str, kind: str, table: dict[str, tuple[str, ...]], given: dict[str, Any],
                    unknown: dict[str, Any]) -> None:
    """One-line errors for an unknown keyword (:class:`UnknownKeywordError`) and for a keyword ``kind`` does not
    use (given: not None), naming the keywords ``kind`` takes and the kinds that take the stray one."""
    every = tuple(dict.fromkeys(k for ks in table.values() for k in ks))
    if unknown:
        names = sorted(unknown)
        raise UnknownKeywordError(f"{where}: unknown keyword(s) {names}{did_you_mean(names, every)}; the keywords "
                                  f"are {['kind', *every]}")
    takes = table[kind]
    stray = [k for k, v in given.items() if v is not None and k not in takes]
    if stray:
        users = {k: [n for n, ks in table.items() if k in ks] for k in stray}
        why = "; ".join(f"{k} is for {' and '.join(map(repr, u))}" for k, u in users.items())
        raise ConfigError(f"{where}: kind {kind!r} does not use {', '.join(stray)} ({why}); {kind!r} takes "
                          f"{', '.join(takes)}")


# -- axes handling -----------------------------------------------------------------------------------------------
def _coordinates(res: SimulationResult, coordinates: Sequence[int | str] | int | str | None) -> list[int]:
    names = res.names
    if coordinates is None:
        return list(range(res.n_dof))
    sel = [coordinates] if isinstance(coordinates, int | str) else list(coordinates)
    out = []
    for c in sel:
        if isinstance(c, str):
            if c not in names:
                raise ConfigError(f"coordinates: unknown coordinate {c!r}; this run has {names}")
            out.append(names.index(c))
        elif isinstance(c, int | np.integer) and not isinstance(c, bool) and -len(names) <= int(c) < len(names):
            out.append(int(c) % len(names))
        else:
            raise ConfigError(f"coordinates: {c!r} is not a coordinate index (0..{len(names) - 1}) or name {names}")
    if not out:
        raise ConfigError("coordinates: select at least one coordinate")
    return out


def _panels(ax: Any, n: int, *, ncols: int = 1, height: float = 2.1) -> tuple[Figure, np.ndarray, bool]:
    """(figure, axes of shape (panels, ncols), one_panel). ``ax``: None (a new figure with ``n`` rows), one Axes
    (everything in it) or a sequence of ``n`` axes."""
    if ax is None:
        fig, axes = figure_grid(n, ncols, height=height)
        return fig, axes, False
    if isinstance(ax, Axes):
        return ax.figure, np.array([[ax]], dtype=object), True
    flat = np.asarray(ax, dtype=object).ravel()
    if flat.size == 1 and isinstance(flat[0], Axes):
        return flat[0].figure, flat.reshape(1, 1), True
    if flat.size != n or not all(isinstance(a, Axes) for a in flat):
        raise ConfigError(f"ax must be one matplotlib Axes or a sequence of {n} axes (one per panel), got "
                          f"{flat.size} object(s)")
    return flat[0].figure, flat.reshape(n, 1), False


def _mark_stop(ax: Axes, c: Curve, y: np.ndarray) -> None:
    r = c.result
    if not r.ok and r.t.shape[0]:
        ax.axvline(r.status_time, color=c.color or "k", ls=":", lw=1.0)
        ax.plot([r.t[-1]], [y[-1]], marker="x", ms=8, mew=2, color=c.color or "k")


def _finish(fig: Figure, axes: np.ndarray, title: str, own_figure: bool, legend_size: str = "small") -> Figure:
    axes[0, 0].legend(loc="upper right", fontsize=legend_size, framealpha=0.85)
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    if own_figure and title:
        fig.suptitle(title)
    return fig


def _label(base: str, name: str, one_panel: bool, several: bool) -> str:
    return f"{name}: {base}" if one_panel and several else base


# -- funnel ---------------------------------------------------------------------------------------------------------
def _per_joint_ts(funnel: Any, m: int) -> np.ndarray:
    """The funnel's Ts per coordinate [s] (a scalar Ts applies to every coordinate)."""
    ts = np.atleast_1d(np.asarray(funnel.Ts, dtype=float))
    if ts.size not in (1, m):
        raise ConfigError(f"funnel.Ts has {ts.size} entries, the run has {m} coordinates")
    return np.broadcast_to(ts, (m,))


def _funnel_arrays(funnel: Any, t: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, hi = funnel.bounds(t, m)
    xi = funnel.xi(t, m) if hasattr(funnel, "xi") else np.ones_like(lo)
    shape = (t.shape[0], m)
    return tuple(np.broadcast_to(np.asarray(a).reshape(t.shape[0], -1), shape) for a in (lo, hi, xi))


def _draw_funnel(ax: Axes, funnel: Any, t: np.ndarray, j: int, m: int, ylim: float, legend: bool) -> None:
    """Coordinate j's funnel on ``ax``: bounds after its Ts (shaded), the effective bounds before it."""
    if t.shape[0] < 2:
        return
    t = np.linspace(float(t[0]), float(t[-1]), min(t.shape[0], 1500))  # smooth curves: a coarse grid suffices
    lo, hi, xi = _funnel_arrays(funnel, t, m)
    Ts = float(_per_joint_ts(funnel, m)[j])
    after = t >= Ts
    before = ~after
    if before.any():
        with np.errstate(divide="ignore", invalid="ignore"):
            elo = np.where(xi[:, j] > 0, lo[:, j] / xi[:, j], np.inf)
            ehi = np.where(xi[:, j] > 0, hi[:, j] / xi[:, j], np.inf)
        cap = 10.0 * ylim
        ax.plot(t[before], -np.minimum(elo, cap)[before], color="0.45", ls="--", lw=0.8,
                label=r"effective bounds $-Y_l/\xi$, $Y_u/\xi$ ($t<T_s$)" if legend else None)
        ax.plot(t[before], np.minimum(ehi, cap)[before], color="0.45", ls="--", lw=0.8)
    if after.any():
        ax.fill_between(t[after], -lo[after, j], hi[after, j], color=FUNNEL_COLOR, alpha=0.18, lw=0,
                        label=r"funnel $-Y_l<e<Y_u$ ($t\geq T_s$)" if legend else None)
        ax.plot(t[after], -lo[after, j], color=FUNNEL_COLOR, lw=0.8)
        ax.plot(t[after], hi[after, j], color=FUNNEL_COLOR, lw=0.8)
    if t[0] <= Ts <= t[-1]:  # a run shorter than Ts: no line past its end (it would stretch the time axis)
        ax.axvline(Ts, color="0.3", lw=0.6, ls="-.")


# -- the views ------------------------------------------------------------------------------------------------------
def tracking_figure(curves: Sequence[Curve], title: str = "", *, ax: Any = None,
                    coordinates: Sequence[int | str] | int | str | None = None) -> Figure:
    """q(t) against q_d(t) [rad], one panel per coordinate (or all in one Axes ``ax``)."""
    ref = curves[0].result
    idx = _coordinates(ref, coordinates)
    fig, axes, one = _panels(ax, len(idx))
    several = len(idx) > 1
    longest = max(curves, key=lambda c: c.result.t[-1]).result
    for k, j in enumerate(idx):
        a = axes[0 if one else k, 0]
        name = ref.names[j]
        a.plot(longest.t, longest.qd[:, j], "k--" if not (one and several) else "--", lw=1.1,
               label=_label("reference $q_d$", name, one, several))
        for c in curves:
            r = c.result
            tt, yy = envelope(r.t, r.q[:, j])
            a.plot(tt, yy, lw=1.2, color=None if one and several else c.color,
                   label=_label(c.legend, name, one, several))
            _mark_stop(a, c, r.q[:, j])
        a.set_ylabel(f"{'angle' if one and several else name + ' angle'} [rad]")
        a.grid(alpha=0.3)
    return _finish(fig, axes, title, ax is None)


def error_figure(curves: Sequence[Curve], funnel: Any = None, title: str = "", zoom_before_ts: float | None = 3.0,
                 *, ax: Any = None, coordinates: Sequence[int | str] | int | str | None = None) -> Figure:
    """e1(t) = q - q_d per coordinate [rad], with the funnel bounds (if ``funnel``), and, in a new figure with a
    funnel, a zoom column on ``t >= max Ts - zoom_before_ts`` [s] (None: no zoom)."""
    ref = curves[0].result
    m = ref.n_dof
    idx = _coordinates(ref, coordinates)
    longest = max(curves, key=lambda c: c.result.t[-1]).result
    t = longest.t
    ts_max = float(np.max(_per_joint_ts(funnel, m))) if funnel is not None else 0.0
    with_zoom = (ax is None and funnel is not None and zoom_before_ts is not None
                 and t[-1] > max(0.0, ts_max - zoom_before_ts))
    fig, axes, one = _panels(ax, len(idx), ncols=2 if with_zoom else 1)
    several = len(idx) > 1
    for k, j in enumerate(idx):
        a = axes[0 if one else k, 0]
        name = ref.names[j]
        emax = max(float(np.max(np.abs(c.result.e[:, j]))) if c.result.t.shape[0] else 0.0 for c in curves)
        full_lim = 1.15 * max(emax, 0.15)
        for c in curves:
            r = c.result
            tt, yy = envelope(r.t, r.e[:, j])
            a.plot(tt, yy, lw=1.1, color=None if one and several else c.color,
                   label=_label(c.legend, name, one, several))
            _mark_stop(a, c, r.e[:, j])
        if funnel is not None:
            _draw_funnel(a, funnel, t, j, m, full_lim, legend=(k == 0))
        if not one or k == 0:
            a.set_ylim(-full_lim, full_lim)
        else:
            lo_, hi_ = a.get_ylim()
            a.set_ylim(min(lo_, -full_lim), max(hi_, full_lim))
        a.set_ylabel(f"{'error' if one and several else name + ' error'} [rad]")
        a.grid(alpha=0.3)
        if with_zoom:
            az = axes[k, 1]
            t0 = max(0.0, ts_max - zoom_before_ts)
            lo, hi, _ = _funnel_arrays(funnel, t, m)
            zlim = 1.6 * float(max(lo[:, j].max(), hi[:, j].max()))
            for c in curves:
                r = c.result
                sel = r.t >= t0
                if sel.any():
                    tt, yy = envelope(r.t[sel], np.clip(r.e[sel, j], -10 * zlim, 10 * zlim))
                    az.plot(tt, yy, lw=1.0, color=c.color)
                    _mark_stop(az, c, np.clip(r.e[:, j], -zlim, zlim))
            _draw_funnel(az, funnel, t[t >= t0], j, m, zlim, legend=False)
            az.set_xlim(t0, t[-1])
            az.set_ylim(-zlim, zlim)
            az.grid(alpha=0.3)
            az.set_ylabel("error [rad] (zoom)")
    if with_zoom:
        axes[0, 1].set_title("zoom on the funnel", fontsize="small")
    return _finish(fig, axes, title, ax is None, "x-small")


def torque_figure(curve: Curve, title: str = "", limit: float | None = None, *, ax: Any = None,
                  coordinates: Sequence[int | str] | int | str | None = None) -> Figure:
    """Command v and applied torque tau (after the dead zone) per coordinate [N m], the peak |tau|, and the
    actuator limit ``limit`` [N m] if given."""
    limit = check_limit(limit)
    r = curve.result
    idx = _coordinates(r, coordinates)
    fig, axes, one = _panels(ax, len(idx))
    several = len(idx) > 1
    for k, j in enumerate(idx):
        a = axes[0 if one else k, 0]
        name = r.names[j]
        tt, vv = envelope(r.t, r.v[:, j])
        a.plot(tt, vv, lw=0.7, color=None if one and several else "0.55",
               label=_label("command $v$ (before the dead zone)", name, one, several))
        tt, yy = envelope(r.t, r.tau[:, j])
        a.plot(tt, yy, lw=1.1, color=None if one and several else curve.color,
               label=_label(f"applied torque $\\tau$ ({curve.legend})", name, one, several))
        _mark_stop(a, curve, r.tau[:, j])
        if limit is not None and (k == 0 or not one):
            a.axhline(limit, color="r", ls="--", lw=0.9, label=f"actuator limit ±{limit:g} N·m")
            a.axhline(-limit, color="r", ls="--", lw=0.9)
        peak = float(np.max(np.abs(r.tau[:, j]))) if r.t.shape[0] else float("nan")
        a.text(0.01, 0.95 - (0.08 * k if one else 0.0), f"{name + ': ' if one and several else ''}peak |τ| = "
               f"{peak:.4g} N·m", transform=a.transAxes, va="top", fontsize="small",
               bbox={"facecolor": "white", "alpha": 0.7, "lw": 0})
        a.set_ylabel(f"{'torque' if one and several else name + ' torque'} [N·m]")
        a.grid(alpha=0.3)
    return _finish(fig, axes, title, ax is None, "x-small")


def torques_figure(curves: Sequence[Curve], title: str = "", limit: float | None = None, *, ax: Any = None,
                   coordinates: Sequence[int | str] | int | str | None = None) -> Figure:
    """Several runs' applied torques tau (solid) and commands v (thin, the same colour) per coordinate [N m], each
    run's peak |tau|, and the actuator limit ``limit`` [N m] if given (:func:`overlay`'s "command" view)."""
    limit = check_limit(limit)
    ref = curves[0].result
    idx = _coordinates(ref, coordinates)
    fig, axes, one = _panels(ax, len(idx))
    several = len(idx) > 1
    peaks: list[str] = []
    for k, j in enumerate(idx):
        a = axes[0 if one else k, 0]
        name = ref.names[j]
        if not one:
            peaks = []
        for i, c in enumerate(curves):
            r = c.result
            color = c.color if c.color is not None else f"C{(k * len(curves) + i if one and several else i) % 10}"
            tt, vv = envelope(r.t, r.v[:, j])
            a.plot(tt, vv, lw=0.6, color=color, alpha=0.45)
            tt, yy = envelope(r.t, r.tau[:, j])
            a.plot(tt, yy, lw=1.1, color=color, label=_label(f"{c.legend}: $\\tau$ (thin: $v$)", name, one, several))
            _mark_stop(a, Curve(r, c.label, color), r.tau[:, j])
            peak = float(np.max(np.abs(r.tau[:, j]))) if r.t.shape[0] else float("nan")
            peaks.append(f"{name + ' ' if one and several else ''}{c.label}: {peak:.4g}")
        if limit is not None and (k == 0 or not one):
            a.axhline(limit, color="r", ls="--", lw=0.9, label=f"actuator limit ±{limit:g} N·m")
            a.axhline(-limit, color="r", ls="--", lw=0.9)
        if not one or k == len(idx) - 1:
            a.text(0.01, 0.95, "peak |τ| [N·m]\n" + "\n".join(peaks), transform=a.transAxes, va="top",
                   fontsize="x-small", bbox={"facecolor": "white", "alpha": 0.7, "lw": 0})
        a.set_ylabel(f"{'torque' if one and several else name + ' torque'} [N·m]")
        a.grid(alpha=0.3)
    return _finish(fig, axes, title, ax is None, "x-small")


def weights_figure(curve: Curve, title: str = "", *, ax: Any = None,
                   coordinates: Sequence[int | str] | int | str | None = None) -> Figure:
    """NN weight norms |W_i|(t) per joint column, and every weight W[node, joint] [N m] (S(Z) is dimensionless).

    ``ax``: None, one Axes (the norms only) or two axes (norms, weights). ``coordinates``: the columns to draw
    (by index or name, as for the other views; default all).
    """
    r = curve.result
    idx = _coordinates(r, coordinates)
    W = r.weights()
    fig, axes, one = _panels(ax, 2, height=2.6)
    if W is None:
        for a in axes[:, 0]:
            a.text(0.5, 0.5, "this run has no neural-network weights", ha="center", va="center",
                   transform=a.transAxes)
        if ax is None and title:
            fig.suptitle(title)
        return fig
    names = r.names
    norms = np.sqrt(np.sum(W * W, axis=1))
    for j in idx:
        tt, yy = envelope(r.t, norms[:, j])
        axes[0, 0].plot(tt, yy, lw=1.3, label=f"$|W_{{{names[j]}}}|$")
        if one:
            continue
        for a_ in range(W.shape[1]):
            tt, yy = envelope(r.t, W[:, a_, j])
            axes[1, 0].plot(tt, yy, lw=0.7, color=f"C{j}", alpha=0.8,
                            label=f"$W_{{\\cdot,{names[j]}}}$ ({W.shape[1]} nodes)" if a_ == 0 else None)
    for a in axes[:, 0]:
        _mark_stop(a, curve, np.zeros(r.t.shape[0]))
        a.grid(alpha=0.3)
    axes[0, 0].set_ylabel("column norm $|W_i|$ [N·m]")
    if not one:
        axes[1, 0].set_ylabel("weights $W_{ji}$ [N·m]")
        axes[1, 0].legend(loc="upper right", fontsize="x-small")
    if not r.ok:
        axes[0, 0].set_title(curve.legend, fontsize="small", color="r")
    return _finish(fig, axes, title, ax is None)


def states_figure(curve: Curve, title: str = "", *, ax: Any = None) -> Figure:
    """The controller's internal state z(t) (e.g. NN weights) in one panel [units of the controller's state]."""
    r = curve.result
    fig, axes, _ = _panels(ax, 1)
    a = axes[0, 0]
    if r.z.shape[1] == 0:
        a.text(0.5, 0.5, "this controller has no internal state", ha="center", va="center", transform=a.transAxes)
    else:
        labels = r.state_labels or tuple(f"z{i}" for i in range(r.z.shape[1]))
        for i in range(r.z.shape[1]):
            tt, yy = envelope(r.t, r.z[:, i])
            a.plot(tt, yy, lw=0.8, label=labels[i] if r.z.shape[1] <= 12 else None)
        _mark_stop(a, curve, r.z[:, 0])
    a.set_ylabel("internal state [controller units]")
    a.set_xlabel("time [s]")
    a.grid(alpha=0.3)
    if r.z.shape[1] and r.z.shape[1] <= 12:
        a.legend(loc="upper right", fontsize="x-small")
    if ax is None and title:
        fig.suptitle(title)
    return fig


def states_overlay_figure(curves: Sequence[Curve], title: str = "", *, ax: Any = None) -> Figure:
    """Several runs' internal states z(t) [units of the controller's state] (:func:`overlay`'s "states" view).

    The runs must label their states alike (a one-line ConfigError otherwise). Up to :data:`MAX_STATE_PANELS`
    states: one panel per state, every run in its colour; beyond: one panel per run with all its states, as
    ``plot("states")`` draws them. ``ax``: None, one Axes (every line in it) or a sequence of one Axes per panel.
    """
    results = [c.result for c in curves]
    labels = [r.state_labels or tuple(f"z{i}" for i in range(r.z.shape[1])) for r in results]
    differ = next((i for i, lab in enumerate(labels) if lab != labels[0]), None)
    if differ is not None:
        raise ConfigError(f"overlay: kind 'states' needs runs whose controller states have the same labels; run 1 "
                          f"has {_short_labels(labels[0])}, run {differ + 1} {_short_labels(labels[differ])}")
    names, nz = labels[0], len(labels[0])
    colors = [c.color if c.color is not None else f"C{i % 10}" for i, c in enumerate(curves)]
    if nz == 0:
        fig, axes, _ = _panels(ax, 1)
        axes[0, 0].text(0.5, 0.5, "these runs' controllers have no internal state", ha="center", va="center",
                        transform=axes[0, 0].transAxes)
        if ax is None and title:
            fig.suptitle(title)
        return fig
    per_state = nz <= MAX_STATE_PANELS
    fig, axes, one = _panels(ax, nz if per_state else len(curves))
    several = (nz if per_state else len(curves)) > 1
    for i, (c, color) in enumerate(zip(curves, colors, strict=True)):
        r = c.result
        for k in range(nz):
            panel = 0 if one else (k if per_state else i)
            a = axes[panel, 0]
            tt, yy = envelope(r.t, r.z[:, k])
            if per_state:
                lab = _label(c.legend, names[k], one, several)
                line_color = None if one and several else color
            else:  # one legend entry per run
                lab = c.legend if k == 0 else None
                line_color = color
            a.plot(tt, yy, lw=1.1 if per_state else 0.7, color=line_color, label=lab)
            if per_state or k == 0:
                _mark_stop(a, Curve(r, c.label, color), r.z[:, k])
    for k in range(axes.shape[0]):
        a = axes[k, 0]
        if one:
            a.set_ylabel("internal state [controller units]")
        elif per_state:
            a.set_ylabel(names[k])
        else:
            a.set_ylabel(f"{curves[k].label}: {nz} states")
        a.grid(alpha=0.3)
        if not per_state and not one and k:
            a.legend(loc="upper right", fontsize="x-small")
    return _finish(fig, axes, title, ax is None, "x-small")


def _short_labels(labels: Sequence[str]) -> str:
    """``labels`` as a list for a one-line message, the middle elided past 6 entries."""
    labels = list(labels)
    if len(labels) <= 6:
        return str(labels)
    return f"[{', '.join(map(repr, labels[:3]))}, ..., {', '.join(map(repr, labels[-2:]))}] ({len(labels)})"


# -- entry points -------------------------------------------------------------------------------------------------
def _resolve_funnel(funnel: Any, results: Sequence[SimulationResult]) -> Any:
    """None: the first result's controller funnel (or none); False: none; anything else: that funnel."""
    if funnel is False:
        return None
    if funnel is None:
        return next((r.funnel for r in results if r.funnel is not None), None)
    return funnel


def _controller(res: SimulationResult) -> str:
    """The run's controller label (its class's ``label``; "" if the result does not say)."""
    name = str(res.meta.get("controller", {}).get("type", ""))
    return controller_label(name) if name else ""


def overlay(results: Sequence[SimulationResult], kind: str = "errors", *, labels: Sequence[str] | None = None,
            colors: Sequence[str | None] | None = None, funnel: Any = None, title: str | None = None,
            ax: Any = None, coordinates: Sequence[int | str] | int | str | None = None,
            zoom_before_ts: float | None = None, limit: float | None = None, **unknown: Any) -> Figure:
    """Several runs in one view: ``kind`` = "tracking", "errors" or "command" (the applied torques tau and the
    commands v, thin, in each run's colour, with each run's peak |tau|), one panel per coordinate; or "states"
    (the controllers' internal states z, :func:`states_overlay_figure`: one panel per state, or per run past
    :data:`MAX_STATE_PANELS` states; the runs must label their states alike, a one-line ConfigError otherwise).

    Args:
        results: the runs (same number of coordinates).
        labels: legend label per run (default: controller type and index).
        colors: a colour per run (default: Matplotlib's cycle).
        funnel: the funnel drawn on "errors": None = the first run's controller funnel, False = none.
        title: the figure's title (default: the kind).
        ax, coordinates: as for the single-run views.
        zoom_before_ts: a zoom column on ``t >= Ts - zoom_before_ts`` [s] next to the errors (None: none).
        limit: for "command": an actuator limit to draw [N m] (a positive number).

    A keyword the kind does not use (``funnel`` or ``zoom_before_ts`` on "tracking", ``limit`` on "errors", ...)
    is a ConfigError (:data:`OVERLAY_KEYWORDS`), an unknown keyword an UnknownKeywordError.
    """
    results = list(results)
    if not results:
        raise ConfigError("overlay: give at least one result")
    kind = _ALIASES.get(kind, kind)
    if kind not in OVERLAY_KINDS:
        raise ConfigError(f"overlay: kind must be one of {OVERLAY_KINDS}, got {kind!r}")
    _check_keywords("overlay", kind, OVERLAY_KEYWORDS, {
        "labels": labels, "colors": colors, "funnel": funnel, "title": title, "ax": ax, "coordinates": coordinates,
        "zoom_before_ts": zoom_before_ts, "limit": limit}, unknown)
    if len({r.n_dof for r in results}) != 1:
        raise ConfigError(f"overlay: the runs have different numbers of coordinates {[r.n_dof for r in results]}")
    labels = list(labels) if labels is not None else [f"{_controller(r) or 'run'} #{i + 1}"
                                                     for i, r in enumerate(results)]
    colors = list(colors) if colors is not None else [None] * len(results)
    if len(labels) != len(results) or len(colors) != len(results):
        raise ConfigError(f"overlay: {len(results)} results need as many labels and colors, got {len(labels)} "
                          f"and {len(colors)}")
    curves = [Curve(r, lab, col) for r, lab, col in zip(results, labels, colors, strict=True)]
    ttl = kind if title is None else title
    if kind == "tracking":
        return tracking_figure(curves, ttl, ax=ax, coordinates=coordinates)
    if kind == "command":
        return torques_figure(curves, ttl, limit, ax=ax, coordinates=coordinates)
    if kind == "states":
        return states_overlay_figure(curves, ttl, ax=ax)
    return error_figure(curves, _resolve_funnel(funnel, results), ttl, zoom_before_ts, ax=ax,
                        coordinates=coordinates)


def plot_result(res: SimulationResult, kind: str = "tracking", *, funnel: Any = None, ax: Any = None,
                coordinates: Sequence[int | str] | int | str | None = None, title: str | None = None,
                limit: float | None = None, **unknown: Any) -> Figure:
    """One view of one run (see :meth:`spacerobot.result.SimulationResult.plot`).

    A keyword the kind does not use (:data:`PLOT_KEYWORDS`: ``limit`` on "tracking", ``funnel`` on "command",
    ``coordinates`` on "states", ...) is a one-line ConfigError naming the keywords the kind takes; an unknown
    keyword is an UnknownKeywordError listing the valid ones.
    """
    kind = _ALIASES.get(kind, kind)
    if kind not in KINDS:
        raise ConfigError(f"kind must be one of {KINDS}, got {kind!r}")
    _check_keywords("plot", kind, PLOT_KEYWORDS, {"funnel": funnel, "ax": ax, "coordinates": coordinates,
                                                  "title": title, "limit": limit}, unknown)
    ctrl = _controller(res)
    curve = Curve(res, ctrl or "run")
    ttl = f"{ctrl} {kind}".strip() if title is None else title
    if kind == "tracking":
        return tracking_figure([curve], ttl, ax=ax, coordinates=coordinates)
    if kind == "errors":
        return error_figure([curve], _resolve_funnel(funnel, [res]), ttl, None, ax=ax, coordinates=coordinates)
    if kind == "command":
        return torque_figure(curve, ttl, limit, ax=ax, coordinates=coordinates)
    if kind == "weights":
        return weights_figure(curve, ttl, ax=ax, coordinates=coordinates)
    return states_figure(curve, ttl, ax=ax)
