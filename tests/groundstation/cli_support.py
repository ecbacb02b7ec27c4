"""Running ``catenary`` in the test's own process: its exit code and what it printed."""

from __future__ import annotations

import signal
from collections.abc import Iterator

import pytest

from groundstation.cli import main


@pytest.fixture(autouse=True)
def _signal_handlers_back() -> Iterator[None]:
    """main() takes over SIGINT and SIGTERM; give pytest its own back."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of ``catenary ARGV`` (argparse exits through SystemExit)."""
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    out, err = capsys.readouterr()
    return code, out, err
