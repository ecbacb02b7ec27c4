"""`catenary fly` once the mission is loaded and announced (:mod:`groundstation.fly_command`):
build the fleet and mocap it asks for, fly it, report.

Progress (every state transition, a status line once while waiting for the dashboard's Start
and every few seconds of flight) goes to stdout; at the end the summary table, or one line
when nothing flew, and ``--metrics FILE.json`` if asked. ``--quiet`` prints no progress: only
the dashboard's address, the end (table and outcome) and where the log went. Stdout's reader
going away (``| head``) does not cut the flight short (:func:`groundstation.output.say`).
Exit codes: 0 the mission succeeded, 1 it failed or safety aborted it, 2 bad input, 130
interrupted by the user (after the vehicles landed).

The flight log is opened before the lab is connected (a crash at any point keeps what was
recorded); if the lab's mocap or vehicles cannot be reached before the first tick, the log holds
nothing and is deleted (:class:`FlightRecorder`).

Signals (see :mod:`groundstation.interrupts`): before the flight SIGINT and SIGTERM raise
``Interrupted`` — the dashboard is stopped, a log already opened is closed readable, and the
command exits 130; while flying they ask the station to land (exit 130 once it has); while the
log is being closed they wait for it to be closed.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys
import threading
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation import interrupts
from groundstation.metrics import format_summary
from groundstation.mission.plan import PlannedStep
from groundstation.mission.schema import Mission
from groundstation.output import say
from groundstation.reports import State, TickReport, Transition
from groundstation.station import FlightResult, Outcome, Station

if TYPE_CHECKING:
    import viser

    from drivers.sim import SimBackend
    from groundstation.dashboard.live import LiveDashboard
    from groundstation.logs.sink import LogSink
    from groundstation.logs.writer import LogStats
    from groundstation.metrics import FlightMetrics
    from groundstation.mission import LoadedMission
    from groundstation.real_lab import RealLab

EXIT_CODES = {
    Outcome.COMPLETED: 0,
    Outcome.FAILED: 1,
    Outcome.ABORTED: 1,
    Outcome.INTERRUPTED: 130,
}
STATUS_PERIOD_S = 5.0
LOG_READY_TIMEOUT_S = 10.0
"""Longest wait before a flight against a clock for the log's process to be writing; the
flight then starts anyway (the pipe holds what the log has not taken yet)."""


class ProgressPrinter:
    """Prints transitions as they happen, and a status line: once while waiting for Start
    (the scene does not change on the ground), then every few seconds (sim or mocap time).

    Times are the flight's: from its start (``flight_start()``, the station's arming), as in
    the summary and the log's figures; before it a line says ``ground`` instead.
    """

    def __init__(
        self, steps: int, quiet: bool, flight_start: Callable[[], float | None] = lambda: None
    ) -> None:
        self._steps = steps
        self._quiet = quiet
        self._flight_start = flight_start
        self._next_status_s: float | None = None
        self._waiting_shown = False

    def _when(self, time_s: float) -> str:
        start = self._flight_start()
        return "[  ground  ]" if start is None else f"[{time_s - start:7.2f} s]"

    def transition(self, t: Transition) -> None:
        if not self._quiet:
            say(
                f"{self._when(t.time_s)} step {t.step + 1}/{self._steps} {t.action:<8} "
                f"{t.state.value:<16} {t.reason}"
            )

    def tick(self, report: TickReport) -> None:
        if self._quiet:
            return
        now = report.frame.time_s
        if report.state == State.WAITING.value:
            if not self._waiting_shown:
                self._waiting_shown = True
                self._status(report)
            return
        if self._next_status_s is None:  # the periodic line counts from the start
            self._next_status_s = now + STATUS_PERIOD_S
        if now < self._next_status_s:
            return
        self._next_status_s += STATUS_PERIOD_S
        self._status(report)

    def _status(self, report: TickReport) -> None:
        box = report.frame.poses.get("box")
        where = "" if box is None else " box ({:.2f}, {:.2f})".format(*box.position[:2])
        say(
            f"{self._when(report.frame.time_s)} step {report.step + 1}/{self._steps} "
            f"{report.action:<8} {report.state:<16} tick {report.compute_ms:.2f} ms{where}"
        )


class FlightRecorder:
    """The flight log of ``fly`` subscribed to a station, counting the ticks it was given, so
    that a flight whose lab never answered (no tick) leaves no empty log behind."""

    def __init__(self, sink: LogSink, station: Station) -> None:
        self.sink = sink
        self.ticks = 0
        station.transition_subscribers.append(sink.on_transition)
        station.tick_subscribers.append(self._on_tick)

    def _on_tick(self, report: TickReport) -> None:
        self.ticks += 1
        self.sink.on_tick(report)

    def close_unless_empty(self) -> None:
        """Close the log readable; delete it if no tick reached it (nothing was recorded)."""
        stats = _finish_log(self.sink, None)
        if stats is not None and self.ticks == 0:
            stats.path.unlink(missing_ok=True)


def fly_mission(args: argparse.Namespace, loaded: LoadedMission, lab: RealLab | None) -> int:
    """Fly a mission already loaded and announced (:mod:`groundstation.fly_command`), in the
    simulated lab or in ``lab``; returns the exit code."""
    mission = loaded.mission
    server = None
    if not args.headless:
        from groundstation.dashboard.access import new_token
        from groundstation.dashboard.server import (
            DashboardError,
            exposure_warning,
            start_server,
        )

        token = new_token()
        try:
            server = start_server(args.dashboard_host, args.dashboard_port, token)
        except DashboardError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        warning = exposure_warning(args.dashboard_host)
        if warning:
            print(warning, file=sys.stderr)

    backend: SimBackend | None = None
    recorder: FlightRecorder | None = None
    dashboard = None
    interactive = server is not None and not args.autostart
    try:
        if lab is None:
            from drivers.sim import SimBackend  # the only path to the simulator

            backend = SimBackend(mission, seed=args.seed, speed=args.speed)
            fleet, mocap = backend.fleet, backend.mocap
        else:
            fleet, mocap = lab.fleet, lab.mocap
        station = Station(mission, fleet, mocap, wait_for_start=interactive)
        if server is not None:
            from groundstation.dashboard.live import LiveDashboard

            dashboard = LiveDashboard(server, station, mission)
        printer = ProgressPrinter(len(station.plan), args.quiet, lambda: station.flight_start_s)
        station.transition_subscribers.append(printer.transition)
        station.tick_subscribers.append(printer.tick)
        if not args.no_log:
            path = Path(args.log) if args.log else default_log_path(mission.name)
            try:
                sink = open_log(path, loaded.mission, station.plan, Path(args.mission))
            except OSError as exc:
                print(
                    f"error: {path}: cannot write the flight log ({exc.strerror})", file=sys.stderr
                )
                return 2
            recorder = FlightRecorder(sink, station)
        if server is not None:
            from groundstation.dashboard.access import operator_url
            from groundstation.dashboard.server import url_of

            url = operator_url(url_of(args.dashboard_host, server.get_port()), token)
            then = "press Start there to take off" if interactive else "flying now"
            say(f"dashboard: {url} ({then}; Ctrl-C lands and exits)")
        if recorder is not None and (lab is not None or args.speed is not None):
            # Against a clock, the flight starts once the log's process is writing: its
            # start-up (~0.2 s of imports) would take the CPU from the first frames.
            recorder.sink.wait_ready(LOG_READY_TIMEOUT_S)
        with asyncio.Runner(loop_factory=new_loop) as runner:
            result, by_signal = runner.run(_run(station, dashboard, lab))
    except LabError as exc:
        _close_dashboard(server, dashboard)
        if recorder is not None:
            recorder.close_unless_empty()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BaseException:  # an interrupt before take-off, or a bug
        with interrupts.deferred():
            _close_dashboard(server, dashboard)
            if recorder is not None:
                _finish_log(recorder.sink, None)
        raise
    finally:
        if backend is not None:
            backend.close()
    with interrupts.deferred() as signals:
        if recorder is not None and (stats := _finish_log(recorder.sink, result.metrics)):
            lost = stats.dropped + stats.rejected + recorder.sink.failed
            say(f"log: {stats.path} ({stats.messages} messages, {lost} dropped)")
        code = _report(result, args.metrics)
        if dashboard is not None:
            dashboard.finish(result)
    if signals:
        name = signal.Signals(signals[0]).name
        print(f"interrupted by {name} after the flight (the log is closed)", file=sys.stderr)
        code = EXIT_CODES[Outcome.INTERRUPTED]
    elif dashboard is not None and interactive and not by_signal:
        say("the dashboard stays up to look at the flight: Ctrl-C to exit")
        _wait_for_interrupt()
    with interrupts.deferred():
        _close_dashboard(server, dashboard)
    return code


def new_loop() -> asyncio.AbstractEventLoop:
    """An event loop, made with the signals deferred: a signal raised in the middle of its
    making leaves it half-built, and its finalizer then prints a traceback at exit (seen: 3
    SIGTERMs in 10 sent right after the dashboard's line).

    Raises:
        Interrupted: a signal arrived meanwhile (the loop is closed).
    """
    with interrupts.deferred() as signals:
        loop = asyncio.new_event_loop()
    if signals:
        loop.close()
        raise interrupts.Interrupted(signals[0])
    return loop


def _close_dashboard(server: viser.ViserServer | None, dashboard: LiveDashboard | None) -> None:
    if dashboard is not None:
        dashboard.close()
    if server is not None:
        from groundstation.dashboard.server import stop_server

        stop_server(server)


def _wait_for_interrupt() -> None:
    """Block until Ctrl-C or SIGTERM."""
    done = threading.Event()
    with interrupts.redirected(lambda _signum: done.set()):
        while not done.wait(0.5):
            pass


def _finish_log(sink: LogSink, metrics: FlightMetrics | None) -> LogStats | None:
    """Finish the flight's log; a log process that failed is one line, and None (the flight's
    report and exit code follow as they are; the ``.part`` file is left to recover)."""
    try:
        return sink.close(metrics)
    except OSError as exc:
        print(f"error: {sink.path}: {exc}", file=sys.stderr)
        return None


def default_log_path(mission_name: str) -> Path:
    """logs/<UTC time>-<mission>.mcap"""
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    return Path("logs") / f"{stamp}-{mission_name}.mcap"


def open_log(
    path: Path, mission: Mission, plan: tuple[PlannedStep, ...], mission_file: Path
) -> LogSink:
    """A flight log at ``path`` with the mission, version and command line stored in it."""
    from groundstation import __version__
    from groundstation.logs.messages import TelemetryEncoder
    from groundstation.logs.pipe import LogPipe
    from groundstation.logs.schemas import SCHEMAS, TOPICS
    from groundstation.logs.sink import LogSink, TelemetryTranslator

    path.parent.mkdir(parents=True, exist_ok=True)
    flight = {
        "software_version": __version__,
        "command_line": " ".join(sys.argv),
        "mission": mission.name,
    }
    pipe = LogPipe(
        path,
        schemas=SCHEMAS,
        topics=TOPICS,
        metadata={"flight": flight},
        attachments=[("mission.yaml", "text/yaml", mission_file.read_bytes())],
        translator=TelemetryTranslator(TelemetryEncoder(mission, plan)),
    )
    return LogSink(pipe)


class LabError(Exception):
    """The lab's vehicles or mocap cannot be reached; one line for people."""


