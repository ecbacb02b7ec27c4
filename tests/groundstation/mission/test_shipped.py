"""The shipped missions pass `catenary check`, in-process and as a process."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from groundstation.mission import load_mission
from groundstation.mission.semantics import physics_warnings
from tests.groundstation.mission.support import (
    MISSIONS,
    ROOT,
    SHIPPED,
    Check,
    edit,
    line_of,
    mission_text,
)

# --------------------------------------------------------------------------------------------
# the shipped missions


def test_the_shipped_missions_are_there() -> None:
    names = {path.stem for path in SHIPPED}
    assert {"hover", "drag_semicircle", "drag_then_roll", "roll"} <= names


@pytest.mark.parametrize("path", SHIPPED, ids=[path.stem for path in SHIPPED])
def test_every_shipped_mission_passes_check(check: Check, path: Path) -> None:
    result = check(path=path)
    assert result.code == 0, result.err
    assert result.err == ""
    lines = result.out.splitlines()
    assert not [line for line in lines if line.startswith("warning:")]
    assert lines[-1] == f"ok: {path} is valid (0 warnings)"
    mission = load_mission(path).mission
    assert lines[0].startswith(mission.name)
    assert any(line.startswith("plan: ") for line in lines)
    assert mission.name == path.stem
    assert mission.plan[0].action == "takeoff"
    assert mission.plan[-1].action == "land"


@pytest.mark.parametrize("path", SHIPPED, ids=[path.stem for path in SHIPPED])
def test_every_shipped_mission_has_no_physics_warnings(path: Path) -> None:
    assert physics_warnings(load_mission(path)) == []


CLI_MISSIONS = ["hover"]  # a few cases only: each process costs about a second


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, int, str, str]]:
    """The real command line, as a user runs it, on a few files (in parallel: it is slow)."""
    folder = tmp_path_factory.mktemp("cli")
    bad = folder / "bad.yaml"
    bad.write_text(edit(mission_text("hover"), "length_m: 1.0", "length_m: long"))
    targets = {name: MISSIONS / f"{name}.yaml" for name in CLI_MISSIONS}
    targets |= {"bad": bad, "absent": folder / "absent.yaml"}
    env = {**os.environ, "PYTHONIOENCODING": "utf-8"}
    processes = {
        key: (
            path,
            subprocess.Popen(
                [sys.executable, "-m", "groundstation.cli", "check", str(path)],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                cwd=ROOT,
                env=env,
                encoding="utf-8",
            ),
        )
        for key, path in targets.items()
    }
    runs = {}
    for key, (path, process) in processes.items():
        out, err = process.communicate(timeout=120)
        runs[key] = (path, process.returncode, out, err)
    return runs


@pytest.mark.parametrize("name", CLI_MISSIONS)
def test_cli_process_passes_a_shipped_mission(cli_runs, name: str) -> None:
    path, code, out, err = cli_runs[name]
    assert (code, err) == (0, "")
    assert out.splitlines()[-1] == f"ok: {path} is valid (0 warnings)"
    assert "warning:" not in out


def test_cli_process_rejects_a_malformed_mission_in_one_line(cli_runs) -> None:
    path, code, out, err = cli_runs["bad"]
    text = path.read_text()
    assert (code, out) == (2, "")
    line = line_of(text, "length_m: long")
    assert err == f"error: {path}:{line}: cable.length_m: input should be a valid number\n"


def test_cli_process_rejects_a_missing_file_in_one_line(cli_runs) -> None:
    path, code, out, err = cli_runs["absent"]
    assert (code, out) == (2, "")
    assert err == f"error: {path}: no such file\n"
