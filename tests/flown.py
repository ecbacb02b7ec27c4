"""Shipped missions flown once per test session through the real command line.

Several modules read the log of the same flight (replay, reader, CLI output): each asks
:func:`flown_log` for it, and the first to ask flies it. The logs are read-only to the tests.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class FlownLog:
    """`catenary fly MISSION --headless --speed max --quiet --log PATH` as it ended."""

    path: Path
    stdout: str


_FLOWN: dict[str, FlownLog] = {}


def flown_log(mission: str, tmp_path_factory: pytest.TempPathFactory) -> FlownLog:
    """The log of ``missions/<mission>.yaml`` flown headless at maximum speed (once a session)."""
    if mission not in _FLOWN:
        path = tmp_path_factory.mktemp(f"flown-{mission}") / f"{mission}.mcap"
        command = [sys.executable, "-m", "groundstation.cli", "fly", f"missions/{mission}.yaml"]
        command += ["--headless", "--speed", "max", "--quiet", "--log", str(path)]
        result = subprocess.run(
            command, cwd=ROOT, capture_output=True, text=True, timeout=600, check=False
        )
        assert result.returncode == 0, result.stdout + result.stderr
        _FLOWN[mission] = FlownLog(path, result.stdout)
    return _FLOWN[mission]
