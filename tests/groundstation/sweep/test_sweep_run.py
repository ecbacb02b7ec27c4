"""Flying a sweep: rows as flights end, --resume, error rows, Ctrl-C keeps finished rows."""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable, Iterator
from concurrent.futures import Future
from pathlib import Path

import pytest

from groundstation.sweep.loader import vary_sweep
from groundstation.sweep.results import ResultsError
from groundstation.sweep.run import run_sweep
from groundstation.sweep.worker import FlightJob, FlightOutcome, run_flight
from tests.groundstation.cli_support import _signal_handlers_back, run  # noqa: F401

MISSION = Path(__file__).with_name("short_hover.yaml")


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as file:
        return list(csv.DictReader(file))


class FakePool:
    """Answers each job at once with ``answer(job)``: an outcome, or an exception to raise."""

    def __init__(self, answer, interrupt_after: int | None = None) -> None:
        self._answer = answer
        self._interrupt_after = interrupt_after
        self.submitted: list[FlightJob] = []
        self.stopped = False

    def submit(self, job: FlightJob) -> Future[FlightOutcome]:
        self.submitted.append(job)
        future: Future[FlightOutcome] = Future()
        answer = self._answer(job)
        if isinstance(answer, BaseException):
            future.set_exception(answer)
        else:
            future.set_result(answer)
        return future

    def as_completed(self, futures: Iterable[Future[FlightOutcome]]) -> Iterator[Future]:
        for count, future in enumerate(futures):
            if count == self._interrupt_after:
                raise KeyboardInterrupt
            yield future

    def stop(self) -> None:
        self.stopped = True

    def close(self) -> None:
        pass


def _succeeded(job: FlightJob) -> FlightOutcome:
    metrics = {"success": True, "duration_s": 1.5 + job.flight.seed, "phases": []}
    return FlightOutcome(job.flight, 0, True, "completed: ok", metrics, 0.1, "fake")


def test_rows_resume_and_refusal_to_mix(tmp_path: Path) -> None:
    sweep = vary_sweep(str(MISSION), ["surface.friction=0.3,0.6"], 2)
    pool = FakePool(_succeeded)
    done = run_sweep(sweep, tmp_path, pool)
    assert (done.flown, done.skipped, done.failed) == (4, 0, 0)
    rows = _rows(tmp_path)
    assert [(r["surface.friction"], r["seed"]) for r in rows] == [
        ("0.3", "0"), ("0.3", "1"), ("0.6", "0"), ("0.6", "1"),
    ]  # fmt: skip
    assert rows[1]["duration_s"] == "2.5" and rows[1]["phases"] == "[]"
    assert rows[0]["box_position_error_rms_m"] == ""
    with pytest.raises(ResultsError, match="--resume"):
        run_sweep(sweep, tmp_path, FakePool(_succeeded))
    lines = (tmp_path / "results.csv").read_text().splitlines()
    (tmp_path / "results.csv").write_text("\n".join(lines[:-1]) + "\n")  # the last flight lost
    again = FakePool(_succeeded)
    resumed = run_sweep(sweep, tmp_path, again, resume=True)
    assert (resumed.flown, resumed.skipped) == (1, 3)
    assert [(j.flight.point, j.flight.seed) for j in again.submitted] == [((0.6,), 1)]
    assert len(_rows(tmp_path)) == 4
    other = vary_sweep(str(MISSION), ["mocap.latency_s=0.01"], 1)
    with pytest.raises(ResultsError, match="not this sweep's"):
        run_sweep(other, tmp_path, FakePool(_succeeded), resume=True)


def test_a_lost_worker_is_a_row_and_the_sweep_goes_on(tmp_path: Path) -> None:
    sweep = vary_sweep(str(MISSION), ["surface.friction=0.3,0.6,0.9"], 1)

    def answer(job: FlightJob) -> FlightOutcome | BaseException:
        if job.flight.index == 1:
            return RuntimeError("worker tcp://10.0.0.9:1 died\nmore")
        return _succeeded(job)

    result = run_sweep(sweep, tmp_path, FakePool(answer))
    assert (result.flown, result.failed, result.errors) == (3, 1, 1)
    lost = _rows(tmp_path)[1]
    assert lost["success"] == "false" and lost["exit_code"] == ""
    assert lost["reason"] == "worker lost: RuntimeError: worker tcp://10.0.0.9:1 died"


