"""The ``spacerobot`` command line: ``reproduce``, ``run``, ``animate``, ``list``, ``show``.

Exit status: 0 on success; 1 when a ``run`` did not complete (diverged, left the funnel, ...: its results are
still written); 2 for invalid input (a missing, unreadable or invalid scenario file, an unknown name, a bad
option); 3 for an unexpected internal error; 130 when interrupted (Ctrl-C, SIGINT: the output folder is left as
it was), 143 when stopped by SIGTERM (the same ending); 141 when stdout's reader left before the end (the command
still does all its work, a run writes its folder). Every error is one line on stderr, never a traceback.

The CLI only writes files, so it selects Matplotlib's non-interactive Agg backend before anything imports
Matplotlib; the library itself never chooses a backend.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import threading
import time
import traceback
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer

from . import _start_guard
from ._console import EXIT_BROKEN_PIPE, ReaderSafeStdout, quiet_broken_pipe
from .errors import (
    ChatterWarning,
    ConfigError,
    InputDelayWarning,
    Interrupted,
    ResolutionWarning,
    SimulationError,
    WorkersLostError,
    warm_up_run,
)

EXIT_OK, EXIT_RUN_FAILED, EXIT_INVALID, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_INTERRUPTED = 130  #: 128 + SIGINT, the shell's convention

app = typer.Typer(
    name="spacerobot",
    help="Simulate a free-floating space robot and reproduce Ai et al., Aerospace 2025, 12, 593.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _print_version(value: bool) -> None:
    if value:
        from ._version import __version__

        print(f"spacerobot {__version__}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _top_level(
    version: Annotated[bool, typer.Option("--version", is_eager=True, callback=_print_version,
                                          help="print the version and exit")] = False,
) -> None:
    """Simulate a free-floating space robot and reproduce Ai et al., Aerospace 2025, 12, 593."""


class RunFailedError(Exception):
    """A single run did not complete (its outputs are written; the exit status says so)."""


def _err(msg: str) -> None:
    line = " ".join(str(msg).split())
    sys.stderr.write(f"spacerobot: error: {line}\n")
    sys.stderr.flush()


# -- reproduce -------------------------------------------------------------------------------------------------
@app.command()
def reproduce(
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder (replaced whole at the end)")] = Path(
        "results"),
    quick: Annotated[bool, typer.Option("--quick", help="shortened runs (3 s, Ts = 1.5 s) to test the pipeline")
                     ] = False,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="worker processes (default: cores)")
                    ] = None,
    actuator_limit: Annotated[float, typer.Option(
        "--actuator-limit", help="the report's actuator limit on every coordinate [N m]")] = 100.0,
) -> None:
    """Run the paper's Examples 1-4 and write figures, metrics, claims and report.html into OUT."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    from ._progress_bar import progress_bar
    from .experiments import reproduce as run_all

    t0 = time.perf_counter()
    with progress_bar(TextColumn("{task.description:<12}"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("{task.fields[item]}"), TimeElapsedColumn()) as prog:
        tasks: dict[str, Any] = {}

        def cb(phase: str, item: str, done: int, total: int) -> None:
            if phase not in tasks:
                tasks[phase] = prog.add_task(phase, total=total, item="")
            prog.update(tasks[phase], completed=done, total=total, item=item)

        rep = run_all(out, quick=quick, jobs=jobs, actuator_limit=actuator_limit, progress=cb)
    stopped = [f"{n} ({m.status} at t = {m.status_time:.3g} s)" for n, m in rep.metrics.items() if not m.completed]
    counts: dict[str, dict[str, int]] = {}
    for setting, results in rep.claims.items():
        for c in results:
            counts.setdefault(setting, {}).setdefault(c.verdict.verdict, 0)
            counts[setting][c.verdict.verdict] += 1
    print(f"wrote {rep.out / 'report.html'} ({len(rep.metrics)} runs, {len(rep.figures)} figures) in "
          f"{time.perf_counter() - t0:.1f} s")
    if stopped:
        print("runs that stopped early (reported as results): " + "; ".join(stopped))
    for setting, cnt in counts.items():
        print(f"claims, NNFT {setting} gains: " + ", ".join(f"{n} {v}" for v, n in cnt.items()))


# -- run ---------------------------------------------------------------------------------------------------------
AFTER_TS_METRICS = ("rmse_after_ts", "max_abs_error_after_ts", "in_funnel_after_ts")


def _cell(metric: str, v: float) -> str:
    """A table cell: n/a for an after-Ts metric that does not apply (NaN), yes/no for the funnel check."""
    if metric in AFTER_TS_METRICS and v != v:
        return "n/a"
    if metric == "in_funnel_after_ts":
        return str(bool(v))
    return f"{v:.4g}"


def _timed_run(sc: Any) -> tuple[Any, float, float]:
    """Simulate ``sc``; returns (result, compile/load time, simulation time) [s].

    Numba compiles the closed-loop driver for a controller type on the first call in a process (or loads it from
    its cache), and that call would count the compilation as simulation. So one step of the same configuration
    (same controller, actuator, method; t_final = record_dt = dt) runs first: its wall time is reported as
    compile/load, and the full run's wall time, with the code already loaded, as simulation.
    """
    dt = sc.solver.dt
    with warnings.catch_warnings():  # chatter: said once already, as a one-line note (scenario_notes)
        warnings.simplefilter("ignore", ChatterWarning)
        t0 = time.perf_counter()
        with warm_up_run():
            sc.simulate(t_final=dt, record_dt=dt)
        t1 = time.perf_counter()
        res = sc.simulate()
    return res, t1 - t0, time.perf_counter() - t1


def _run_figures(sc: Any, res: Any, funnel: Any, figs: Path) -> list[str]:
    """Draw ``spacerobot run``'s figures of ``res`` into ``figs`` (PNG and SVG); returns their names."""
    from .control.base import controller_label
    from .motion_figures import motion_figures
    from .plotting import (
        Curve,
        error_figure,
        save_figure,
        states_figure,
        torque_figure,
        tracking_figure,
        weights_figure,
    )

    curve = Curve(res, controller_label(sc.controller_type), None)
    save_figure(tracking_figure([curve], f"{sc.name}: tracking"), figs, "tracking")
    save_figure(error_figure([curve], funnel, f"{sc.name}: errors"), figs, "errors")
    save_figure(torque_figure(curve, f"{sc.name}: control input", None), figs, "torque")
    names = ["tracking", "errors", "torque"]
    if res.weights() is not None:  # the state is NN weights (labelled W[node,joint]): norms and weights
        save_figure(weights_figure(curve, f"{sc.name}: controller state"), figs, "weights")
        names.append("weights")
    elif res.z.shape[1]:  # any other internal state (a user's integrator, ...): res.plot("states")'s view
        save_figure(states_figure(curve, f"{sc.name}: controller state"), figs, "states")
        names.append("states")
    return names + motion_figures(sc, res, figs)  # hand_path (task-space reference), base_drift (free base)


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="a scenario TOML file (or the name of a shipped scenario)")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="output folder (default: results-<name>)")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", metavar="PATH=VALUE",
        help="change one value of the scenario, e.g. --set solver.t_final=10 --set plant.masses[1]=5 (VALUE in "
             "TOML: quote strings, --set 'name=\"pd_heavy\"'; switching rk4 to dopri5 takes --set "
             "solver.rtol=1e-6 --set solver.atol=1e-8 too); repeatable")] = None,
    figures: Annotated[bool, typer.Option(
        "--figures/--no-figures",
        help="draw the figures (PNG and SVG) into OUT/figures; --no-figures writes everything else, the same, "
             "without loading Matplotlib (about 4 s less per run, for scripted use)")] = True,
) -> None:
    """Simulate one scenario; write its result, metrics (CSV, JSON) and figures into OUT."""
    from ._manifest import package_version
    from .experiments import check_funnel, check_replaceable, commit_folder, tmp_sibling
    from .metrics import UNITS, compute_metrics, write_metrics
    from .motion_figures import motion_summary
    from .scenarios import environment_summary, load, load_shipped, scenario_notes, shipped_names

    overrides = list(set_ or [])
    p = Path(scenario)
    if p.suffix == "" and not p.exists() and scenario in shipped_names():
        sc = load_shipped(scenario, overrides=overrides)
    elif not p.exists():
        from ._toml_files import shipped_stems
        from .scenarios.load import no_such_input

        raise no_such_input(scenario, "scenario", shipped_names(), "spacerobot list", (
            ("campaign", "spacerobot campaign", shipped_stems("spacerobot.campaigns")),
            ("tuning spec", "spacerobot tune", shipped_stems("spacerobot.tuning"))))
    else:
        sc = load(p, overrides=overrides)
    dest = Path(out) if out is not None else Path(f"results-{sc.name}")
    dest = dest.resolve()
    check_replaceable(dest)
    funnel = check_funnel(sc)
    notes = scenario_notes(sc, funnel=funnel)
    for note in notes:  # on stdout, with the summary: stderr carries only the one-line error, if any
        print(f"warning: {note}", flush=True)
    environment = environment_summary(sc)
    if environment is not None:
        print(f"environment: {environment}", flush=True)
    tmp = tmp_sibling(dest)
    try:
        res, compile_s, wall = _timed_run(sc)
        res.save(tmp / "result.npz")
        (tmp / "scenario.toml").write_text(sc.to_toml(), encoding="utf-8")
        rm = compute_metrics(res, run=sc.name, funnel=funnel, t_final=sc.solver.t_final)
        write_metrics([rm], tmp)
        drawn = _run_figures(sc, res, funnel, tmp / "figures") if figures else []
        motion = motion_summary(sc, res)  # hand path (task-space reference), base drift (free base)
        (tmp / "run.json").write_text(json.dumps({
            "spacerobot_version": package_version(), "scenario": sc.name, "source": sc.source, "overrides": overrides,
            "status": res.status,
            "message": res.message, "stats": res.stats, "wall_s": wall, "compile_load_s": compile_s,
            "environment": environment, "figures": drawn, **({"motion": motion} if motion else {}),
            "notes": notes + [n for n in rm.notes if n not in notes]}, indent=1), encoding="utf-8")
        commit_folder(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{sc.name}: {res.status}" + (f" at t = {res.status_time:.4g} s" if not res.ok else ""))
    table.add_column("metric")
    for name in rm.joints:
        table.add_column(name, justify="right")
    for metric in ("rmse", "rmse_after_ts", "variance", "max_abs_error_after_ts", "settling_time",
                   "in_funnel_after_ts", "peak_command", "peak_torque", "effort", "total_variation"):
        unit = f" [{UNITS[metric]}]" if UNITS[metric] else ""
        table.add_row(metric + unit, *[_cell(metric, v) for v in rm.values(metric)])
    Console().print(table)
    for note in rm.notes:
        print(f"n/a: {note}")
    for key, value in motion.items():
        print(f"{key}: {value:.4g}")
    print(f"wrote {dest}: {wall:.2f} s of simulation, {compile_s:.2f} s to compile/load the compiled code "
          "(a one-step warm-up run)")
    if not res.ok:
        raise RunFailedError(f"{sc.name}: {res.message} (results written to {dest})")


# -- animate -----------------------------------------------------------------------------------------------------
@app.command()
def animate(
    result: Annotated[Path, typer.Argument(help="a result.npz written by `spacerobot run`, or its folder")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="output .mp4 or .gif (default: RESULT.mp4)")
                   ] = None,
    fps: Annotated[float, typer.Option("--fps", help="frames per second")] = 30.0,
    speed: Annotated[float, typer.Option("--speed", help="simulated seconds per second of video")] = 1.0,
    ghost: Annotated[bool, typer.Option("--ghost/--no-ghost", help="draw the desired configuration")] = False,
    errors: Annotated[bool, typer.Option("--errors/--no-errors", help="add a panel of the errors")] = False,
) -> None:
    """Write an MP4 (or GIF) of a simulated run."""
    from .animation import animate as write
    from .result import SimulationResult

    result = result / "result.npz" if result.is_dir() else result
    res = SimulationResult.load(result)
    t0 = time.perf_counter()
    path = write(res, out if out is not None else result.with_suffix(".mp4"), fps=fps, speed=speed, ghost=ghost,
                 errors_inset=errors)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) in {time.perf_counter() - t0:.1f} s")


