"""Standard output whose reader may go away (``catenary log info F | head``).

When the reader of a pipe closes it, the next write raises ``BrokenPipeError`` (Python ignores
SIGPIPE), and at exit Python's flush of stdout raises it again as an "Exception ignored"
report. Python's documentation (the ``signal`` module, "Note on SIGPIPE") recommends sending
the rest of stdout to the null device: :func:`discard_stdout`. The command line does that for
every command and exits :data:`EXIT_BROKEN_PIPE`; a flight does it in :func:`say` and flies
on (a pager must not cut a flight short), with the exit code of the mission.

This module imports only the standard library.
"""

from __future__ import annotations

import os
import signal
import sys

EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE
"""The shell's status of a command killed by SIGPIPE (141), as ``yes | head`` leaves."""


def discard_stdout() -> None:
    """From now on whatever is written to stdout (fd 1, and Python's buffer) goes nowhere."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    finally:
        os.close(devnull)


def say(*lines: str) -> None:
    """Print ``lines`` on stdout at once (flushed); if its reader has gone, discard stdout."""
    try:
        for line in lines:
            print(line, flush=True)
    except BrokenPipeError:
        discard_stdout()
