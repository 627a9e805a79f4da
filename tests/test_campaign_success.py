"""A campaign's ``success`` needs a completed run: a requirement that leaves out ``ok`` no longer counts diverged
runs as met (before the fix, ``max(rmse) <= 10 and peak_torque <= 1e6`` gave success for status diverged), and
the report's worst runs list them as not met. The chunk runs in this process (run_chunk), a few short PD runs."""

from __future__ import annotations

from pathlib import Path

from spacerobot import campaigns
from spacerobot.campaigns.report import write_report
from spacerobot.campaigns.run import ChunkTask, run_chunk

STOPPING = {
    "schema_version": 1, "name": "stops", "title": "stopped runs", "scenario": "pd", "runs": 4, "seed": 1,
    "chunk_size": 4, "requirement": "max(rmse) <= 10 and peak_torque <= 1e6",
    "solver": {"method": "dopri5", "t_final": 1.0, "state_limit": 1.55},
    "parameter": [{"path": "initial.q0[0]", "distribution": "uniform", "low": -0.5, "high": 0.5,
                   "mode": "offset"}],
}


def _chunk(sp: campaigns.CampaignSpec) -> ChunkTask:
    ids = list(sp.chunk_runs(0))
    return ChunkTask(chunk=0, run_ids=tuple(ids), draws=sp.draws(ids), columns=sp.columns,
                     base_raw=dict(sp.base_raw), campaign=sp.name, requirement=sp.requirement.text,
                     coordinates=sp.coordinates)


def test_a_stopped_run_is_never_a_success_and_the_report_says_not_met(tmp_path: Path) -> None:
    sp = campaigns.from_dict(STOPPING)
    table, _ = run_chunk(_chunk(sp))
    stopped = table["status"] != "ok"
    assert stopped.any() and (~stopped).any(), table["status"].tolist()  # the probe's mix: 2 diverged, 2 ok
    assert sp.requirement.evaluate(table)[stopped.to_numpy()].all()  # the expression alone holds on them
    assert table["success"].tolist() == (~stopped).tolist()
    # the report's worst runs: the stopped ones first, marked not met
    page = write_report(tmp_path, sp, table).read_text(encoding="utf-8")
    worst = page.split("<h2>Worst runs</h2>", 1)[1].split("</table>", 1)[0]
    rows = worst.split("<tr>")[2:]  # after the header row
    marks = [r.split("<td>")[2].split("</td>")[0] for r in rows]
    statuses = [r.split("<td>")[3].split("</td>")[0] for r in rows]
    n_stopped = int(stopped.sum())
    assert marks[:n_stopped] == ["<b>no</b>"] * n_stopped and set(statuses[:n_stopped]) == {"diverged"}
    assert marks[n_stopped:] == ["yes"] * (len(rows) - n_stopped)


def test_a_requirement_with_ok_gives_the_same_success() -> None:
    sp = campaigns.from_dict({**STOPPING, "requirement": "ok and max(rmse) <= 10 and peak_torque <= 1e6"})
    table, _ = run_chunk(_chunk(sp))
    assert table["success"].tolist() == (table["status"] == "ok").tolist()


def test_the_shipped_campaigns_require_ok_so_their_verdicts_do_not_change() -> None:
    """Each shipped requirement is a conjunction that starts with ``ok`` and has no ``not``: success as before."""
    for name in campaigns.shipped_campaigns():
        text = campaigns.load_shipped(name).requirement.text
        assert text.startswith("ok and ") and " or " not in text and "not" not in text.split(), (name, text)


def test_worst_runs_are_ranked_by_rmse_when_the_default_metric_is_n_a_everywhere(tmp_path: Path) -> None:
    """Every run ending before Ts left rmse_after_ts n/a ('–') in every row, so the worst runs came in run order.
    They are now ranked by rmse, and the note says why. Negative control: a finite worst_by is kept, no note."""
    spec = {**STOPPING, "requirement": "ok", "solver": {"method": "rk4", "t_final": 0.5}}
    sp = campaigns.from_dict(spec)
    table, _ = run_chunk(_chunk(sp))
    page = write_report(tmp_path, sp, table).read_text(encoding="utf-8")
    worst = page.split("<h2>Worst runs</h2>", 1)[1].split("</table>", 1)[0]
    assert "rmse_after_ts is n/a in every run, so they are ranked by rmse" in worst
    ids = [int(r.split("<td>")[1].split("</td>")[0]) for r in worst.split("<tr>")[2:]]
    rmse = table.set_index("run_id")[[f"rmse.{c}" for c in sp.coordinates]].max(axis=1)
    assert ids == [int(i) for i in rmse.sort_values(ascending=False, kind="stable").index]
    assert ids != sorted(ids)  # here the ranking is not the run order, so the check above can fail
    other = campaigns.from_dict({**spec, "report": {"worst_by": "peak_torque"}})
    page = write_report(tmp_path / "b", other, table).read_text(encoding="utf-8")
    assert "is n/a in every run" not in page and "then by max peak_torque" in page
