"""The ``spacerobot`` command line called inside the test process, for help texts, listings and one-line errors.

A subprocess pays about a second of start-up (imports) per call, which made these checks a large part of the
suite's time. :func:`cli` calls the same ``spacerobot.cli.main`` as the console script, with the standard streams
captured, the same environment variables (``COLUMNS``, ``NO_COLOR``) and Python's start-up warning filters, and
returns what a subprocess would: a :class:`subprocess.CompletedProcess` with the exit status and both streams.

What stays in subprocesses: the installed console script itself, real runs and reproductions (their output
folders, their timing lines), signals (tests/test_interrupt.py, the campaign Ctrl-C test) and anything that
starts a cluster client. An exception that escapes ``main`` (a bug: ``main`` turns every error into one line)
propagates and fails the calling test with its traceback.
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
import warnings

from spacerobot.campaigns.engines import environ

__all__ = ["cli"]

#: the warning filters of a fresh interpreter started without -W options (Python 3.11 documentation, "Default
#: Warning Filter"), so that a warning the command triggers reaches stderr exactly when it would in a terminal
_STARTUP_FILTERS = (("default", DeprecationWarning, "__main__"), ("ignore", DeprecationWarning, None),
                    ("ignore", PendingDeprecationWarning, None), ("ignore", ImportWarning, None),
                    ("ignore", ResourceWarning, None))


def _print_warning(message, category, filename, lineno, file=None, line=None) -> None:
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def cli(*args: str, columns: int = 160) -> subprocess.CompletedProcess:
    """Run ``spacerobot ARGS...`` in this process; ``returncode`` is the status ``main`` exits with."""
    from spacerobot.cli import main

    out, err = io.StringIO(), io.StringIO()
    code: int = 0
    with environ(COLUMNS=str(columns), NO_COLOR="1"), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err), warnings.catch_warnings():
        warnings.resetwarnings()
        for action, category, module in reversed(_STARTUP_FILTERS):
            if module is None:
                warnings.simplefilter(action, category)  # type: ignore[arg-type]
            else:
                warnings.filterwarnings(action, category=category, module=module)  # type: ignore[arg-type]
        warnings.showwarning = _print_warning  # not pytest's recorder: printed, as in a terminal
        try:
            main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(["spacerobot", *args], code, out.getvalue(), err.getvalue())
