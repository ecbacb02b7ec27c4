"""SIGINT/SIGTERM as :class:`Interrupted`: raised, redirected, deferred — and never lost when a
finalizer or a library's bare ``except`` swallows the exception."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Iterator

import pytest

from groundstation import interrupts
from groundstation.interrupts import Interrupted


@pytest.fixture(autouse=True)
def installed() -> Iterator[None]:
    """interrupts.install(), then pytest's handlers and unraisable hook back."""
    saved = {sig: signal.getsignal(sig) for sig in interrupts.SIGNALS}
    hook = sys.unraisablehook
    interrupts.install()
    yield
    interrupts._raised.clear()  # nothing left over for the next test
    for sig, handler in saved.items():
        signal.signal(sig, handler)
    sys.unraisablehook = hook


def send(sig: int) -> None:
    """Signal this process; the handler runs at the next bytecode of the main thread."""
    os.kill(os.getpid(), sig)
    for _ in range(1000):  # give it bytecodes to run between
        pass


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_raises_interrupted_naming_it(sig: int) -> None:
    with pytest.raises(Interrupted) as raised:
        send(sig)
    assert raised.value.signum == sig
    assert raised.value.signal_name == signal.Signals(sig).name
    assert isinstance(raised.value, KeyboardInterrupt)
    with pytest.raises(Interrupted):  # it was raised: a command still running lost it
        interrupts.raise_lost()


def test_a_swallowed_interrupt_is_raised_again() -> None:
    with contextlib.suppress(BaseException):  # a library's bare except around an import
        send(signal.SIGTERM)
    with pytest.raises(Interrupted) as raised:
        interrupts.raise_lost()
    assert raised.value.signum == signal.SIGTERM
    interrupts.raise_lost()  # forgotten once raised again


class _SignalsWhenCollected:
    def __del__(self) -> None:
        send(signal.SIGINT)


def test_an_interrupt_inside_a_finalizer_is_quiet_and_raised_again(
    capsys: pytest.CaptureFixture[str],
) -> None:
    doomed = _SignalsWhenCollected()
    del doomed  # the Interrupted is raised inside __del__: Python can only report it
    assert "Exception ignored" not in capsys.readouterr().err
    with pytest.raises(Interrupted) as raised:
        interrupts.raise_lost()
    assert raised.value.signum == signal.SIGINT


def test_redirected_signals_call_back_and_the_handler_comes_back() -> None:
    seen: list[int] = []
    with interrupts.redirected(seen.append):
        send(signal.SIGTERM)
        send(signal.SIGINT)
    assert seen == [signal.SIGTERM, signal.SIGINT]
    interrupts.raise_lost()  # a callback's signal is not a lost one
    with pytest.raises(Interrupted):
        send(signal.SIGINT)
    with pytest.raises(Interrupted):
        interrupts.raise_lost()


def test_deferred_signals_wait_for_the_block() -> None:
    with interrupts.deferred() as arrived:
        send(signal.SIGINT)
        assert arrived == [signal.SIGINT]
    assert arrived == [signal.SIGINT]
