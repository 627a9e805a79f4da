"""The command line's stdout when its reader may leave early (``spacerobot list | head -3``, ``spacerobot run ... |
head``): writes after the reader closed the pipe go nowhere instead of raising, so the command finishes its work
(a run still writes its folder), and it then ends quietly with status 141 (128 + SIGPIPE, what a shell reports
for a command a closed pipe stopped). Without it a run died at its first note, before writing its folder, and
rich or click made that a silent status 1, which the command line documents as "a run that did not complete"."""

from __future__ import annotations

import os
import sys
from typing import Any

EXIT_BROKEN_PIPE = 141  #: 128 + SIGPIPE


def _to_devnull(stream: Any) -> None:
    """Point ``stream``'s file descriptor at /dev/null: the interpreter's own flush at exit would fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
    except (OSError, ValueError, AttributeError):  # no real file behind it (captured): nothing to redirect
        pass


def quiet_broken_pipe() -> None:
    """Exit 141 quietly for a BrokenPipeError that escaped :class:`ReaderSafeStdout` (a write that went around it)."""
    _to_devnull(sys.stdout)
    raise SystemExit(EXIT_BROKEN_PIPE)


class ReaderSafeStdout:
    """``sys.stdout`` for one command: a write or flush after the reader closed the pipe points the stream at
    /dev/null and sets :attr:`reader_gone`, instead of raising BrokenPipeError; everything else is the stream's."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream
        self.reader_gone = False

    def write(self, text: str) -> int:
        if not self.reader_gone:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._gone()
        return len(text)

    def flush(self) -> None:
        if not self.reader_gone:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._gone()

    def _gone(self) -> None:
        self.reader_gone = True
        _to_devnull(self._stream)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)
