"""``spacerobot tune``: search gains under actuator limits and model uncertainty; list and show shipped specs.

    spacerobot tune SPEC.toml --out DIR [--budget N] [--workers N] [--scheduler ADDRESS] [--connect-timeout S]
                                        [--no-report]
    spacerobot tune list
    spacerobot tune show NAME

``SPEC.toml`` may also be a shipped spec's name. Errors are one line with exit status 2; Ctrl-C keeps the
finished batches (exit 130) and the same command resumes with the same history. A search that finds no
feasible setting exits 1 (as a run that diverged does) after writing its results: the least-violating setting
(``least_violating.toml``, labelled NOT feasible), top.csv, the figures and the report.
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

__all__ = ["tune_app"]


class _DefaultRun(TyperGroup):
    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and not args[0].startswith("-"):
            args = ["run", *args]
        return super().parse_args(ctx, args)


tune_app = typer.Typer(
    cls=_DefaultRun,
    help="Gain tuning under actuator limits and plant uncertainty: spacerobot tune SPEC.toml --out DIR "
         "(see also list, show).",
    no_args_is_help=True,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


@tune_app.command("run")
def run_cmd(
    spec: Annotated[str, typer.Argument(help="a tuning TOML file, or the name of a shipped spec")],
    out: Annotated[Path, typer.Option("--out", "-o", help="the tuning folder (created; rerun to resume)")],
    budget: Annotated[int | None, typer.Option("--budget", help="replaces the spec's budget (evaluations)")] = None,
    workers: Annotated[int | None, typer.Option("--workers", "-w", min=1,
                                                help="processes of the built-in pool (default: the cores)")] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="a Dask scheduler, e.g. tcp://host:8786 (default: $DASK_SCHEDULER_ADDRESS; "
                            "without either: the built-in process pool)")] = None,
    connect_timeout: Annotated[float, typer.Option("--connect-timeout", min=0.1,
                                                   help="seconds to wait for the Dask scheduler")] = 10.0,
    no_report: Annotated[bool, typer.Option("--no-report", help="skip report.html (and its extra runs); an earlier "
                                                                   "report.html is removed")] = False,
) -> None:
    """Run (or resume) a search; write DIR/tuned.toml, top.csv, convergence.png, tradeoff.png, report.html."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    from .._progress_bar import progress_bar
    from ..campaigns.engines import scheduler_address
    from ..errors import ConfigError
    from .run import effective_method, tune
    from .spec import resolve

    if budget is not None and budget < 1:
        raise ConfigError(f"--budget: must be >= 1, got {budget}")
    scheduler_address(scheduler)  # a malformed address fails at once, not after the spec's checks (seconds)
    sp = resolve(spec, budget=budget)
    _, note = effective_method(sp)
    for n in ((note,) if note else ()) + sp.notes:
        sys.stderr.write(f"spacerobot: note: {n}\n")
    t0 = time.perf_counter()
    with progress_bar(TextColumn("evaluations"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                      TimeElapsedColumn()) as bar:
        task = bar.add_task("tune", total=sp.budget, info="")

        def progress(done: int, total: int, info: dict[str, Any]) -> None:
            best = info["best"]
            # the last generation is completed past the budget (docs/tuning.md): the bar then shows them all
            bar.update(task, total=max(done, total), completed=done, info=("replayed" if info["replayed"] else "") +
                       (f" batch best {best:.4g}" if best == best else " no feasible in batch"))

        try:
            res = tune(sp, out, workers=workers, scheduler=scheduler, progress=progress, report=not no_report,
                       connect_timeout=connect_timeout)
        except KeyboardInterrupt:
            from .store import finished_batches

            stop_bar(bar)  # its last state stays above the line
            raise Interrupted(f"interrupted: {finished_batches(out)} batches are kept in {out}; run the same "
                              "command again to resume") from None
        except OSError as exc:  # a full disk, a folder made read-only: what is kept, and how to go on
            from .._manifest import write_failure
            from .store import finished_batches

            raise write_failure(exc, out, f"{finished_batches(out)} batches are kept in {out}") from None
    n = len(res.evals)
    beyond = res.n_stored - n
    kept = (f"; the folder holds {res.n_stored} candidates, the {beyond} beyond this budget are kept for a larger "
            "one" if beyond > 0 else "")
    print(f"{sp.name}: {n} candidates x {len(sp.plants)} plants evaluated with {res.method} "
          f"({res.batches_run} batches run, {res.batches_replayed} replayed{kept}) in "
          f"{time.perf_counter() - t0:.1f} s")
    gains = ", ".join(f"{k} = {v:.5g}" for k, v in res.best_gains.items())
    if res.feasible:
        print(f"best feasible ({res.n_feasible} of {n} feasible): cost {float(res.best['cost']):.6g}, worst peak "
              f"|tau| {float(res.best['worst_peak_torque']):.4g} N·m, worst RMSE after Ts "
              f"{_after_ts(sp, float(res.best['worst_rmse_after_ts']))}; {gains}")
    else:
        print(f"NO feasible candidate among {n}; the least-violating one (violation "
              f"{float(res.best['violation']):.4g}, NOT a solution): {gains}")
    print(f"wrote {res.scenario}" + (f" and {res.report}" if res.report else ""))
    if not res.feasible:
        sys.stderr.write(f"spacerobot: error: {sp.name}: no feasible candidate among {n} (results written to "
                         f"{res.out})\n")
        raise typer.Exit(1)


def _after_ts(spec: Any, value: float) -> str:
    """The worst RMSE after Ts for the summary [rad], or n/a with the reason when it is not a number."""
    if value == value:
        return f"{value:.4g} rad"
    from .spec import longest_ts

    ts, tf = longest_ts(spec.base), spec.base.solver.t_final
    if ts >= tf:
        return f"n/a (Ts = {ts:g} s >= t_final = {tf:g} s: the runs end before the funnel's fixed time)"
    return "n/a (a run recorded no sample after Ts)"


@tune_app.command("list")
def list_cmd() -> None:
    """List the tuning specs shipped with the package."""
    from rich.console import Console
    from rich.table import Table

    from .spec import load_shipped, shipped_specs

    table = Table(title="shipped tuning specs (spacerobot tune show NAME prints one)")
    names = shipped_specs()
    for col in ("name", "scenario", "gains", "plants", "budget", "optimiser", "title"):  # a name is never cut short
        table.add_column(col, **({"min_width": max(map(len, names)), "no_wrap": True} if col == "name" else {}))
    for name in names:
        sp = load_shipped(name)
        table.add_row(name, sp.scenario, str(sp.dim), str(len(sp.plants)), str(sp.budget), sp.method, sp.title)
    Console(width=max(120, shutil.get_terminal_size().columns)).print(table)


@tune_app.command("show")
def show_cmd(name: Annotated[str, typer.Argument(help="a shipped tuning spec (see spacerobot tune list)")]) -> None:
    """Print a shipped tuning spec's TOML (copy it, edit it, run it)."""
    from .spec import shipped_spec_text

    sys.stdout.write(shipped_spec_text(name))
