"""The reproduction report: the paper's figures, the claims with computed verdicts, and ``report.html``.

* :mod:`spacerobot.report.claims`: the section-4 claims and the rules that turn metrics into verdicts;
* :mod:`spacerobot.report.figures`: the paper's Figures 5-22, drawn from the figure specs of
  :mod:`spacerobot.paper` with the generic views of :mod:`spacerobot.plotting`;
* :mod:`spacerobot.report.html`: the self-contained HTML report.

What the reproduction is (runs, roles, figures, labels) is :mod:`spacerobot.paper`; the pipeline that runs it is
:func:`spacerobot.experiments.reproduce` (``spacerobot reproduce``). Only :mod:`.claims` is imported here, so that
the catalogue can use the claims' types without importing the figures or the HTML.
"""

from .claims import CLAIMS, VERDICTS, Claim, ClaimResult, ReportParameters, Verdict, evaluate

__all__ = ["CLAIMS", "VERDICTS", "Claim", "ClaimResult", "ReportParameters", "Verdict", "evaluate"]
