"""Hostile flags: every value is checked while parsing, before anything starts — one line
``error: --flag: what is wrong`` on stderr and exit 2, never a traceback, nothing flown."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.groundstation.cli_support import _signal_handlers_back, run  # noqa: F401


def assert_one_line(code: int, err: str, start: str) -> None:
    assert code == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith(start), err
    assert "Traceback" not in err


# --speed max --headless --no-log: had a bad flag slipped through, the test would fly quickly.
FLY = ["fly", "missions/hover.yaml", "--headless", "--speed", "max"]
SERVE = ["sim", "serve", "missions/hover.yaml"]


@pytest.mark.parametrize(
    ("argv", "start"),
    [
        pytest.param(
            [*SERVE, "--crtp-port", "65535"],
            "error: --crtp-port: 65535 leaves no room for 2 ports",
            id="crtp-port-block-past-65535",
        ),
        pytest.param(
            [*SERVE, "--crtp-port", "0"], "error: --crtp-port: 0 is not a port", id="crtp-port-0"
        ),
        pytest.param(
            [*SERVE, "--natnet-command-port", "70000"],
            "error: --natnet-command-port: 70000 is not a port (1–65535)",
            id="natnet-port-70000",
        ),
        pytest.param(
            [*SERVE, "--natnet-command-port", "19851"],
            "error: --natnet-command-port: 19851 is taken by --crtp-port",
            id="natnet-port-on-cf2",
        ),
        pytest.param(
            [*SERVE, "--natnet-data-port", "-5"],
            "error: --natnet-data-port: -5 is not a port",
            id="natnet-data-port-negative",
        ),
        pytest.param(
            [*SERVE, "--seed", "-3"], "error: --seed: -3 is negative", id="serve-seed-negative"
        ),
        pytest.param(
            [*SERVE, "--protocol", "mavlink", "--natnet-command-port", "14541"],
            "error: --natnet-command-port: 14541 is taken by --mavlink-port",
            id="natnet-port-on-mavlink-cf2",
        ),
        pytest.param(
            [*SERVE, "--drop", "cf1:setpoints"],
            "error: --drop: drills a MAVLink link: use it with --protocol mavlink",
            id="drop-without-mavlink",
        ),
        pytest.param(
            [*SERVE, "--protocol", "mavlink", "--drop", "cf3:mocap"],
            "error: --drop: 'cf3:mocap' is not NAME:WHAT",
            id="drop-unknown-vehicle",
        ),
        pytest.param(
            [*SERVE, "--protocol", "sbus"],
            "error: --protocol: invalid choice: 'sbus'",
            id="protocol-unknown",
        ),
        pytest.param(
            [*FLY, "--no-log", "--speed", "1e-300"],
            "error: --speed: 1e-300 is outside 0.01–1000",
            id="speed-1e-300",
        ),
        pytest.param(
            [*FLY, "--no-log", "--speed", "1e6"], "error: --speed: 1e6 is outside", id="speed-1e6"
        ),
        pytest.param(
            [*FLY, "--no-log", "--speed", "nan"], "error: --speed: nan is outside", id="speed-nan"
        ),
        pytest.param(
            [*FLY, "--no-log", "--speed", "fast"],
            "error: --speed: 'fast' is not realtime, max or a number",
            id="speed-word",
        ),
        pytest.param(
            [*FLY, "--no-log", "--seed", "-1"], "error: --seed: -1 is negative", id="seed-negative"
        ),
        pytest.param(
            [*FLY, "--no-log", "--seed", "1.5"],
            "error: --seed: '1.5' is not an integer",
            id="seed-fraction",
        ),
        pytest.param(
            [*FLY, "--no-log", "--dashboard-port", "70000"],
            "error: --dashboard-port: 70000 is not a port",
            id="dashboard-port",
        ),
        pytest.param(
            ["replay", "x.mcap", "--dashboard-port", "0"],
            "error: --dashboard-port: 0 is not a port",
            id="replay-dashboard-port",
        ),
        pytest.param(
            [*FLY, "--log", "x.mcap", "--no-log"],
            "error: --no-log: not allowed with argument --log",
            id="log-and-no-log",
        ),
        pytest.param(
            ["log", "recover", "missing.mcap", "pyproject.toml/out.mcap"],
            "error: OUT.mcap: pyproject.toml is not a directory",
            id="recover-into-a-file",
        ),
        pytest.param(
            ["fly"],
            "error: catenary fly: the following arguments are required: MISSION.yaml",
            id="no-mission",
        ),
    ],
)
def test_a_bad_flag_is_one_line_and_exit_2(
    argv: list[str], start: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(argv, capsys)
    assert_one_line(code, err, start)
    assert out == ""


def test_a_log_path_that_is_a_directory_is_refused_before_flying(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # It used to fly the whole mission, then fail on renaming DIR.part to DIR.
    code, out, err = run([*FLY, "--log", str(tmp_path)], capsys)
    assert_one_line(code, err, f"error: --log: {tmp_path} is a directory; give a file name")
    assert out == ""
    assert list(tmp_path.parent.glob(f"{tmp_path.name}*")) == [tmp_path]  # no DIR.part
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("flag", ["--log", "--metrics"])
def test_an_output_file_under_a_regular_file_is_refused(
    flag: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory\n")
    code, out, err = run([*FLY, flag, str(blocker / "sub" / "out")], capsys)
    assert_one_line(code, err, f"error: {flag}: {blocker} is not a directory")
    assert out == ""


def test_a_metrics_path_that_is_a_directory_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run([*FLY, "--no-log", "--metrics", f"{tmp_path}/"], capsys)
    assert_one_line(code, err, "error: --metrics: ")
    assert "is a directory" in err


def test_output_files_in_directories_still_to_be_made_are_accepted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Passes the flag checks; the mission file is what fails (so nothing flies).
    code, _, err = run(
        [
            "fly",
            str(tmp_path / "missing.yaml"),
            "--headless",
            "--log",
            str(tmp_path / "new" / "dir" / "flight.mcap"),
            "--metrics",
            str(tmp_path / "m.json"),
        ],
        capsys,
    )
    assert code == 2
    assert err.startswith(f"error: {tmp_path / 'missing.yaml'}: ")


@pytest.mark.parametrize("speed", ["0.01", "1000", "realtime", "max", "2.5"])
def test_speeds_in_range_are_accepted(speed: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["fly", "missing.yaml", "--headless", "--speed", speed], capsys)
    assert code == 2 and err.startswith("error: missing.yaml: "), err
