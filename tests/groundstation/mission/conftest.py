"""The ``check`` fixture: ``catenary check`` run in-process on a written mission."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.cli import main
from tests.groundstation.mission.support import Check, Result


@pytest.fixture
def check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Check:
    """Write a mission (text or bytes) and run ``catenary check`` on it in-process."""

    def run(content: str | bytes | None = None, *, name: str = "mission.yaml", path=None):
        target = Path(path) if path is not None else tmp_path / name
        if isinstance(content, bytes):
            target.write_bytes(content)
        elif content is not None:
            target.write_bytes(content.encode("utf-8"))
        capsys.readouterr()
        code = main(["check", str(target)])
        captured = capsys.readouterr()
        return Result(code, captured.out, captured.err, str(target))

    return run
