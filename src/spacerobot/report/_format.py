"""Formatting for ``report.html``: escaping, numbers, vectors, tables, and the page's style sheet and check script."""

from __future__ import annotations

import html
import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

__all__ = ["CHECK_SCRIPT", "CSS", "esc", "num", "pct", "ratio", "table", "vec"]


_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")


def plain_doc(text: str | None) -> str:
    """A docstring as plain text for the report: Sphinx roles (``:class:`~a.b.C``` -> C, ``:data:`X``` -> X) and
    double-backquoted literals without their markup."""
    out = _ROLE.sub(lambda mt: mt.group(1).rsplit(".", 1)[-1], text or "")
    return _LITERAL.sub(r"\1", out)


def esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def num(x: Any, digits: int = 4) -> str:
    if isinstance(x, bool | np.bool_):
        return "yes" if x else "no"
    if x is None:
        return "–"
    try:
        f = float(x)
    except (TypeError, ValueError):
        return esc(x)
    if math.isnan(f):
        return "–"
    if math.isinf(f):
        return "∞"
    if f == int(f) and abs(f) < 1e9 and (isinstance(x, int | np.integer) or abs(f) >= 1e3):
        return f"{int(f):,}".replace(",", " ")
    return f"{f:.{digits}g}"


def vec(v: Iterable[Any], digits: int = 4) -> str:
    return "(" + ", ".join(num(x, digits) for x in v) + ")"


def table(header: Sequence[str], rows: Iterable[Sequence[Any]], cls: str = "") -> str:
    h = "".join(f"<th>{esc(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f'<table class="{cls}"><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>'


def pct(a: np.ndarray, b: np.ndarray) -> str:
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(b != 0, 100.0 * (a - b) / b, np.nan)
    return "(" + ", ".join("0" if x == 0 else f"{x:+.3g} %" for x in d) + ")"


def ratio(a: Any, b: Any) -> str:
    """a / b per entry, shown once if every entry agrees."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.atleast_1d(np.asarray(a, dtype=float)) / np.atleast_1d(np.asarray(b, dtype=float))
    return num(float(r[0]), 3) if np.allclose(r, r[0]) else vec(r, 3)


CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0 auto;max-width:1500px;padding:1em 2em;
color:#222;line-height:1.4}
h1{font-size:1.6em}h2{border-bottom:2px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0;font-size:.86em}th,td{border:1px solid #ccc;padding:.25em .5em;
vertical-align:top;text-align:left}thead th{background:#f0f0f0;position:sticky;top:0}
table.metrics td{font-variant-numeric:tabular-nums;text-align:right}table.metrics td:first-child,
table.metrics td:nth-child(2){text-align:left}
table.kv th{background:#fafafa;width:22em}
.scroll{overflow-x:auto;max-width:100%}table.metrics{font-size:.78em}
table.claims td:nth-child(2){width:16%}table.claims td:nth-child(3){width:18%}
table.claims td:nth-child(4),table.claims td:nth-child(5){width:31%}
.verdict{display:inline-block;padding:.1em .5em;border-radius:.6em;font-weight:600;white-space:nowrap}
.verdict.ok{background:#d4f4d4;color:#145214}.verdict.partly{background:#fff0c0;color:#6a4b00}
.verdict.no{background:#ffd6d6;color:#7a1010}.verdict.na{background:#e4e4e4;color:#444}
.reason{font-size:.85em;color:#444;margin:.2em 0}.where{font-size:.8em;color:#666}
ul.nums,ul.checks{margin:.2em 0 .2em 1em;padding:0;font-size:.82em}li.holds{color:#145214}li.fails{color:#7a1010}
.same{color:#777;font-size:.85em}
.pair{display:flex;gap:1em;flex-wrap:wrap}.pair .col{flex:1 1 600px;min-width:0}
figure{margin:.5em 0}img.fig{max-width:100%;height:auto;border:1px solid #ddd}
figcaption{font-size:.85em;color:#444}.file{color:#888}
.banner{background:#ffe0a0;border:1px solid #d09000;padding:.6em 1em;font-weight:600}
pre{white-space:pre-wrap;font-size:.82em;background:#f7f7f7;padding:.6em}
nav a{margin-right:1em}
"""

CHECK_SCRIPT = """
<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  var el = document.getElementById('figure-check');
  el.textContent = 'figures loaded: ' + ok + ' of ' + imgs.length;
  el.setAttribute('data-loaded', String(ok));
  el.setAttribute('data-total', String(imgs.length));
});
</script>
"""


