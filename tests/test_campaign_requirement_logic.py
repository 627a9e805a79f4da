"""The requirement language's three-valued (Kleene) logic: a comparison or a true/false metric on an n/a value
(NaN) is unknown, ``not`` keeps it unknown, and only a true expression meets the requirement; a campaign's
``success`` also needs the run to have completed (status "ok").

Before the fix, ``not`` turned an unknown into true: ``ok and not (rmse_after_ts > 1e-9)`` met the requirement on
every run shorter than Ts, where ``ok and rmse_after_ts <= 1e-9`` met it on none.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from spacerobot.campaigns.requirement import parse_requirement

COORDS = ("base", "joint1", "joint2")
NAN = math.nan


def _table(status: list[str] | None = None, **cols: list[list[float]]) -> dict:
    n = len(next(iter(cols.values())))
    t: dict = {"status": status or ["ok"] * n, "status_time": [1.0] * n}
    for name, per in cols.items():
        for j, c in enumerate(COORDS):
            t[f"{name}.{c}"] = [row[j] for row in per]
    return t


def _met(text: str, table: dict) -> list[bool]:
    return parse_requirement(text, COORDS).evaluate(table).tolist()


#: a run shorter than Ts: every after-Ts metric is n/a
SHORT = _table(rmse_after_ts=[[NAN] * 3], in_funnel_after_ts=[[NAN] * 3], settling_time=[[NAN] * 3],
               rmse=[[0.1, 0.2, 0.3]])


@pytest.mark.parametrize("text", [
    "ok and not (rmse_after_ts > 1e-9)",
    "ok and rmse_after_ts <= 1e-9",
    "not in_funnel_after_ts",
    "in_funnel_after_ts",
    "not (max(rmse_after_ts) > 0.5)",
    "max(rmse_after_ts) <= 0.5",
    "not all(in_funnel_after_ts)",
    "all(in_funnel_after_ts)",
    "not any(in_funnel_after_ts)",
    "not (settling_time > 0.5)",
    "settling_time <= 0.5",
    "not not (rmse_after_ts > 1e-9)",
    "rmse_after_ts - rmse_after_ts == 0",
])
def test_n_a_is_never_met_with_or_without_not(text: str) -> None:
    assert _met(text, SHORT) == [False]
    assert np.isnan(parse_requirement(text, COORDS).truth(SHORT)).all()


def test_kleene_and_or_decide_what_the_known_part_decides() -> None:
    assert _met("not ok or in_funnel_after_ts", SHORT) == [False]  # false or unknown: unknown
    assert _met("ok or in_funnel_after_ts", SHORT) == [True]  # true or unknown: true
    assert _met("not (false and in_funnel_after_ts)", SHORT) == [True]  # false and unknown: false
    assert _met("not (true and in_funnel_after_ts)", SHORT) == [False]  # true and unknown: unknown
    assert _met("rmse <= 1 or rmse_after_ts < 0", SHORT) == [True]
    assert _met("rmse > 1 and rmse_after_ts < 0", SHORT) == [False]
    assert _met("not (rmse > 1 and rmse_after_ts < 0)", SHORT) == [True]  # decided false, so its negation holds


def test_per_coordinate_aggregates_are_kleene() -> None:
    t = _table(in_funnel_after_ts=[[1, NAN, 1], [0, NAN, 1], [1, 1, 1], [0, 0, NAN]],
               peak_torque=[[50, NAN, 70], [150, NAN, 70], [50, 60, 70], [NAN, NAN, NAN]])
    assert _met("any(in_funnel_after_ts)", t) == [True, True, True, False]  # decided by a true entry
    assert _met("not any(in_funnel_after_ts)", t) == [False, False, False, False]
    assert _met("all(in_funnel_after_ts)", t) == [False, False, True, False]
    assert _met("not all(in_funnel_after_ts)", t) == [False, True, False, True]  # decided by a false entry
    assert _met("peak_torque <= 100", t) == [False, False, True, False]
    # per coordinate until any()/all() or the end reduce it: "not above 100 on every coordinate" ...
    assert _met("not (peak_torque > 100)", t) == _met("peak_torque <= 100", t)
    assert _met("not (peak_torque <= 100)", t) == [False, False, False, False]  # "above 100 on every one"
    # ... while any() and all() reduce where they stand (a probe found any(comparison) meant "on every one")
    assert _met("any(peak_torque > 100)", t) == [False, True, False, False]  # 150 decides "on some one"
    assert _met("not all(peak_torque <= 100)", t) == [False, True, False, False]
    assert _met("not any(peak_torque > 100)", t) == [False, False, True, False]
    assert _met("not (max(peak_torque) > 100)", t) == [False, False, True, False]  # max of a NaN is unknown


def test_de_morgan_and_negation_are_consistent_on_a_table_with_n_a() -> None:
    values = [0.2, 0.8, NAN]
    rows = list(itertools.product(values, repeat=3))
    t = _table(rmse_after_ts=[list(r) for r in rows], in_funnel_after_ts=[[1 if v < 0.5 else (NAN if v != v else 0)
                                                                           for v in r] for r in rows])
    pairs = [
        ("not (rmse_after_ts.base > 0.5 or rmse_after_ts.joint1 > 0.5)",
         "not (rmse_after_ts.base > 0.5) and not (rmse_after_ts.joint1 > 0.5)"),
        ("not (rmse_after_ts.base > 0.5 and in_funnel_after_ts.joint2)",
         "not (rmse_after_ts.base > 0.5) or not in_funnel_after_ts.joint2"),
        ("not all(in_funnel_after_ts)", "any(not in_funnel_after_ts.base or not in_funnel_after_ts.joint1 or "
                                        "not in_funnel_after_ts.joint2)"),
        ("not (rmse_after_ts.base > 0.5)", "rmse_after_ts.base <= 0.5"),
        ("not (rmse_after_ts > 0.5)", "rmse_after_ts <= 0.5"),  # per coordinate, then on every one
        ("not all(rmse_after_ts > 0.5)",  # "not on every coordinate" is "on some coordinate not"
         "rmse_after_ts.base <= 0.5 or rmse_after_ts.joint1 <= 0.5 or rmse_after_ts.joint2 <= 0.5"),
        ("not any(rmse_after_ts <= 0.5)", "rmse_after_ts > 0.5"),
        ("any(rmse_after_ts > 0.5)", "not all(rmse_after_ts <= 0.5)"),
        ("not (rmse_after_ts > 0.5 or not in_funnel_after_ts)", "rmse_after_ts <= 0.5 and in_funnel_after_ts"),
        ("not (max(rmse_after_ts) > 0.5)", "max(rmse_after_ts) <= 0.5"),
    ]
    for a, b in pairs:
        ta, tb = parse_requirement(a, COORDS).truth(t), parse_requirement(b, COORDS).truth(t)
        np.testing.assert_array_equal(ta, tb, err_msg=f"{a} vs {b}")
    # a value and its negation are never both met; exactly one is met wherever the value is known
    # (of a per-run value: a per-coordinate one and its negation can both fail, on different coordinates)
    for text in ("rmse_after_ts.base > 0.5", "all(in_funnel_after_ts)", "any(in_funnel_after_ts)",
                 "max(rmse_after_ts) < 1"):
        yes = parse_requirement(text, COORDS).evaluate(t)
        no = parse_requirement(f"not ({text})", COORDS).evaluate(t)
        known = ~np.isnan(parse_requirement(text, COORDS).truth(t))
        assert not (yes & no).any() and ((yes | no) == known).all(), text


def test_success_needs_a_completed_run_whatever_the_expression_says() -> None:
    t = _table(status=["ok", "diverged", "left the funnel", "invalid"], rmse=[[0.1, 0.1, 0.1]] * 4)
    req = parse_requirement("max(rmse) <= 10", COORDS)
    assert req.evaluate(t).tolist() == [True] * 4  # the expression alone
    assert req.success(t).tolist() == [True, False, False, False]
    assert parse_requirement("not ok", COORDS).success(t).tolist() == [False] * 4