# -- list / show ---------------------------------------------------------------------------------------------------
@app.command("list")
def list_() -> None:
    """List the scenarios shipped with the package."""
    from rich.console import Console
    from rich.table import Table

    from .scenarios import environment_summary, shipped_names, shipped_path, summarize

    table = Table(title="shipped scenarios (spacerobot show NAME prints one)")
    names = shipped_names()
    for col in ("name", "controller", "links", "q0 [rad]", "t_final [s]", "environment", "title"):
        # a name is what `show` and `run` take: never cut short (the other columns wrap instead)
        table.add_column(col, **({"min_width": max(map(len, names)), "no_wrap": True} if col == "name" else {}))
    for name in names:
        sc = summarize(shipped_path(name))  # the listing's facts only: nothing compiled (tests: the same as load)
        q0 = f"{sc.q0[0]:g} (all)" if len(set(sc.q0.tolist())) == 1 else ", ".join(f"{x:g}" for x in sc.q0)
        table.add_row(name, sc.controller_type, str(sc.n_dof - 1), q0,
                      f"{sc.t_final:g}", environment_summary(sc, short=True) or "-", sc.title)
    Console(width=max(120, shutil.get_terminal_size().columns)).print(table)


@app.command()
def show(name: Annotated[str, typer.Argument(help="a shipped scenario name (see spacerobot list)")]) -> None:
    """Print a shipped scenario's TOML (copy it, edit it, run it with `spacerobot run`)."""
    from .scenarios import shipped_text

    sys.stdout.write(shipped_text(name))