async def _run(
    station: Station, dashboard: LiveDashboard | None = None, lab: RealLab | None = None
) -> tuple[FlightResult, bool]:
    """Fly; Ctrl-C or SIGTERM lands first. Returns the result and whether a signal came.

    Raises:
        LabError: a real lab's mocap or vehicles cannot be reached.
    """
    interrupts.raise_lost()  # not flying on after a Ctrl-C that an import swallowed
    loop = asyncio.get_running_loop()
    signalled = False

    def on_signal() -> None:
        nonlocal signalled
        signalled = True
        station.request_stop()

    with interrupts.redirected(lambda _signum: loop.call_soon_threadsafe(on_signal)):
        return await _fly_station(station, dashboard, lab, loop), signalled


async def _fly_station(
    station: Station,
    dashboard: LiveDashboard | None,
    lab: RealLab | None,
    loop: asyncio.AbstractEventLoop,
) -> FlightResult:
    """Open the lab, start the dashboard, fly; close the lab whatever happens."""
    try:
        if lab is not None:
            await _open_lab(lab)
        if dashboard is not None:
            dashboard.start(loop)
        try:
            return await station.run()
        except Exception as exc:
            if lab is not None and _is_lab_error(exc):
                raise LabError(str(exc)) from None
            raise
    finally:
        if lab is not None:
            await lab.close()


async def _open_lab(lab: RealLab) -> None:
    try:
        await lab.start()
    except Exception as exc:
        if _is_lab_error(exc):
            raise LabError(str(exc)) from None
        raise


def _is_lab_error(exc: Exception) -> bool:
    """A driver's or the mocap's error for people (not a bug of ours)."""
    from drivers.base import DriverError
    from groundstation.mocap.motioncapture_source import MocapError

    return isinstance(exc, DriverError | MocapError)


def _report(result: FlightResult, metrics_file: str | None) -> int:
    """The end of the flight on stdout (the table, or one line if no phase began), the metrics
    file if asked; returns the exit code."""
    if result.metrics.phases:
        say(format_summary(result.metrics), f"{result.outcome.value}: {result.reason}")
    else:  # the station ended on the ground: a table of nothing would say "mission FAILED"
        say(f"{result.outcome.value} before take-off: {result.reason}; nothing flew")
    if metrics_file:
        path = Path(metrics_file)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(
                json.dumps(result.metrics.to_json_dict(), indent=2, allow_nan=False) + "\n"
            )
        except OSError as exc:
            print(f"error: {metrics_file}: cannot write metrics ({exc.strerror})", file=sys.stderr)
            return 2
    return EXIT_CODES[result.outcome]