def test_an_interrupt_stops_the_pool_and_keeps_the_finished_rows(tmp_path: Path) -> None:
    sweep = vary_sweep(str(MISSION), ["surface.friction=0.3,0.6,0.9"], 1)
    pool = FakePool(_succeeded, interrupt_after=2)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, tmp_path, pool)
    assert pool.stopped
    assert [r["surface.friction"] for r in _rows(tmp_path)] == ["0.3", "0.6"]


@pytest.mark.slow
def test_a_flight_that_crashes_or_hangs_is_an_outcome_with_its_error() -> None:
    flight = vary_sweep(str(MISSION), ["surface.friction=0.3"], 1).flights[0]
    broken = FlightJob(flight.__class__(0, (0.3,), 0, "version: [unclosed"), None, 120.0)
    crashed = run_flight(broken)
    assert crashed.exit_code == 2 and not crashed.success and crashed.metrics is None
    assert crashed.reason.startswith("crashed: exit 2: error: ") and "YAML" in crashed.reason
    hung = run_flight(FlightJob(flight, 1.0, 0.5))  # a 3.5 s flight at real time, 0.5 s allowed
    assert hung.exit_code is None and hung.metrics is None
    assert hung.reason == "timeout: still flying after 0.5 s, killed"


@pytest.mark.slow
def test_catenary_sweep_flies_locally_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = tmp_path / "s.yaml"
    sweep.write_text(
        f"version: 1\nname: s\nmission: {MISSION}\naxes:\n  plan[1].duration_s: [0.2, 0.4]\n"
        "seeds: 1\ntimeout_s: 300\nmetrics: [duration_s, ticks, phases]\n"
    )
    out = tmp_path / "out"
    code, stdout, err = run(["sweep", str(sweep), "-o", str(out), "--workers", "2"], capsys)
    assert code == 0, err
    assert "2 flights flown (0 failed, 0 errors)" in stdout
    assert "2/2 flights, 0 failed, done" in err
    rows = _rows(out)
    assert list(rows[0]) == [
        "plan[1].duration_s", "seed", "success", "reason", "duration_s", "ticks", "phases",
        "exit_code", "wall_s", "worker",
    ]  # fmt: skip
    hold_s = {
        r["plan[1].duration_s"]: next(
            p["end_s"] - p["start_s"] for p in json.loads(r["phases"]) if p["action"] == "hold"
        )
        for r in rows
    }
    # Each flight flew its own hold: the 0.4 s one 0.2 s longer, to the frame (the whole
    # flight differs by that give or take the frames by which its landing, done once the
    # mocap has seen both quads settle, ends sooner or later: 6 frames on this seed).
    assert hold_s["0.4"] == pytest.approx(hold_s["0.2"] + 0.2, abs=0.5 / 120)
    durations = {r["plan[1].duration_s"]: float(r["duration_s"]) for r in rows}
    assert durations["0.4"] > durations["0.2"]
    assert all(r["success"] == "true" and r["reason"].startswith("completed") for r in rows)
    code, stdout, _ = run(["sweep", str(sweep), "-o", str(out), "--resume"], capsys)
    assert code == 0 and "0 flights flown" in stdout and "2 already there" in stdout


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["sweep", str(MISSION), "--vary", "surface.friction=0.2", "-o", "x"], "--seeds N"),
        (["sweep", str(MISSION), "--seeds", "2"], "--seeds: only with --vary"),
        (["sweep", "report", "dir"], "sweep report: give"),
        (["sweep", str(MISSION), "--workers", "0"], "--workers: 0 is not a count"),
        (["sweep", str(MISSION)], "this is a mission, not a sweep"),
    ],
)
def test_bad_command_lines_are_one_line_and_exit_2(
    argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(argv, capsys)
    assert code == 2
    assert err.startswith("error: ") and words in err and err.count("\n") == 1