# -- campaign ------------------------------------------------------------------------------------------------------
from .campaigns.cli import campaign_app  # noqa: E402 (the group lives with the campaigns)

app.add_typer(campaign_app, name="campaign")

# -- tune ----------------------------------------------------------------------------------------------------------
from .tuning.cli import tune_app  # noqa: E402 (the group lives with the tuning package)

app.add_typer(tune_app, name="tune")


# -- entry point ---------------------------------------------------------------------------------------------------
class _Interrupt:
    """SIGINT handling that survives Numba's compiler.

    It remembers the signal, so that an interruption is reported as one even when a library turns the
    KeyboardInterrupt into another exception (Numba, interrupted while compiling, can raise a RuntimeError
    later). And it does not raise inside llvmlite's Python callbacks, which LLVM calls through ctypes: an
    exception there is printed as a traceback and swallowed, and the compilation goes on. Instead it retries
    every 50 ms (SIGALRM) until the main thread is out of llvmlite.
    """

    received = False
    RETRY_S = 0.05
    #: the exit status of the interruption: 130 for SIGINT, 143 for SIGTERM (128 + the signal, the shell's rule)
    status = EXIT_INTERRUPTED
    _previous_term: Any = None

    @classmethod
    def term_handler(cls, signum: int, frame: Any) -> None:
        """SIGTERM (a scheduler's or `kill`'s stop) ends the command as Ctrl-C does, so that the work done is kept
        and recorded (a campaign's or tuning run's session says "interrupted"), with status 143. Before, Python's
        default action killed it at once: nothing recorded, nothing said."""
        cls.status = 128 + signum
        cls.handler(signum, frame)

    @classmethod
    def handler(cls, signum: int, frame: Any) -> None:
        cls.received = True
        if cls._in_llvmlite(frame) and hasattr(signal, "setitimer"):
            signal.signal(signal.SIGALRM, cls.handler)
            signal.setitimer(signal.ITIMER_REAL, cls.RETRY_S)
            return
        raise KeyboardInterrupt

    @staticmethod
    def _in_llvmlite(frame: Any) -> bool:
        while frame is not None:
            if f"{os.sep}llvmlite{os.sep}" in frame.f_code.co_filename:
                return True
            frame = frame.f_back
        return False

    @classmethod
    def uninstall(cls, previous: Any) -> None:
        if hasattr(signal, "setitimer"):
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, previous)
        if cls._previous_term is not None:
            signal.signal(signal.SIGTERM, cls._previous_term)
            cls._previous_term = None

    @classmethod
    def install(cls) -> Any:
        """Install the handler (main thread only); returns the previous handler, or None.

        A process that started with SIGINT ignored keeps it ignored (None), as Python itself does: POSIX shells
        start a script's background commands (``spacerobot campaign a.toml &``) that way, so that a Ctrl-C for
        the script's foreground command does not stop them."""
        cls.received = False
        cls.status = EXIT_INTERRUPTED
        if threading.current_thread() is not threading.main_thread():
            return None
        if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
            cls._previous_term = signal.signal(signal.SIGTERM, cls.term_handler)
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            return None
        return signal.signal(signal.SIGINT, cls.handler)

    @classmethod
    def caused(cls, exc: BaseException) -> bool:
        """True if a SIGINT arrived or ``exc`` was raised while handling (or because of) a KeyboardInterrupt."""
        seen: set[int] = set()
        e: BaseException | None = exc
        while e is not None and id(e) not in seen:
            if isinstance(e, KeyboardInterrupt):
                return True
            seen.add(id(e))
            e = e.__cause__ or e.__context__
        return cls.received


