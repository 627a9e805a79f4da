"""The paper's Figures 5-22, one function each, drawn from simulation results (and, for 18-19, their metrics).

Every function returns a matplotlib Figure; :func:`save_figure` writes it as PNG and SVG. Conventions:

* time in s, angles and errors in rad, torques in N m, on every axis label;
* error plots show the funnel: the constraint ``-Y_l(t) < e < Y_u(t)`` for ``t >= Ts`` (shaded), and before
  ``Ts`` the effective bounds ``-Y_l/xi(t) < e < Y_u/xi(t)`` that the barrier imposes while xi(t) rises (eta is
  finite iff ``-Y_l < xi e < Y_u``). Controllers without a funnel are drawn against the paper's funnel;
* each error figure has a second column that zooms on ``t >= Ts - 3 s`` where the funnel is narrow;
* a run that stopped early ("left the funnel", "diverged") says so in its legend entry and ends with a cross
  at its stopping time;
* long records are thinned for drawing by a min/max envelope per pixel-sized bucket, which keeps every peak.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..metrics import RunMetrics, weight_columns
from ..result import SimulationResult

COLORS = {"mbft": "tab:blue", "nnft": "tab:orange", "pd": "tab:green", "smc": "tab:red", "pnn": "tab:purple",
          "case1": "tab:orange", "case2": "tab:cyan", "case3": "tab:brown"}
MAX_POINTS = 3000  #: points per drawn line (min/max envelope)


def _mpl():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "svg", "pdf", "cairo"):
        matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


@dataclass(frozen=True)
class FigureOptions:
    """Settings shared by the figure functions.

    Attributes:
        funnel: the funnel drawn on error plots (``Ts`` [s], ``bounds(t, m)``, ``xi(t, m)``); None: no funnel.
        actuator_limit: the torque limit drawn on torque plots [N m] (the report's parameter; None: not drawn).
        setting: a short note appended to titles (e.g. "NNFT: paper gains").
        labels: display label per role (e.g. {"nnft": "NNFT (paper gains)"}).
        zoom_before_ts: the zoom column starts this long before Ts [s].
    """

    funnel: Any = None
    actuator_limit: float | None = None
    setting: str = ""
    labels: Mapping[str, str] = field(default_factory=dict)
    zoom_before_ts: float = 3.0


@dataclass(frozen=True)
class Curve:
    """One run to draw: its result, a legend label and a colour."""

    result: SimulationResult
    label: str
    color: str | None = None

    @property
    def legend(self) -> str:
        r = self.result
        if r.ok:
            return self.label
        return f"{self.label}: {r.status} at t = {r.status_time:.3g} s"


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Thin (t, y) to about ``max_points`` points keeping each bucket's min and max (in time order)."""
    n = t.shape[0]
    if n <= max_points:
        return t, y
    buckets = max(1, max_points // 2)
    edges = np.linspace(0, n, buckets + 1).astype(int)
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


def _title(base: str, opts: FigureOptions) -> str:
    return f"{base} ({opts.setting})" if opts.setting else base


def _mark_stop(ax: Any, c: Curve, y: np.ndarray) -> None:
    r = c.result
    if not r.ok and r.t.shape[0]:
        ax.axvline(r.status_time, color=c.color or "k", ls=":", lw=1.0)
        ax.plot([r.t[-1]], [y[-1]], marker="x", ms=8, mew=2, color=c.color or "k")


def _grid(nrows: int, ncols: int = 1, height: float = 2.1, width: float = 7.5):
    plt = _mpl()
    fig, axes = plt.subplots(nrows, ncols, figsize=(width if ncols == 1 else width * 1.55, height * nrows + 0.9),
                             squeeze=False, layout="constrained", sharex="col")
    return fig, axes


def _names(res: SimulationResult) -> list[str]:
    return res.names


# -- generic views ---------------------------------------------------------------------------------------------
def tracking_figure(curves: Sequence[Curve], title: str) -> Any:
    """q(t) against q_d(t), one row per coordinate [rad]."""
    ref = curves[0].result
    m = ref.n_dof
    fig, axes = _grid(m)
    longest = max(curves, key=lambda c: c.result.t[-1]).result
    for j in range(m):
        ax = axes[j, 0]
        ax.plot(longest.t, longest.qd[:, j], "k--", lw=1.1, label="reference $q_d$")
        for c in curves:
            r = c.result
            tt, yy = envelope(r.t, r.q[:, j])
            ax.plot(tt, yy, lw=1.2, color=c.color, label=c.legend)
            _mark_stop(ax, c, r.q[:, j])
        ax.set_ylabel(f"{_names(ref)[j]} angle [rad]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize="small", framealpha=0.85)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def _funnel_arrays(funnel: Any, t: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, hi = funnel.bounds(t, m)
    xi = funnel.xi(t, m) if hasattr(funnel, "xi") else np.ones_like(lo)
    lo = np.asarray(lo).reshape(t.shape[0], -1)
    hi = np.asarray(hi).reshape(t.shape[0], -1)
    xi = np.asarray(xi).reshape(t.shape[0], -1)
    return (np.broadcast_to(lo, (t.shape[0], m)), np.broadcast_to(hi, (t.shape[0], m)),
            np.broadcast_to(xi, (t.shape[0], m)))


def _draw_funnel(ax: Any, funnel: Any, t: np.ndarray, j: int, m: int, ylim: float, legend: bool) -> None:
    if t.shape[0] < 2:
        return
    t = np.linspace(float(t[0]), float(t[-1]), min(t.shape[0], 1500))  # smooth curves: a coarse grid suffices
    lo, hi, xi = _funnel_arrays(funnel, t, m)
    Ts = float(np.broadcast_to(np.atleast_1d(np.asarray(funnel.Ts, dtype=float)), (m,))[j])
    after = t >= Ts
    before = ~after
    if before.any():
        with np.errstate(divide="ignore", invalid="ignore"):
            elo = np.where(xi[:, j] > 0, lo[:, j] / xi[:, j], np.inf)
            ehi = np.where(xi[:, j] > 0, hi[:, j] / xi[:, j], np.inf)
        cap = 10.0 * ylim
        elo = np.minimum(elo, cap)
        ehi = np.minimum(ehi, cap)
        ax.plot(t[before], -elo[before], color="0.45", ls="--", lw=0.8,
                label=r"effective bounds $-Y_l/\xi$, $Y_u/\xi$ ($t<T_s$)" if legend else None)
        ax.plot(t[before], ehi[before], color="0.45", ls="--", lw=0.8)
    if after.any():
        ax.fill_between(t[after], -lo[after, j], hi[after, j], color="tab:green", alpha=0.18, lw=0,
                        label=r"funnel $-Y_l<e<Y_u$ ($t\geq T_s$)" if legend else None)
        ax.plot(t[after], -lo[after, j], color="tab:green", lw=0.8)
        ax.plot(t[after], hi[after, j], color="tab:green", lw=0.8)
    ax.axvline(Ts, color="0.3", lw=0.6, ls="-.")


def error_figure(curves: Sequence[Curve], funnel: Any, title: str, zoom_before_ts: float = 3.0) -> Any:
    """e1(t) = q - q_d per coordinate [rad], the funnel bounds, and a zoom on t >= Ts - zoom_before_ts."""
    ref = curves[0].result
    m = ref.n_dof
    longest = max(curves, key=lambda c: c.result.t[-1]).result
    t = longest.t
    with_zoom = funnel is not None and \
        t[-1] > max(0.0, float(np.max(np.atleast_1d(np.asarray(funnel.Ts, dtype=float)))) - zoom_before_ts)
    fig, axes = _grid(m, 2 if with_zoom else 1)
    for j in range(m):
        ax = axes[j, 0]
        emax = max(float(np.max(np.abs(c.result.e[:, j]))) for c in curves)
        full_lim = 1.15 * max(emax, 0.15)
        for c in curves:
            r = c.result
            tt, yy = envelope(r.t, r.e[:, j])
            ax.plot(tt, yy, lw=1.1, color=c.color, label=c.legend)
            _mark_stop(ax, c, r.e[:, j])
        if funnel is not None:
            _draw_funnel(ax, funnel, t, j, m, full_lim, legend=(j == 0))
        ax.set_ylim(-full_lim, full_lim)
        ax.set_ylabel(f"{_names(ref)[j]} error [rad]")
        ax.grid(alpha=0.3)
        if with_zoom:
            az = axes[j, 1]
            Ts = float(np.max(np.atleast_1d(np.asarray(funnel.Ts, dtype=float))))
            t0 = max(0.0, Ts - zoom_before_ts)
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
    axes[0, 0].legend(loc="upper right", fontsize="x-small", framealpha=0.85)
    axes[-1, 0].set_xlabel("time [s]")
    if with_zoom:
        axes[-1, 1].set_xlabel("time [s]")
        axes[0, 1].set_title("zoom on the funnel", fontsize="small")
    fig.suptitle(title)
    return fig


def torque_figure(curve: Curve, title: str, limit: float | None) -> Any:
    """Applied torque tau (after the dead zone) and command v per coordinate [N m], with the actuator limit."""
    r = curve.result
    m = r.n_dof
    fig, axes = _grid(m)
    for j in range(m):
        ax = axes[j, 0]
        tt, vv = envelope(r.t, r.v[:, j])
        ax.plot(tt, vv, lw=0.7, color="0.55", label="command $v$ (before the dead zone)")
        tt, yy = envelope(r.t, r.tau[:, j])
        ax.plot(tt, yy, lw=1.1, color=curve.color, label=f"applied torque $\\tau$ ({curve.legend})")
        _mark_stop(ax, curve, r.tau[:, j])
        if limit is not None:
            ax.axhline(limit, color="r", ls="--", lw=0.9, label=f"actuator limit ±{limit:g} N·m")
            ax.axhline(-limit, color="r", ls="--", lw=0.9)
        peak = float(np.max(np.abs(r.tau[:, j])))
        ax.text(0.01, 0.95, f"peak |τ| = {peak:.4g} N·m", transform=ax.transAxes, va="top", fontsize="small",
                bbox={"facecolor": "white", "alpha": 0.7, "lw": 0})
        ax.set_ylabel(f"{_names(r)[j]} torque [N·m]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize="x-small", framealpha=0.85)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def weights_figure(curve: Curve, title: str) -> Any:
    """NN weight norms |W_i|(t) per joint column, and every weight W[node, joint] [N m] (S(Z) is dimensionless)."""
    r = curve.result
    W = weight_columns(r)
    fig, axes = _grid(2, height=2.6)
    if W is None:
        for ax in axes[:, 0]:
            ax.text(0.5, 0.5, "this run has no neural-network weights", ha="center", va="center",
                    transform=ax.transAxes)
        fig.suptitle(title)
        return fig
    names = _names(r)
    norms = np.sqrt(np.sum(W * W, axis=1))
    for j in range(W.shape[2]):
        tt, yy = envelope(r.t, norms[:, j])
        axes[0, 0].plot(tt, yy, lw=1.3, label=f"$|W_{{{names[j]}}}|$")
        for a in range(W.shape[1]):
            tt, yy = envelope(r.t, W[:, a, j])
            axes[1, 0].plot(tt, yy, lw=0.7, color=f"C{j}", alpha=0.8,
                            label=f"$W_{{\\cdot,{names[j]}}}$ ({W.shape[1]} nodes)" if a == 0 else None)
    for ax in axes[:, 0]:
        _mark_stop(ax, curve, np.zeros(r.t.shape[0]))
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("column norm $|W_i|$ [N·m]")
    axes[1, 0].set_ylabel("weights $W_{ji}$ [N·m]")
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[1, 0].legend(loc="upper right", fontsize="x-small")
    axes[-1, 0].set_xlabel("time [s]")
    if not r.ok:
        axes[0, 0].set_title(curve.legend, fontsize="small", color="r")
    fig.suptitle(title)
    return fig


def bar_figure(metrics: Sequence[tuple[str, RunMetrics, str | None]], metric: str, ylabel: str, title: str) -> Any:
    """Grouped bars of one per-joint metric for several runs (log scale); runs that stopped early are hatched."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(7.5, 3.8), layout="constrained")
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
        hi = float(np.nanmax(flat))
        lo = float(np.nanmin(flat))
        ax.set_ylim(lo / 3, hi * 4)
    ax.set_xticks(x, names)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize="small")
    fig.suptitle(title)
    return fig


# -- the paper's figures ------------------------------------------------------------------------------------------
def _c(res: SimulationResult, role: str, opts: FigureOptions, default: str, color_key: str | None = None) -> Curve:
    return Curve(res, opts.labels.get(role, default), COLORS.get(color_key or role))


def fig05_mbft_tracking(mbft: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 5: MBFT control tracking performance."""
    return tracking_figure([_c(mbft, "mbft", opts, "MBFT")], "Fig. 5: MBFT tracking")


def fig06_mbft_errors(mbft: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 6: MBFT control tracking errors."""
    return error_figure([_c(mbft, "mbft", opts, "MBFT")], opts.funnel, "Fig. 6: MBFT tracking errors",
                        opts.zoom_before_ts)


def fig07_nnft_tracking(nnft: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 7: NNFT control tracking performance."""
    return tracking_figure([_c(nnft, "nnft", opts, "NNFT")], _title("Fig. 7: NNFT tracking", opts))


def fig08_nnft_errors(nnft: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 8: NNFT control tracking errors."""
    return error_figure([_c(nnft, "nnft", opts, "NNFT")], opts.funnel, _title("Fig. 8: NNFT tracking errors", opts),
                        opts.zoom_before_ts)


def fig09_nnft_vs_mbft_errors(nnft: SimulationResult, mbft: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 9: NNFT and MBFT control errors."""
    return error_figure([_c(mbft, "mbft", opts, "MBFT"), _c(nnft, "nnft", opts, "NNFT")], opts.funnel,
                        _title("Fig. 9: NNFT and MBFT errors", opts), opts.zoom_before_ts)


def fig10_nnft_weights(nnft: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 10: neural-network weights of the NNFT controller."""
    return weights_figure(_c(nnft, "nnft", opts, "NNFT"), _title("Fig. 10: NNFT network weights", opts))


def _cases(case1: SimulationResult, case2: SimulationResult, case3: SimulationResult,
           opts: FigureOptions) -> list[Curve]:
    out = []
    for role, res in (("case1", case1), ("case2", case2), ("case3", case3)):
        q0 = res.meta.get("settings", {}).get("q0", res.q[0].tolist())
        default = f"{role[:-1].title()} {role[-1]}: q0 = ({', '.join(f'{x:g}' for x in q0)})"
        out.append(_c(res, role, opts, default))
    return out


def fig11_nnft_initial_conditions_tracking(case1: SimulationResult, case2: SimulationResult,
                                           case3: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 11: NNFT tracking with different initial values."""
    return tracking_figure(_cases(case1, case2, case3, opts),
                           _title("Fig. 11: NNFT tracking, three initial conditions", opts))


def fig12_nnft_initial_conditions_errors(case1: SimulationResult, case2: SimulationResult,
                                         case3: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 12: NNFT tracking errors with different initial values."""
    return error_figure(_cases(case1, case2, case3, opts), opts.funnel,
                        _title("Fig. 12: NNFT errors, three initial conditions", opts), opts.zoom_before_ts)


def fig13_tracking_pd_smc_nnft(nnft: SimulationResult, pd: SimulationResult, smc: SimulationResult, *,
                               opts: FigureOptions) -> Any:
    """Figure 13: tracking of NNFT against PD and SMC."""
    return tracking_figure([_c(pd, "pd", opts, "PD"), _c(smc, "smc", opts, "SMC"), _c(nnft, "nnft", opts, "NNFT")],
                           _title("Fig. 13: tracking, NNFT against PD and SMC", opts))


def fig14_errors_pd_smc_nnft(nnft: SimulationResult, pd: SimulationResult, smc: SimulationResult, *,
                             opts: FigureOptions) -> Any:
    """Figure 14: tracking errors of NNFT against PD and SMC (the paper's funnel drawn for reference)."""
    return error_figure([_c(pd, "pd", opts, "PD"), _c(smc, "smc", opts, "SMC"), _c(nnft, "nnft", opts, "NNFT")],
                        opts.funnel, _title("Fig. 14: errors, NNFT against PD and SMC", opts), opts.zoom_before_ts)


def fig15_pd_input(pd: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 15: control input of PD."""
    return torque_figure(_c(pd, "pd", opts, "PD"), "Fig. 15: PD control input", opts.actuator_limit)


def fig16_smc_input(smc: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 16: control input of SMC."""
    return torque_figure(_c(smc, "smc", opts, "SMC"), "Fig. 16: SMC control input", opts.actuator_limit)


def fig17_nnft_input(nnft: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 17: control input of NNFT."""
    return torque_figure(_c(nnft, "nnft", opts, "NNFT"), _title("Fig. 17: NNFT control input", opts),
                         opts.actuator_limit)


def fig18_variance_pd_smc_nnft(nnft: RunMetrics, pd: RunMetrics, smc: RunMetrics, *, opts: FigureOptions) -> Any:
    """Figure 18: variance of the tracking error, NNFT against PD and SMC."""
    rows = [(opts.labels.get("nnft", "NNFT"), nnft, COLORS["nnft"]), (opts.labels.get("pd", "PD"), pd, COLORS["pd"]),
            (opts.labels.get("smc", "SMC"), smc, COLORS["smc"])]
    return bar_figure(rows, "variance", "error variance over the run [rad²]",
                      _title("Fig. 18: error variance", opts))


def fig19_rmse_pd_smc_nnft(nnft: RunMetrics, pd: RunMetrics, smc: RunMetrics, *, opts: FigureOptions) -> Any:
    """Figure 19: RMSE of the tracking error, NNFT against PD and SMC."""
    rows = [(opts.labels.get("nnft", "NNFT"), nnft, COLORS["nnft"]), (opts.labels.get("pd", "PD"), pd, COLORS["pd"]),
            (opts.labels.get("smc", "SMC"), smc, COLORS["smc"])]
    return bar_figure(rows, "rmse", "RMSE of the error over the run [rad]", _title("Fig. 19: error RMSE", opts))


def fig20_pnn_tracking(pnn: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 20: PNN control tracking performance."""
    return tracking_figure([_c(pnn, "pnn", opts, "PNN")], "Fig. 20: PNN tracking")


def fig21_nnft_vs_pnn_errors(nnft: SimulationResult, pnn: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 21: NNFT and PNN control errors."""
    return error_figure([_c(pnn, "pnn", opts, "PNN"), _c(nnft, "nnft", opts, "NNFT")], opts.funnel,
                        _title("Fig. 21: NNFT and PNN errors", opts), opts.zoom_before_ts)


def fig22_pnn_input(pnn: SimulationResult, *, opts: FigureOptions) -> Any:
    """Figure 22: control input of PNN."""
    return torque_figure(_c(pnn, "pnn", opts, "PNN"), "Fig. 22: PNN control input", opts.actuator_limit)


#: paper figure number -> drawing function
FIGURE_FUNCTIONS = {
    5: fig05_mbft_tracking,
    6: fig06_mbft_errors,
    7: fig07_nnft_tracking,
    8: fig08_nnft_errors,
    9: fig09_nnft_vs_mbft_errors,
    10: fig10_nnft_weights,
    11: fig11_nnft_initial_conditions_tracking,
    12: fig12_nnft_initial_conditions_errors,
    13: fig13_tracking_pd_smc_nnft,
    14: fig14_errors_pd_smc_nnft,
    15: fig15_pd_input,
    16: fig16_smc_input,
    17: fig17_nnft_input,
    18: fig18_variance_pd_smc_nnft,
    19: fig19_rmse_pd_smc_nnft,
    20: fig20_pnn_tracking,
    21: fig21_nnft_vs_pnn_errors,
    22: fig22_pnn_input,
}


def save_figure(fig: Any, directory: str | os.PathLike[str], stem: str, dpi: int = 110) -> dict[str, Path]:
    """Write ``stem.png`` and ``stem.svg`` into ``directory`` and close the figure; returns both paths."""
    plt = _mpl()
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out = {"png": d / f"{stem}.png", "svg": d / f"{stem}.svg"}
    try:
        fig.savefig(out["png"], dpi=dpi)
        fig.savefig(out["svg"])
    finally:
        plt.close(fig)
    return out
