"""The reproduction report: the paper's figures, the claims with computed verdicts, and ``report.html``.

* :mod:`spacerobot.report.figures`: one function per paper figure (5-22), PNG and SVG;
* :mod:`spacerobot.report.claims`: the section-4 claims and the rules that turn metrics into verdicts;
* :mod:`spacerobot.report.html`: the self-contained HTML report.

The pipeline that runs everything is :func:`spacerobot.experiments.reproduce` (``spacerobot reproduce``).
"""

from .claims import CLAIMS, VERDICTS, Claim, ClaimResult, ReportParameters, Verdict, evaluate

__all__ = ["CLAIMS", "VERDICTS", "Claim", "ClaimResult", "ReportParameters", "Verdict", "evaluate"]
