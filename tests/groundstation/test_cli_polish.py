"""The command line's rough edges (issue 12, item 10): no sub-command, a flight log given as a
mission, a reader that stops early (``| head``), what ``--quiet`` prints, the report's default
folder, no empty log when the lab never answered, Ctrl-C while waiting for Start."""

from __future__ import annotations

import gc
import json
import re
import signal
import subprocess
import sys
from asyncio.selector_events import BaseSelectorEventLoop
from pathlib import Path

import numpy as np
import pytest

from groundstation import interrupts
from groundstation.flight import ProgressPrinter, new_loop
from groundstation.output import EXIT_BROKEN_PIPE
from groundstation.reports import State, TickReport
from groundstation.types import MocapFrame, Pose
from tests.flown import flown_log
from tests.groundstation.cli_support import _signal_handlers_back, run  # noqa: F401
from tests.groundstation.dashboard.browser_support import free_port

ROOT = Path(__file__).resolve().parents[2]
CATENARY = [sys.executable, "-m", "groundstation.cli"]
MCAP_MAGIC = b"\x89MCAP0\r\n"  # the MCAP specification's first bytes of a file


@pytest.mark.parametrize(
    ("argv", "commands"),
    [
        ([], ["check", "fly", "log", "replay", "sim", "sweep", "report"]),
        (["log"], ["info", "recover"]),
        (["sim"], ["serve"]),
    ],
    ids=["catenary", "log", "sim"],
)
def test_a_command_alone_lists_its_commands_and_exits_2(
    argv: list[str], commands: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    # Before: "error: catenary: the following arguments are required: COMMAND" and no list.
    code, out, err = run(argv, capsys)
    assert code == 2
    assert out == ""
    assert "error" not in err
    listed = {line.split()[0] for line in err.splitlines() if re.match(r" {4}\S", line)}
    assert listed == set(commands), err


@pytest.mark.parametrize("name", ["flight.mcap", "flight.bin"], ids=["suffix", "magic-bytes"])
@pytest.mark.parametrize("command", [["fly"], ["check"], ["sim", "serve"]], ids=" ".join)
def test_a_flight_log_given_as_a_mission_says_how_to_replay_it(
    name: str, command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Before: "error: FILE: is not UTF-8 text".
    log = tmp_path / name
    log.write_bytes(MCAP_MAGIC + bytes(range(256)))
    code, out, err = run([*command, str(log)], capsys)
    assert code == 2
    assert err == (
        f"error: {log}: this is a flight log, not a mission: replay it with "
        f"'catenary replay {log}'\n"
    )
    assert out == ""


def test_a_mission_named_like_a_mission_is_still_checked(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, _ = run(["check", "missions/hover.yaml"], capsys)
    assert code == 0 and "ok: missions/hover.yaml is valid" in out


def closed_stdout(*args: str) -> tuple[int, str]:
    """Run ``catenary ARGS`` with its stdout's reader gone before it writes (as ``| head``
    leaves it once head has its lines); exit code and stderr."""
    process = subprocess.Popen(
        [*CATENARY, *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert process.stdout is not None and process.stderr is not None
    process.stdout.close()
    with process.stderr:
        err = process.stderr.read()
    process.wait(timeout=60)
    return process.returncode, err


def test_check_into_a_reader_gone_is_a_quiet_exit() -> None:
    # Before: a BrokenPipeError traceback (or "Exception ignored ... BrokenPipeError").
    code, err = closed_stdout("check", "missions/drag_then_roll.yaml")
    assert code == EXIT_BROKEN_PIPE, err
    assert err == ""


@pytest.fixture(scope="module")
def quiet_flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """hover flown --quiet --headless --speed max: its log and stdout."""
    flown = flown_log("hover", tmp_path_factory)
    return flown.path, flown.stdout


@pytest.mark.slow
def test_quiet_prints_only_the_log_the_table_and_the_outcome(quiet_flight: tuple[Path, str]):
    # Before: "flying hover in the simulated lab (...)" first. (PyBullet's build line goes to
    # stderr since pybullet 3.0.8; were it on stdout, this would catch it too.)
    log, out = quiet_flight
    lines = out.splitlines()
    assert lines[0].startswith(f"log: {log} (")
    assert lines[1].startswith("phase ")
    assert lines[-2:] == ["mission succeeded", "completed: every step done"]
    assert not [line for line in lines if line.startswith(("[", "flying", "pybullet"))], out


@pytest.mark.slow
def test_log_info_into_a_reader_gone_is_a_quiet_exit(quiet_flight: tuple[Path, str]) -> None:
    code, err = closed_stdout("log", "info", str(quiet_flight[0]))
    assert code == EXIT_BROKEN_PIPE, err
    assert err == ""


@pytest.mark.slow
def test_report_without_a_folder_writes_beside_the_log(quiet_flight: tuple[Path, str]) -> None:
    # Before: "error: -o/--output: the following arguments are required".
    log = quiet_flight[0]
    result = subprocess.run(
        [*CATENARY, "report", str(log)], cwd=ROOT, capture_output=True, text=True, timeout=180
    )
    assert result.returncode == 0, result.stderr
    folder = log.with_name("hover-report")
    assert result.stdout.splitlines()[0] == f"report of {log} in {folder}:"
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        ["positions.png", "xy_path.png", "errors.png", "tilt.png", "metrics.json"]
    )


@pytest.mark.slow
def test_a_lab_that_never_answered_leaves_no_log(tmp_path: Path) -> None:
    # Before: the log was made before connecting and left behind, holding no tick.
    log = tmp_path / "never.mcap"
    result = subprocess.run(
        [*CATENARY, "fly", "missions/hover.yaml", "--fleet", "crazyflie", "--headless",
         "--log", str(log)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2, result.stdout + result.stderr
    assert "connection refused" in result.stderr and "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_ctrl_c_while_waiting_for_start_exits_without_flying_or_a_table(tmp_path: Path) -> None:
    """hover with the dashboard, Ctrl-C while it waits for Start (seen on its status line)."""
    log, port = tmp_path / "waited.mcap", free_port()
    process = subprocess.Popen(
        [*CATENARY, "fly", "missions/hover.yaml", "--dashboard-port", str(port),
         "--log", str(log)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert process.stdout is not None
        lines: list[str] = []
        while not lines or " waiting " not in lines[-1]:  # the status line: it ticks, waiting
            lines.append(process.stdout.readline())
            assert lines[-1], "".join(lines)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    out = "".join(lines) + out
    assert process.returncode == 130, out + err
    assert "press Start" in out
    page = rf"http://127\.0\.0\.1:{port}/"
    assert re.search(rf"dashboard: {page}\?websocket=\S+token=[\w-]{{32,}} ", out), out
    assert out.splitlines()[-1] == (
        "interrupted before take-off: interrupted by the user; nothing flew"
    )
    assert "taking_off" not in out and "mission FAILED" not in out and "phase " not in out
    assert "Traceback" not in err
    assert log.exists()


def ground_tick(time_s: float, state: State) -> TickReport:
    """A tick on the ground at ``time_s`` (s of sim or mocap time) in ``state``."""
    box = Pose(np.array([1.5, 1.5, 0.08]), np.array([0.0, 0.0, 0.0, 1.0]))
    frame = MocapFrame(round(time_s * 8), time_s, {"box": box}, time_s)
    return TickReport(frame, 0, "takeoff", state.value, {}, {}, 0.2, None, None, None, False, {})


def test_the_status_line_is_printed_once_while_waiting_then_every_period(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # Before: one line every 5 s of sim time on the ground too.
    started: dict[str, float] = {}
    printer = ProgressPrinter(steps=5, quiet=False, flight_start=lambda: started.get("at"))
    frame_s = 0.125  # exact in binary: the lines fall on whole periods
    waited = [ground_tick(i * frame_s, State.WAITING) for i in range(int(30 / frame_s))]
    flown = [ground_tick(30 + i * frame_s, State.TAKING_OFF) for i in range(int(12 / frame_s) + 1)]
    for report in waited:
        printer.tick(report)
    started["at"] = 30.0  # the start: the flight's clock begins
    for report in flown:
        printer.tick(report)
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[6] for line in lines] == ["waiting", "taking_off", "taking_off"]
    assert lines[0].startswith("[  ground  ] step 1/5 takeoff  waiting ")
    # From the start, in the flight's time (the 30 s on the ground not counted).
    assert lines[1].startswith("[   5.00 s]") and lines[2].startswith("[  10.00 s]")


def test_a_signal_while_the_event_loop_is_made_leaves_no_half_built_loop(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Before (asyncio.run): SIGTERM right after the dashboard's line, 3 runs in 10 printed
    # "Exception ignored in BaseEventLoop.__del__ ... AttributeError: ... '_ssock'" at exit.
    make_self_pipe = BaseSelectorEventLoop._make_self_pipe

    def signalled_midway(loop: BaseSelectorEventLoop) -> None:
        signal.raise_signal(signal.SIGTERM)  # as if it arrived here, the loop half made
        make_self_pipe(loop)

    monkeypatch.setattr(BaseSelectorEventLoop, "_make_self_pipe", signalled_midway)
    unraisable: list[sys.UnraisableHookArgs] = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    interrupts.install()
    with pytest.raises(interrupts.Interrupted) as raised:
        new_loop()
    signum = raised.value.signum
    del raised  # its traceback holds the frame that holds the loop
    gc.collect()
    assert [str(u.exc_value) for u in unraisable] == []
    assert signum == signal.SIGTERM


@pytest.mark.slow
def test_a_flight_whose_reader_is_gone_flies_on_to_its_own_exit_code(tmp_path: Path) -> None:
    # Before: the progress printer's BrokenPipeError came out of a tick and ended the flight
    # with a traceback. A pager must not cut a flight short.
    metrics = tmp_path / "hover.json"
    code, err = closed_stdout("fly", "missions/hover.yaml", "--headless", "--speed", "max",
                              "--no-log", "--metrics", str(metrics))  # fmt: skip
    assert code == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert json.loads(metrics.read_text())["success"] is True
