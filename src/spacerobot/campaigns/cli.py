"""``spacerobot campaign``: run, list, show and replay Monte Carlo campaigns.

    spacerobot campaign SPEC.toml --out DIR [--runs N] [--workers N] [--scheduler ADDRESS] [--no-report]
    spacerobot campaign list
    spacerobot campaign show NAME
    spacerobot campaign replay DIR RUN_ID

``SPEC.toml`` may also be the name of a shipped campaign. ``spacerobot campaign SPEC ...`` is short for
``spacerobot campaign run SPEC ...``. Errors are one line with exit status 2 (the main CLI's rule); a
campaign whose runs fail the requirement still exits 0 (failures are results, in the table and the report);
Ctrl-C keeps the finished shards (exit 130) and the same command resumes.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from .._progress_bar import stop as stop_bar
from ..errors import Interrupted

__all__ = ["campaign_app"]


class _DefaultRun(TyperGroup):
    """A group whose first argument, when it is not a subcommand, is the SPEC of ``run``."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and not args[0].startswith("-"):
            args = ["run", *args]
        return super().parse_args(ctx, args)


campaign_app = typer.Typer(
    cls=_DefaultRun,
    help="Monte Carlo robustness campaigns: spacerobot campaign SPEC.toml --out DIR (see also list, show, replay).",
    no_args_is_help=True,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _progress_bar() -> Any:
    """A rich progress bar with the runs per second of this session and the time left at that rate."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    from .._progress_bar import progress_bar

    return progress_bar(TextColumn("runs"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
                        TextColumn("ETA {task.fields[eta]}"), TimeElapsedColumn())


def _rate_and_eta(done_now: int, total: int, t0: float) -> tuple[str, str]:
    """Runs/s since this session's first finished chunk, and the time left at that rate."""
    elapsed = time.perf_counter() - t0
    if done_now <= 0 or elapsed <= 0:
        return "– runs/s", "–"
    rate = done_now / elapsed
    left = max(0.0, (total - done_now) / rate) if total > done_now else 0.0
    return f"{rate:.1f} runs/s", time.strftime("%H:%M:%S", time.gmtime(left))


@campaign_app.command("run")
def run_cmd(
    spec: Annotated[str, typer.Argument(help="a campaign TOML file, or the name of a shipped campaign")],
    out: Annotated[Path, typer.Option("--out", "-o", help="the campaign folder (created; rerun to resume)")],
    runs: Annotated[int | None, typer.Option("--runs", help="replaces the spec's number of runs")] = None,
    workers: Annotated[int | None, typer.Option("--workers", "-w", min=1,
                                                help="processes of the built-in pool (default: the cores)")] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="a Dask scheduler, e.g. tcp://host:8786 (default: $DASK_SCHEDULER_ADDRESS; "
                            "without either: the built-in process pool)")] = None,
    connect_timeout: Annotated[float, typer.Option("--connect-timeout", min=0.1,
                                                   help="seconds to wait for the Dask scheduler")] = 10.0,
    no_report: Annotated[bool, typer.Option(
        "--no-report", help="skip report.html, and remove an earlier one, which would no longer describe the folder "
                            "(the same command without it writes the report later)")] = False,
) -> None:
    """Run (or resume) a campaign; write DIR/manifest.json, DIR/runs/*.parquet and DIR/report.html."""
    from ..errors import ConfigError
    from .engines import scheduler_address
    from .run import run_campaign
    from .spec import resolve

    if runs is not None and runs < 1:
        raise ConfigError(f"--runs: must be >= 1, got {runs}")
    scheduler_address(scheduler)  # a malformed address fails at once, not after the spec's checks (seconds)
    sp = resolve(spec, runs=runs)
    for note in sp.notes:
        sys.stderr.write(f"spacerobot: note: {note}\n")
    t0 = time.perf_counter()
    with _progress_bar() as bar:
        task = None
        start = [0, time.perf_counter()]  # runs done before this session, its start

        def progress(done: int, total: int) -> None:
            nonlocal task
            if task is None:
                start[:] = [done, time.perf_counter()]
                task = bar.add_task("runs", total=total, completed=done, rate="– runs/s", eta="–")
            else:
                rate, eta = _rate_and_eta(done - start[0], total - start[0], start[1])
                bar.update(task, completed=done, rate=rate, eta=eta)

        try:
            res = run_campaign(sp, out, workers=workers, scheduler=scheduler, progress=progress,
                               connect_timeout=connect_timeout, report=not no_report)
        except KeyboardInterrupt:
            from .store import finished_chunks

            n = len(finished_chunks(out, sp.n_chunks))
            stop_bar(bar)  # its last state stays above the line
            raise Interrupted(f"interrupted: {n} of {sp.n_chunks} chunks are finished and kept in {out}; run the "
                              "same command again to resume") from None
        except OSError as exc:  # a full disk, a folder made read-only: what is kept, and how to go on
            from .._manifest import write_failure
            from .store import finished_chunks

            raise write_failure(exc, out, f"{len(finished_chunks(out, sp.n_chunks))} of {sp.n_chunks} chunks are "
                                          f"finished and kept in {out}") from None
    lo, hi = res.success_interval()
    counts = res.table["status"].value_counts().to_dict()
    print(f"{sp.name}: {res.n_success} of {len(res.table)} runs met '{sp.requirement.text}': "
          f"{100 * res.success_probability:.3g} % (95 % Wilson interval {100 * lo:.3g}-{100 * hi:.3g} %)")
    print("status: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    if res.chunks_run:
        print(f"ran {res.chunks_run} chunks ({res.chunks_skipped} already done) on {res.executor} in "
              f"{time.perf_counter() - t0:.1f} s (compile/load {res.compile_s:.1f} s)")
    else:
        print(f"nothing to run: all {res.chunks_skipped} chunks were already done "
              f"({time.perf_counter() - t0:.1f} s)")
    print(f"wrote {res.report}" if res.report is not None else f"no report (--no-report); the table is in {out}/runs")


@campaign_app.command("list")
def list_cmd() -> None:
    """List the campaigns shipped with the package."""
    from rich.console import Console
    from rich.table import Table

    from .spec import load_shipped, shipped_campaigns

    table = Table(title="shipped campaigns (spacerobot campaign show NAME prints one)")
    names = shipped_campaigns()
    for col in ("name", "scenario", "runs", "design", "columns", "title"):  # a name is never cut short
        table.add_column(col, **({"min_width": max(map(len, names)), "no_wrap": True} if col == "name" else {}))
    for name in names:
        sp = load_shipped(name)
        grid = " x ".join(str(len(c.grid or ())) for c in sp.grid_columns)
        design = (f"grid {grid}" + (f" + {sp.sampling}" if sp.random_columns else "")) if grid else sp.sampling
        table.add_row(name, sp.scenario, str(sp.runs), design, str(len(sp.columns)), sp.title)
    Console(width=max(120, shutil.get_terminal_size().columns)).print(table)


@campaign_app.command("show")
def show_cmd(name: Annotated[str, typer.Argument(help="a shipped campaign (see spacerobot campaign list)")]) -> None:
    """Print a shipped campaign's TOML (copy it, edit it, run it)."""
    from .spec import shipped_campaign_text

    sys.stdout.write(shipped_campaign_text(name))


@campaign_app.command("replay")
def replay_cmd(
    folder: Annotated[Path, typer.Argument(help="a campaign folder")],
    run_id: Annotated[int, typer.Argument(help="the run to replay (the table's run_id)")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="where to write the run's scenario TOML "
                                                                 "(default DIR/replay/run-ID.toml)")] = None,
) -> None:
    """Write one run's scenario TOML, simulate it and check its metrics against the campaign's table."""
    from .replayer import TOLERANCE, replay

    r = replay(folder, run_id, out)
    m = r.metrics
    print(f"run {run_id}: status {m['status']}" + (f" at t = {m['status_time']:.6g} s ({m['message']})"
                                                   if m["status"] != "ok" else ""))
    keys = [k for k in ("rmse_after_ts", "max_abs_error_after_ts", "peak_torque", "settling_time")]
    coords = [c.split(".", 1)[1] for c in m if c.startswith("rmse.")]
    for k in keys:
        print(f"  {k}: " + ", ".join(f"{c} {m[f'{k}.{c}']:.6g}" for c in coords))
    verdict = "reproduces" if r.reproduces else "DOES NOT reproduce"
    print(f"{verdict} the table (max difference {r.max_abs_diff:.3g}, relative {r.max_rel_diff:.3g}; tolerance "
          f"{TOLERANCE:g})")
    print(f"wrote {r.path}; simulate it with figures: spacerobot run {r.path}")
    if not r.reproduces:
        raise typer.Exit(1)
