"""``DIR/report.html``: one self-contained page (figures embedded as base64 PNG) that answers "how often does
this controller meet the requirement under this uncertainty, and when does it fail?".

Every number and figure is computed from the campaign's table:

- the success probability with its 95 % Wilson and Clopper-Pearson (exact) intervals (scipy's ``binomtest``)
  and the runs per status;
- quantiles of every metric;
- the worst runs (first those that failed the requirement, then by ``worst_by``), each with the command that
  replays it;
- the sensitivity of each metric to each parameter: Spearman's rank correlation over the runs where both are
  finite;
- ECDFs of the metrics, parameter-vs-metric scatter plots (success in colour), when the failures happen and,
  for grid sweeps, the success rate over the grid (a map for two axes).

Metrics are summarised per coordinate in the quantile table and as "max over the coordinates" elsewhere.
"""

from __future__ import annotations

import base64
import html
import io
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from .._files import atomic_write
from ..metrics import UNITS
from .requirement import BOOL_METRICS, PER_COORDINATE
from .spec import CampaignSpec

__all__ = ["binomial_interval", "metric_max", "sensitivity", "summary", "write_report"]

QUANTILES = (0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99, 1.0)
#: metrics shown in the ECDF and sensitivity views (max over the coordinates)
KEY_METRICS = ("rmse", "rmse_after_ts", "max_abs_error_after_ts", "settling_time", "peak_torque",
               "peak_torque_initial", "effort", "total_variation")


def binomial_interval(k: int, n: int, confidence: float = 0.95, method: str = "wilson") -> tuple[float, float]:
    """Confidence interval of a success probability from ``k`` successes in ``n`` runs.

    ``method``: "wilson" (score interval) or "exact" (Clopper-Pearson), from :func:`scipy.stats.binomtest`.
    """
    if n <= 0:
        return (math.nan, math.nan)
    ci = stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method=method)
    return (float(ci.low), float(ci.high))


def metric_max(table: pd.DataFrame, metric: str, coords: Sequence[str]) -> np.ndarray:
    """A per-coordinate metric reduced to its max over the coordinates (NaN if any coordinate is NaN)."""
    if metric == "status_time":
        return table["status_time"].to_numpy(dtype=float)
    arr = np.stack([table[f"{metric}.{c}"].to_numpy(dtype=float) for c in coords], axis=1)
    return arr.max(axis=1)


def summary(table: pd.DataFrame) -> dict[str, Any]:
    """Counts, the success probability and its intervals, the runs per status."""
    n = len(table)
    k = int(table["success"].sum()) if n else 0
    return {"runs": n, "successes": k, "p": k / n if n else math.nan,
            "wilson": binomial_interval(k, n, 0.95, "wilson"), "exact": binomial_interval(k, n, 0.95, "exact"),
            "status": table["status"].value_counts().to_dict() if n else {}}


def sensitivity(table: pd.DataFrame, params: Sequence[str], metrics: dict[str, np.ndarray]
                ) -> dict[str, dict[str, tuple[float, int]]]:
    """Spearman's rank correlation of each metric with each parameter: {metric: {param: (rho, n)}}, over the
    runs where both are finite (NaN when fewer than 3 runs or a constant column)."""
    out: dict[str, dict[str, tuple[float, int]]] = {}
    for mname, y in metrics.items():
        row = {}
        for p in params:
            x = table[p].to_numpy(dtype=float)
            ok = np.isfinite(x) & np.isfinite(y)
            n = int(ok.sum())
            if n < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
                row[p] = (math.nan, n)
                continue
            rho = stats.spearmanr(x[ok], y[ok]).statistic
            row[p] = (float(rho), n)
        out[mname] = row
    return out