def _use_agg_backend() -> None:
    """Select Matplotlib's Agg backend for this process (and its workers) before anything imports Matplotlib."""
    if "matplotlib" in sys.modules:  # main() called from Python: switch, as the CLI would have chosen at start
        import matplotlib

        matplotlib.use("Agg")
    else:
        os.environ["MPLBACKEND"] = "Agg"


def _working_folder_importable() -> None:
    """Let a scenario name a controller module in the folder the command runs from (``type =
    "my_controllers:ComputedTorque"``, docs/custom-controllers.md), as ``python -m`` would.

    The ``spacerobot`` console script puts its own ``bin`` folder on ``sys.path``, not the working folder, so
    without this such a module imported only with ``PYTHONPATH=.``. The folder is appended, as an absolute path:
    a file there never shadows an installed package, and the campaign's spawned workers (which receive this
    ``sys.path``) find the module from any folder. A Dask cluster's workers need the module installed.
    """
    cwd = os.getcwd()
    if "" not in sys.path and cwd not in sys.path:
        sys.path.append(cwd)


def _interrupted(exc: BaseException | None = None) -> None:
    """Exit 130 (143 after SIGTERM) with one line: what the interrupted command kept (an :class:`Interrupted`
    among ``exc``'s causes says it), else that the output folder was left as it was."""
    seen: set[int] = set()
    e = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, Interrupted) and str(e):
            _err(str(e))
            sys.exit(_Interrupt.status)
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    if Interrupted.last:  # typer caught it and returned 130: the message it carried
        _err(Interrupted.last)
        sys.exit(_Interrupt.status)
    _err("interrupted; the output folder was left as it was")
    sys.exit(_Interrupt.status)


