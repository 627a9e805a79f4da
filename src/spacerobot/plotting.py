"""Matplotlib views of a :class:`~spacerobot.result.SimulationResult` (kept apart from the computation)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from .result import SimulationResult

KINDS = ("tracking", "errors", "command", "states")


def _figure(n: int, ax: Any, height: float = 2.0):
    import matplotlib

    matplotlib.use("Agg", force=False) if matplotlib.get_backend() == "" else None
    import matplotlib.pyplot as plt

    if ax is not None:
        axes = np.atleast_1d(ax)
        if axes.size != n:
            raise ConfigError(f"ax must hold {n} axes for this plot, got {axes.size}")
        return axes[0].figure, axes
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7.0, height * n + 0.6), squeeze=False,
                             layout="constrained")
    return fig, axes[:, 0]


def plot_result(res: SimulationResult, kind: str, *, funnel: Any = None, ax: Any = None) -> Figure:
    if kind not in KINDS:
        raise ConfigError(f"kind must be one of {KINDS}, got {kind!r}")
    names = res.names
    m = res.n_dof
    title = res.meta.get("controller", {}).get("type", "")
    if kind == "states":
        fig, axes = _figure(1, ax)
        if res.z.shape[1] == 0:
            axes[0].text(0.5, 0.5, "this controller has no internal state", ha="center", va="center",
                         transform=axes[0].transAxes)
        else:
            axes[0].plot(res.t, res.z, lw=0.8)
        axes[0].set_ylabel("internal state")
        axes[0].set_xlabel("time [s]")
        fig.suptitle(f"{title} internal state")
        return fig
    fig, axes = _figure(m, ax)
    for j in range(m):
        a = axes[j]
        unit = "rad"
        if kind == "tracking":
            a.plot(res.t, res.qd[:, j], "k--", lw=1.0, label="reference")
            a.plot(res.t, res.q[:, j], lw=1.2, label=title or "q")
        elif kind == "errors":
            a.plot(res.t, res.e[:, j], lw=1.0, label="e1 = q - q_d")
            if funnel is not None:
                lo, hi = funnel.bounds(res.t)
                mask = res.t >= funnel.Ts
                a.plot(res.t[mask], -lo[mask, j] if lo.ndim == 2 else -lo[mask], "r:", lw=1.0,
                       label="-Y_l(t)")
                a.plot(res.t[mask], hi[mask, j] if hi.ndim == 2 else hi[mask], "r:", lw=1.0,
                       label="Y_u(t)")
        else:
            unit = "N m"
            a.plot(res.t, res.v[:, j], lw=0.8, label="command v")
            a.plot(res.t, res.tau[:, j], lw=0.8, label="torque tau")
        a.set_ylabel(f"{names[j]} [{unit}]")
        a.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    if not res.ok:
        axes[0].set_title(f"{res.status} at t = {res.status_time:.3f} s", color="r", fontsize="small")
    fig.suptitle(f"{title} {kind}".strip())
    return fig