# -- figures -------------------------------------------------------------------------------------------------------
def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _fig(n_panels: int, cols: int = 3, w: float = 3.6, h: float = 2.7) -> tuple[Any, list[Any]]:
    from matplotlib.figure import Figure

    cols = max(1, min(cols, n_panels))
    rows = -(-n_panels // cols)
    fig = Figure(figsize=(w * cols, h * rows), layout="constrained")
    axes = [fig.add_subplot(rows, cols, i + 1) for i in range(n_panels)]
    return fig, axes


def _unit(metric: str) -> str:
    u = UNITS.get(metric, "s" if metric == "status_time" else "")
    return f" [{u}]" if u else ""


def _log_scale(v: np.ndarray) -> bool:
    pos = v[np.isfinite(v) & (v > 0)]
    return pos.size > 1 and pos.size == v[np.isfinite(v)].size and pos.max() / pos.min() > 100


def _ecdf_figure(metrics: dict[str, np.ndarray], success: np.ndarray) -> str | None:
    items = [(k, v) for k, v in metrics.items() if np.isfinite(v).any()]
    if not items:
        return None
    fig, axes = _fig(len(items))
    for ax, (name, v) in zip(axes, items, strict=True):
        for mask, colour, label in ((np.ones_like(success), "k", "all"), (success, "tab:green", "met"),
                                    (~success, "tab:red", "failed")):
            x = np.sort(v[mask & np.isfinite(v)])
            if x.size:
                ax.step(x, np.arange(1, x.size + 1) / x.size, where="post", color=colour, lw=1.2, label=label)
        if _log_scale(v):
            ax.set_xscale("log")
        ax.set_xlabel(f"max {name}{_unit(name)}")
        ax.set_ylabel("fraction of runs")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    return _png(fig)


def _scatter_figure(table: pd.DataFrame, params: Sequence[str], y: np.ndarray, yname: str,
                    success: np.ndarray) -> str | None:
    if not params or not np.isfinite(y).any():
        return None
    fig, axes = _fig(len(params))
    for ax, p in zip(axes, params, strict=True):
        x = table[p].to_numpy(dtype=float)
        fin = np.isfinite(y)
        ax.scatter(x[fin & success], y[fin & success], s=6, c="tab:green", alpha=0.6, label="met", rasterized=True)
        ax.scatter(x[fin & ~success], y[fin & ~success], s=6, c="tab:red", alpha=0.6, label="failed",
                   rasterized=True)
        if (~fin).any():  # runs without the metric (stopped early): on the top edge
            top = np.nanmax(y) if fin.any() else 1.0
            ax.scatter(x[~fin], np.full((~fin).sum(), top), marker="x", s=10, c="k", label="no value")
        if _log_scale(y):
            ax.set_yscale("log")
        ax.set_xlabel(p)
        ax.set_ylabel(f"max {yname}{_unit(yname)}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    return _png(fig)


def _failure_time_figure(table: pd.DataFrame, t_final: float) -> str | None:
    stopped = table[table["status"] != "ok"]
    stopped = stopped[stopped["status_time"] > 0]
    if stopped.empty:
        return None
    fig, axes = _fig(1, w=6.0, h=2.8)
    ax = axes[0]
    bins = np.linspace(0.0, t_final, 31)
    for status, grp in stopped.groupby("status"):
        ax.hist(grp["status_time"], bins=bins, alpha=0.6, label=f"{status} ({len(grp)})")
    ax.set_xlabel("time the run stopped [s]")
    ax.set_ylabel("runs")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _png(fig)


def _grid_figure(table: pd.DataFrame, spec: CampaignSpec) -> str | None:
    axes_cols = spec.grid_columns
    if not axes_cols:
        return None
    ok = table["success"].to_numpy(dtype=bool)
    if len(axes_cols) == 1:
        col = axes_cols[0]
        vals = np.asarray(col.grid)
        x = table[col.name].to_numpy(dtype=float)
        p, lo, hi = [], [], []
        for v in vals:
            sel = x == v
            k, n = int(ok[sel].sum()), int(sel.sum())
            p.append(k / n if n else math.nan)
            a, b = binomial_interval(k, n)
            lo.append(p[-1] - a)
            hi.append(b - p[-1])
        fig, axs = _fig(1, w=6.0, h=3.0)
        axs[0].errorbar(vals, p, yerr=[lo, hi], marker="o", capsize=3)
        axs[0].set_xlabel(col.name)
        axs[0].set_ylabel("success probability")
        axs[0].set_ylim(-0.05, 1.05)
        axs[0].grid(alpha=0.3)
        return _png(fig)
    ca, cb = axes_cols
    va, vb = np.asarray(ca.grid), np.asarray(cb.grid)
    xa, xb = table[ca.name].to_numpy(dtype=float), table[cb.name].to_numpy(dtype=float)
    rate = np.full((len(va), len(vb)), np.nan)
    for i, a in enumerate(va):
        for j, b in enumerate(vb):
            sel = (xa == a) & (xb == b)
            if sel.any():
                rate[i, j] = ok[sel].mean()
    fig, axs = _fig(1, w=6.5, h=4.5)
    ax = axs[0]
    im = ax.imshow(rate, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(len(vb)), [f"{v:g}" for v in vb], rotation=45, fontsize=7)
    ax.set_yticks(range(len(va)), [f"{v:g}" for v in va], fontsize=7)
    ax.set_xlabel(cb.name)
    ax.set_ylabel(ca.name)
    if rate.size <= 400:
        for i in range(len(va)):
            for j in range(len(vb)):
                if np.isfinite(rate[i, j]):
                    ax.text(j, i, f"{rate[i, j]:.2f}", ha="center", va="center", fontsize=6)
    fig.colorbar(im, ax=ax, label="success probability")
    return _png(fig)


# -- html ----------------------------------------------------------------------------------------------------------
def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _n(x: Any, digits: int = 4) -> str:
    try:
        f = float(x)
    except (TypeError, ValueError):
        return _e(x)
    if math.isnan(f):
        return "–"
    if math.isinf(f):
        return "∞" if f > 0 else "−∞"
    return f"{f:.{digits}g}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    h = "".join(f"<th>{_e(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f'<table class="{cls}"><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>'


def _img(b64: str | None, alt: str) -> str:
    if b64 is None:
        return f"<p class='note'>({_e(alt)}: nothing to plot)</p>"
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{b64}">'


def _rho_cell(rho: float, n: int) -> str:
    if math.isnan(rho):
        return "<span class='na'>–</span>"
    strong = abs(rho) >= max(0.3, 2.0 / math.sqrt(max(n, 1)))  # beyond ~2 standard errors of rho under H0
    alpha = min(1.0, abs(rho))
    colour = f"rgba(200,40,40,{alpha:.2f})" if rho > 0 else f"rgba(40,90,200,{alpha:.2f})"
    return f"<span class='rho{' strong' if strong else ''}' style='background:{colour}'>{rho:+.2f}</span>"


_CSS = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:2em}
table{border-collapse:collapse;font-size:0.85em;margin:0.5em 0}
td,th{border:1px solid #ddd;padding:2px 6px;text-align:right}th{background:#f3f3f3}
td:first-child,th:first-child{text-align:left}
.big{font-size:1.6em;font-weight:bold}.note{color:#555;font-size:0.9em}
code{background:#f4f4f4;padding:1px 3px}.rho{padding:1px 4px;border-radius:3px}.strong{font-weight:bold}
.na{color:#999}img{max-width:100%}
"""


def write_report(out: str | os.PathLike[str], spec: CampaignSpec, table: pd.DataFrame) -> Path:
    """Write ``out/report.html`` for the campaign's (complete or partial) table; returns its path."""
    d = Path(out)
    coords = spec.coordinates
    success = table["success"].to_numpy(dtype=bool)
    s = summary(table)
    metrics_max = {m: metric_max(table, m, coords) for m in KEY_METRICS}
    parts: list[str] = []
    parts.append(f"<h1>Campaign {_e(spec.name)}: {_e(spec.title)}</h1>")
    if spec.description.strip():
        parts.append(f"<p>{_e(spec.description.strip())}</p>")
    base = spec.base
    solver = base.solver
    parts.append(_table(["", ""], [
        ["base scenario", f"<code>{_e(spec.scenario)}</code> ({_e(base.title)}), controller "
                          f"{_e(base.controller_type)}"],
        ["integrator", _e(_integrator(solver))],
        ["runs", f"{spec.runs} ({len(table)} in the table), seed {spec.seed}, sampling {_e(spec.sampling)}, "
                 f"chunks of {spec.chunk_size}"],
        ["requirement", f"<code>{_e(spec.requirement.text)}</code>"],
        ["spec hash", f"<code>{spec.hash[:16]}</code>"],
        ["written", _e(time.strftime("%Y-%m-%d %H:%M:%S"))],
    ]))
    parts.append("<h2>Uncertain parameters</h2>")
    parts.append(_table(["column", "draw", "mode", "targets"], [
        [f"<code>{_e(c.name)}</code>",
         _e(f"grid: {', '.join(f'{v:g}' for v in c.grid)}" if c.grid is not None else c.distribution.describe()),  # type: ignore[union-attr]
         _e(c.mode), _e(", ".join(("-" if t.negate else "") + t.path + f" (nominal {_nominal(t.nominal)})"
                                  for t in c.targets))] for c in spec.columns]))
    parts.append("<p class='note'>Modes: absolute: the value is the draw x; relative: nominal (1 + x); scale: "
                 "nominal x; offset: nominal + x (a target written -path receives -x).</p>")
    # success
    parts.append("<h2>How often is the requirement met?</h2>")
    lo, hi = s["wilson"]
    clo, chi = s["exact"]
    parts.append(f"<p><span class='big'>{_n(100 * s['p'], 4)} %</span> of {s['runs']} runs met "
                 f"<code>{_e(spec.requirement.text)}</code> ({s['successes']} runs). 95 % confidence interval: "
                 f"Wilson [{_n(100 * lo)} %, {_n(100 * hi)} %], Clopper-Pearson [{_n(100 * clo)} %, "
                 f"{_n(100 * chi)} %].</p>")
    if spec.sampling != "random":
        parts.append("<p class='note'>The intervals assume independent runs; a Latin hypercube or Sobol design is "
                     "more even than that, so they are conservative.</p>")
    parts.append(_table(["status", "runs", "share", "median stop time [s]"], [
        [_e(st), str(cnt), f"{100 * cnt / max(1, s['runs']):.3g} %",
         _n(table.loc[table["status"] == st, "status_time"].median())] for st, cnt in s["status"].items()]))
    parts.append(_img(_failure_time_figure(table, solver.t_final), "when runs stopped"))
    grid_fig = _grid_figure(table, spec)
    if grid_fig is not None:
        parts.append("<h2>Success over the grid</h2>" + _img(grid_fig, "success map"))
    # worst runs
    parts.append(_worst_section(d, spec, table, success))
    # quantiles
    parts.append("<h2>Quantiles of every metric</h2>")
    parts.append(_quantile_table(table, coords))
    # sensitivity
    parts.append("<h2>Sensitivity: Spearman rank correlation of each metric with each parameter</h2>")
    studied = [c.name for c in spec.studied_columns]  # a seed names a realisation: no rank, no scatter
    sens_metrics = {"success": success.astype(float), **metrics_max}
    if studied:
        sens = sensitivity(table, studied, sens_metrics)
        parts.append(_table(["metric (max over coordinates)", *studied], [
            [f"<code>{_e(m)}</code>", *[_rho_cell(*sens[m][p]) for p in studied]] for m in sens_metrics]))
    seeds = [c.name for c in spec.columns if c.is_seed]
    if seeds:
        parts.append(f"<p class='note'>Not ranked: {_e(', '.join(seeds))}, each run's own random-number seed (a "
                     "realisation, not a magnitude); the spread it causes is in the quantiles above.</p>")
    parts.append("<p class='note'>rho > 0: the metric grows with the parameter. Bold: |rho| above 0.3 and above "
                 "2/sqrt(n), about twice its standard error when there is no dependence. Over the runs where both "
                 "values are finite.</p>")
    # figures
    parts.append("<h2>Distributions (ECDF, max over the coordinates)</h2>")
    parts.append(_img(_ecdf_figure(metrics_max, success), "ECDFs"))
    parts.append(f"<h2>Parameters against {_e(spec.worst_by)}</h2>")
    y = metric_max(table, spec.worst_by, coords)
    parts.append(_img(_scatter_figure(table, studied, y, spec.worst_by, success), "scatter"))
    body = "\n".join(parts)
    page = (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>campaign {_e(spec.name)}</title>"
            f"<style>{_CSS}</style></head><body>{body}</body></html>")
    path = d / "report.html"
    atomic_write(path, lambda fh: fh.write(page.encode("utf-8")))
    return path


def _integrator(solver: Any) -> str:
    """The integrator line: the method, its tolerances (dopri5; RK4 has none, its step is dt), the horizon and
    the record grid."""
    if solver.method == "rk4":
        what = f"rk4, dt {solver.dt:g} s"
    else:
        what = f"{solver.method}, rtol {solver.rtol:g}, atol {solver.atol:g}"
    return f"{what}, t_final {solver.t_final:g} s, metrics from records every {solver.record_dt:g} s"


def _nominal(nom: float | tuple[float, ...]) -> str:
    return ", ".join(f"{v:g}" for v in nom) if isinstance(nom, tuple) else f"{nom:g}"


def _worst_section(d: Path, spec: CampaignSpec, table: pd.DataFrame, success: np.ndarray) -> str:
    n = min(spec.n_worst, len(table))
    if n == 0:
        return ""
    by, why = spec.worst_by, ""
    key = metric_max(table, by, spec.coordinates)
    if by != "rmse" and not np.isfinite(key).any():  # e.g. rmse_after_ts when every run ends before Ts
        why = f" ({_e(by)} is n/a in every run, so they are ranked by rmse)"
        by = "rmse"
        key = metric_max(table, by, spec.coordinates)
    score = np.where(np.isfinite(key), key, np.inf)  # a run without the metric (stopped early) ranks worst
    order = np.lexsort((table["run_id"].to_numpy(), -score, success))  # failed first, then by the metric
    rows = []
    params = [c.name for c in spec.columns]
    digits = {c.name: 10 if c.is_seed else 6 for c in spec.columns}  # a seed in full (below 2^31: 10 digits)
    for idx in order[:n]:
        r = table.iloc[int(idx)]
        rows.append([str(int(r["run_id"])), "yes" if r["success"] else "<b>no</b>", _e(r["status"]),
                     _n(r["status_time"]), _n(key[idx]), *[_n(r[p], digits[p]) for p in params],
                     f"<code>spacerobot campaign replay {_e(d)} {int(r['run_id'])}</code>"])
    return ("<h2>Worst runs</h2><p class='note'>Runs that failed the requirement first, then by max "
            f"{_e(by)}{why}. Each replays with the command shown: it writes the run's scenario file and "
            "checks its metrics against this table.</p>"
            + _table(["run", "met", "status", "stopped at [s]", f"max {by}{_unit(by)}",
                      *params, "replay"], rows))


def _quantile_table(table: pd.DataFrame, coords: Sequence[str]) -> str:
    header = ["metric", "unit", "finite runs", "mean", *[f"q{round(100 * q)}" if 0 < q < 1 else
                                                         ("min" if q == 0 else "max") for q in QUANTILES]]
    rows = []
    for m in PER_COORDINATE:
        for c in coords:
            col = f"{m}.{c}"
            if col not in table:
                continue
            v = table[col].to_numpy(dtype=float)
            fin = v[np.isfinite(v)]
            if fin.size == 0:
                continue
            if m in BOOL_METRICS:
                rows.append([f"<code>{_e(col)}</code>", "share true", str(fin.size), _n(fin.mean()),
                             *["" for _ in QUANTILES]])
                continue
            qs = np.quantile(fin, QUANTILES)
            rows.append([f"<code>{_e(col)}</code>", _e(UNITS.get(m, "")), str(fin.size), _n(fin.mean()),
                         *[_n(q) for q in qs]])
    return _table(header, rows)