def main(argv: list[str] | None = None) -> None:
    """Console entry point: run the app and turn every error into one line on stderr and an exit status."""
    args = sys.argv[1:] if argv is None else argv
    _use_agg_backend()
    _working_folder_importable()
    _start_guard.uninstall()  # the start-up window is over: from here on this handler says what was kept
    previous = _Interrupt.install()
    Interrupted.last = ""
    shown = warnings.showwarning
    warnings.showwarning = _one_line_warning(shown)
    real_stdout = sys.stdout
    out = sys.stdout = ReaderSafeStdout(real_stdout)  # a reader that leaves early never stops the work
    try:
        try:
            _main(args)
        except SystemExit as exc:
            out.flush()
            if out.reader_gone and exc.code in (0, None):  # done, but the reader did not read it all
                raise SystemExit(EXIT_BROKEN_PIPE) from None
            raise
        out.flush()
        if out.reader_gone:
            raise SystemExit(EXIT_BROKEN_PIPE)
    finally:
        sys.stdout = real_stdout
        warnings.showwarning = shown
        if previous is not None:
            _Interrupt.uninstall(previous)


#: spacerobot's own warnings: the command line prints each as one line ("warning: ..."), without a source line
_OWN_WARNINGS = (ChatterWarning, InputDelayWarning, ResolutionWarning)


