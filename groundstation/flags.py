"""The command line's flag values, checked while parsing — before anything starts.

Each check is an argparse ``type`` (one value) or a rule over parsed flags (several values);
a bad value is one line ``error: --flag: what is wrong`` and exit 2, never a traceback half
way through a flight (a log path that is a directory used to fail only after landing).

Limits:

* ports: 1–65535, and a block of consecutive ports (one per vehicle) must fit below 65536;
* ``--speed``: ``realtime``, ``max`` or a factor from 0.01 to 1000 times real time (slower
  than 0.01× a 25 s hover takes over 40 minutes; faster than 1000× no computer paces it);
* ``--seed``: a non-negative integer; ``--workers``, ``--seeds``: 1 or more;
* output files (``--log``, ``--metrics``): a file name, not a directory, whose parent exists
  as a directory we may write in or can be created.

Standard library only: the parser is built before the heavy imports.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

SPEED_MIN = 0.01
"""Slowest ``--speed`` factor (times real time)."""
SPEED_MAX = 1000.0
"""Fastest ``--speed`` factor (times real time); ``max`` is as fast as the CPU goes."""


class FlagError(Exception):
    """A flag's value (or two flags together) cannot work; ``flag`` names it for the line."""

    def __init__(self, flag: str, message: str) -> None:
        super().__init__(f"{flag}: {message}")
        self.flag = flag


def port(text: str) -> int:
    """A UDP or TCP port, 1–65535."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a port number") from None
    if not 0 < value < 65536:
        raise argparse.ArgumentTypeError(f"{value} is not a port (1–65535)")
    return value


def _integer(text: str, low: int, below: str) -> int:
    """``text`` as an integer of at least ``low``; ``below`` says what a smaller one is not."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"{value} {below}")
    return value


def seed(text: str) -> int:
    """A random seed: a non-negative integer."""
    return _integer(text, 0, "is negative; a seed is 0 or more")


def count(text: str) -> int:
    """A count of things (``--workers``, ``--seeds``): a whole number from 1."""
    return _integer(text, 1, "is not a count (1 or more)")


def speed(text: str) -> float | None:
    """``--speed``: ``realtime`` (1.0), ``max`` (None), or a factor of real time."""
    if text == "realtime":
        return 1.0
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not realtime, max or a number") from None
    if not SPEED_MIN <= value <= SPEED_MAX:  # also NaN
        raise argparse.ArgumentTypeError(
            f"{text} is outside {SPEED_MIN:g}–{SPEED_MAX:g} (times real time; or realtime, max)"
        )
    return value


def output_file(text: str) -> str:
    """A file we can create or overwrite: not a directory, in a directory we may write in
    (or one that ``mkdir -p`` can make)."""
    path = Path(text)
    if not text or text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(f"{text!r} is a directory; give a file name")
    try:
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} is a directory; give a file name")
        if path.exists() and not os.access(path, os.W_OK):
            raise argparse.ArgumentTypeError(f"{text} is not writable")
        ancestor = path.parent
        while not ancestor.exists() and ancestor != ancestor.parent:
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise argparse.ArgumentTypeError(f"{ancestor} is not a directory")
    except OSError as exc:  # a name too long, a loop of links
        raise argparse.ArgumentTypeError(f"{text}: {exc.strerror}") from None
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot create files in {ancestor}")
    return text


def check_port_block(flag: str, first: int, count: int) -> range:
    """Ports ``first`` … ``first + count − 1`` (one per vehicle), which must all exist.

    Raises:
        FlagError: the block runs past 65535.
    """
    last = first + count - 1
    if last > 65535:
        raise FlagError(
            flag, f"{first} leaves no room for {count} ports (the last would be {last} > 65535)"
        )
    return range(first, last + 1)


def check_distinct(flag: str, value: int, other_flag: str, taken: range) -> None:
    """``value`` (of ``flag``) must not be one of the ports ``other_flag`` takes.

    Raises:
        FlagError: it is.
    """
    if value in taken:
        raise FlagError(
            flag, f"{value} is taken by {other_flag} (ports {taken.start}–{taken.stop - 1})"
        )
