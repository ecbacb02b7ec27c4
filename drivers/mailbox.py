"""The hand-over between the station's thread and one vehicle's sender thread (every driver).

The station puts; the worker takes. Putting never blocks beyond a short lock (no I/O happens
under it). Three kinds of mail, taken in this order:

* **urgent** (emergency stop): jumps ahead of everything and discards queued commands and
  stream values, which must not reach the vehicle after it;
* **commands** (arm, take-off, land): first in, first out, bounded; a command may discard
  pending stream values that it supersedes (a land discards the pending setpoint);
* **latest-wins slots** (setpoints, mocap poses): one value per slot; a put overwrites the
  value not yet taken, so a slow link sends the newest value and never a backlog. Slots are
  served round-robin so a busy one cannot starve the others.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Hashable, Iterable, Sequence
from typing import NamedTuple

URGENT = "urgent"
COMMAND = "command"


class Mail(NamedTuple):
    """One item taken: ``kind`` is URGENT, COMMAND or the slot's key."""

    kind: Hashable
    value: object


class Mailbox:
    """Mail for one worker thread.

    Args:
        slots: keys of the latest-wins slots.
        max_commands: commands kept at most; further ones are dropped and counted.
    """

    def __init__(self, slots: Sequence[Hashable], max_commands: int = 32) -> None:
        self._cond = threading.Condition(threading.Lock())
        self._urgent: deque[object] = deque()
        self._commands: deque[object] = deque()
        self._max_commands = max_commands
        self._slots: dict[Hashable, object] = {}
        self._order = list(slots)
        self._next = 0
        self._closed = False
        self.overwritten = 0
        """Slot values replaced before the worker took them."""
        self.dropped = 0
        """Mail refused: commands beyond the bound, or anything put after close."""

    @property
    def closed(self) -> bool:
        """No more mail is accepted."""
        return self._closed

    def put_latest(self, key: Hashable, value: object) -> bool:
        """Store ``value`` in slot ``key``, replacing any value not yet taken."""
        with self._cond:
            if self._closed:
                self.dropped += 1
                return False
            if key not in self._order:
                raise KeyError(f"no slot {key!r}")
            if key in self._slots:
                self.overwritten += 1
            self._slots[key] = value
            self._cond.notify()
            return True

    def put(self, value: object, *, discard: Iterable[Hashable] = ()) -> bool:
        """Queue a command; first discard the pending values of the slots in ``discard``."""
        with self._cond:
            if self._closed or len(self._commands) >= self._max_commands:
                self.dropped += 1
                return False
            for key in discard:
                self._slots.pop(key, None)
            self._commands.append(value)
            self._cond.notify()
            return True

    def put_urgent(self, value: object) -> bool:
        """Queue ``value`` ahead of everything, discarding queued commands and slot values."""
        with self._cond:
            if self._closed:
                self.dropped += 1
                return False
            self._commands.clear()
            self._slots.clear()
            self._urgent.append(value)
            self._cond.notify()
            return True

    def discard(self, key: Hashable) -> None:
        """Forget the pending value of slot ``key``, if any."""
        with self._cond:
            self._slots.pop(key, None)

    def close(self) -> None:
        """Accept no more mail; pending urgent mail can still be taken, the rest is dropped."""
        with self._cond:
            self._closed = True
            self._commands.clear()
            self._slots.clear()
            self._cond.notify_all()

    def take(self, timeout_s: float | None = None) -> Mail | None:
        """The next mail, waiting up to ``timeout_s``; None on timeout or once closed and empty."""
        with self._cond:
            if not self._cond.wait_for(self._has_mail, timeout_s):
                return None
            if self._urgent:
                return Mail(URGENT, self._urgent.popleft())
            if self._commands:
                return Mail(COMMAND, self._commands.popleft())
            if not self._slots:
                return None  # closed
            return self._take_slot()

    def _has_mail(self) -> bool:
        return bool(self._urgent or self._commands or self._slots) or self._closed

    def _take_slot(self) -> Mail:
        count = len(self._order)
        for step in range(count):
            key = self._order[(self._next + step) % count]
            if key in self._slots:
                self._next = (self._next + step + 1) % count
                return Mail(key, self._slots.pop(key))
        raise AssertionError("a slot had mail")  # unreachable: _has_mail saw one