_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep


def _one_line_warning(default: Any) -> Any:
    """A ``warnings.showwarning`` that prints spacerobot's own warnings as one line, each text once per command
    (a campaign's workers raise the same warning for many runs), and passes the others on.

    spacerobot's own: its warning classes, and any warning issued from its source files (a configuration check's
    plain UserWarning, such as the funnel's order = 1 note)."""
    said: set[str] = set()

    def show(message: Any, category: type[Warning], filename: str, lineno: int, file: Any = None,
             line: str | None = None) -> None:
        own = issubclass(category, _OWN_WARNINGS) or (
            issubclass(category, UserWarning) and os.path.abspath(filename).startswith(_PACKAGE_DIR))
        if not own:
            default(message, category, filename, lineno, file, line)
            return
        text = " ".join(str(message).split())
        if text not in said:
            said.add(text)
            (file or sys.stderr).write(f"warning: {text}\n")
    return show


def _traceback_when_debugging(exc: BaseException) -> None:
    """With SPACEROBOT_DEBUG set, the error's traceback (and those of its causes: your own controller's or
    module's exception behind a one-line ConfigError) on stderr, after the one-line message."""
    if os.environ.get("SPACEROBOT_DEBUG"):
        traceback.print_exception(exc, file=sys.stderr)


def _main(args: list[str]) -> None:
    try:
        rv = app(args=args, prog_name="spacerobot", standalone_mode=False)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort as exc:  # click turns a KeyboardInterrupt (or EOF at a prompt) into Abort
        if _Interrupt.caused(exc):
            _interrupted(exc)
        _err("aborted")
        sys.exit(EXIT_INTERRUPTED)
    except KeyboardInterrupt as exc:
        _interrupted(exc)
    except typer.TyperException as exc:  # click's usage errors (typer vendors click)
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            sys.stdout.write(ctx.get_help() + "\n")
            sys.exit(EXIT_INVALID)
        # the command as typed, subcommands included (spacerobot campaign replay), not only the last word
        where = f" (see '{ctx.command_path} --help')" if ctx is not None else " (see 'spacerobot --help')"
        _err(exc.format_message() + where)
        sys.exit(EXIT_INVALID)
    except ConfigError as exc:
        if _Interrupt.caused(exc):
            _interrupted()
        _err(str(exc))
        _traceback_when_debugging(exc)
        sys.exit(EXIT_INVALID)
    except (RunFailedError, SimulationError) as exc:
        if _Interrupt.caused(exc):
            _interrupted()
        _err(str(exc))
        _traceback_when_debugging(exc)
        sys.exit(EXIT_RUN_FAILED)
    except BrokenPipeError:  # stdout's reader is gone (`spacerobot list | head -3`): the work is done, say nothing
        quiet_broken_pipe()
    except OSError as exc:
        if _Interrupt.caused(exc):
            _interrupted()
        _err(f"{exc.strerror or exc}{': ' + str(exc.filename) if exc.filename else ''}")
        _traceback_when_debugging(exc)
        sys.exit(EXIT_INTERNAL)
    except WorkersLostError as exc:  # the workers failed, not spacerobot: no "internal error"
        if _Interrupt.caused(exc):
            _interrupted()
        _err(str(exc))
        _traceback_when_debugging(exc)
        sys.exit(EXIT_INTERNAL)
    except Exception as exc:
        if _Interrupt.caused(exc):
            _interrupted()
        _err(f"internal error ({type(exc).__name__}): {exc}")
        _traceback_when_debugging(exc)
        sys.exit(EXIT_INTERNAL)
    if _Interrupt.received or rv == EXIT_INTERRUPTED:  # typer returns 130 for a KeyboardInterrupt it caught
        _interrupted()
    sys.exit(rv if isinstance(rv, int) else EXIT_OK)


if __name__ == "__main__":  # pragma: no cover
    main()
