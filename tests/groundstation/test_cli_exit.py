"""How the `catenary` console script ends: with :func:`main`'s code, its output whole, and
without the interpreter's last walk over the heap (:func:`groundstation.cli.run`)."""

from __future__ import annotations

import gc
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from groundstation import cli
from tests.heap import is_walked

ROOT = Path(__file__).resolve().parents[2]


def test_the_console_script_is_run() -> None:
    (script,) = entry_points(group="console_scripts", name="catenary")
    assert script.value == "groundstation.cli:run"


def test_run_exits_with_main_s_code_and_leaves_the_heap_frozen(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(cli, "main", lambda: 3)
    made_here = ["an object the collector tracks"]
    assert is_walked(made_here)
    try:
        with pytest.raises(SystemExit) as stop:
            cli.run()
        assert stop.value.code == 3
        assert not is_walked(made_here)
    finally:
        gc.unfreeze()


EXITING = """
import atexit, sys
from groundstation import cli

def main():
    atexit.register(lambda: sys.stderr.write("exit handler ran"))
    sys.stdout.write("no newline, not flushed")
    return 4

cli.main = main
cli.run()
"""


def test_a_frozen_exit_still_flushes_the_output_and_runs_the_exit_handlers() -> None:
    result = subprocess.run(
        [sys.executable, "-c", EXITING], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 4
    assert result.stdout == "no newline, not flushed"
    assert result.stderr == "exit handler ran"
