"""Ctrl-C and SIGTERM as one exception, from the first line of the command on.

Python turns SIGINT into a ``KeyboardInterrupt`` (a traceback when nobody catches it) and
leaves SIGTERM to kill the process outright (exit −15, no log closed). The command line calls
:func:`install` before its heavy imports (PyBullet, viser), so from then on both signals
raise :class:`Interrupted` in the main thread and the command exits 130 with one line. Code
that must not be cut in the middle — flying (the station lands first), closing a flight log —
routes the signals elsewhere for a while with :func:`redirected` or :func:`deferred`.

A raised exception can be lost: a signal that lands inside a finalizer (``__del__``, a weakref
callback) or inside a library's bare ``except:`` around an import is printed as "Exception
ignored" or swallowed, and the command would carry on (measured: a Ctrl-C while importing, and
a whole mission flown). So every signal is also noted, and :func:`raise_lost` raises it
again where the command goes on to something long (before flying, before serving, at the end
of the command). Finalizers' reports of an ``Interrupted`` are not printed.

This module imports only the standard library: it has to be cheap to import.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that interrupt a command."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived. A ``KeyboardInterrupt``, so asyncio and threads treat a
    SIGTERM exactly like a Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    @property
    def signal_name(self) -> str:
        """``SIGINT`` or ``SIGTERM``."""
        return signal.Signals(self.signum).name


_raised: list[int] = []
"""Signals raised as :class:`Interrupted` so far (main thread only)."""


def _raise(signum: int, _frame: FrameType | None) -> None:
    _raised.append(signum)
    raise Interrupted(signum)


def raise_lost() -> None:
    """Raise :class:`Interrupted` again if a signal was raised and we are still running: its
    exception was lost (one that was not would have ended the command).

    Raises:
        Interrupted: for the first such signal (all are then forgotten).
    """
    if _raised:
        first = _raised[0]
        _raised.clear()
        raise Interrupted(first)


def install() -> None:
    """From now on SIGINT and SIGTERM raise :class:`Interrupted` (main thread only), and a
    finalizer's ``Interrupted`` is not printed (the signal stays noted for :func:`raise_lost`)."""
    for sig in SIGNALS:
        signal.signal(sig, _raise)
    previous = sys.unraisablehook

    def quiet_interrupts(unraisable: sys.UnraisableHookArgs) -> None:
        if not isinstance(unraisable.exc_value, Interrupted):
            previous(unraisable)

    sys.unraisablehook = quiet_interrupts


@contextmanager
def redirected(callback: Callable[[int], None]) -> Iterator[None]:
    """Inside the block the signals call ``callback(signum)`` instead of raising.

    The callback runs in the main thread between two bytecodes, like another thread would:
    it may set flags or call ``loop.call_soon_threadsafe``, nothing that takes a lock the
    main thread may hold. The previous handlers come back when the block ends.
    """
    previous = {sig: signal.getsignal(sig) for sig in SIGNALS}
    for sig in SIGNALS:
        signal.signal(sig, lambda signum, _frame: callback(signum))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextmanager
def deferred() -> Iterator[list[int]]:
    """Inside the block the signals are only noted, in the list it yields, for the caller to
    act on once the block is done.

    For work that must finish once begun (closing a flight log: a half-written file is worse
    than a late exit).
    """
    arrived: list[int] = []
    with redirected(arrived.append):
        yield arrived
