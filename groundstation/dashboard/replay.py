"""`catenary replay FILE.mcap`: the dashboard driven by a recorded flight.

:class:`ReplayModel` turns a flight log into dashboard frames at any time (no browser
involved: the tests drive it directly); :class:`ReplayDashboard` puts it on a viser server
and gives each page that opens it a :class:`ReplayTab` with a timeline of its own — a slider
with marks at the phase changes, play/pause (Space), speed 0.1×–5×, step back/forward (arrow
keys) — and the log lines near the current time. Nothing in a replay commands a vehicle.

The scene's fixed parts come from the mission file stored in the log, so a replay draws the
floor, fence and paths exactly as the live dashboard did.
"""

from __future__ import annotations

import argparse
import math
import queue
import signal
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from groundstation.cable_shape import CableShape
from groundstation.dashboard.model import DashboardFrame, Overview, QuadView, overview_of
from groundstation.dashboard.panels import LogLine, LogPanel, StatusPanel
from groundstation.dashboard.plots import SAMPLE_PERIOD_S, PlotHistory, Plots, sample_of
from groundstation.dashboard.scene import Scene, aim_camera
from groundstation.dashboard.server import (
    DashboardError,
    arrows_step_time,
    exposure_warning,
    name_page,
    start_server,
    stop_server,
    url_of,
)
from groundstation.logs.reader import FlightLog, LoggedMessage, LogReadError, ReplaySource
from groundstation.mission import MissionError, parse_mission
from groundstation.mission.plan import build_plan
from groundstation.types import VEHICLES

SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0)
STEP_S = 0.1
"""How far the arrow keys and step buttons move (s of flight)."""
RENDER_HZ = 30.0
LINES_BEFORE_S = 15.0
LINES_AFTER_S = 5.0
WARNING_LEVEL = 3
_FRESH_S = {"status": 0.5, "/scene": 0.3}
"""How old a message may be and still be shown; per-tick topics 0.1 s."""
_TICK_FRESH_S = 0.1
MARK_GAP = 0.005
"""A phase change closer than this fraction of the timeline to the last mark shown gets none."""
LABEL_GAP = 0.06
"""A step number closer than this fraction of the timeline to the last one shown is left off
(a step number is about 1/20 of the slider's width: closer, they overlap)."""
_PLOT_TOPICS = (
    "/box/state",
    "/box/desired",
    "/tf",
    "/cf1/state",
    "/cf2/state",
    "/station/tick",
)


class ReplayError(Exception):
    """A log that cannot be replayed; the message is one line, ``FILE: why``."""


def _vector(values: Any) -> np.ndarray:
    return np.array(values, dtype=float)


def _xyz(record: dict[str, float]) -> np.ndarray:
    return np.array([record["x"], record["y"], record["z"]], dtype=float)


def _xyzw(record: dict[str, float]) -> np.ndarray:
    return np.array([record["x"], record["y"], record["z"], record["w"]], dtype=float)


def frame_of_messages(
    latest: dict[str, LoggedMessage], time_s: float, flight_start_s: float = math.nan
) -> DashboardFrame:
    """The frame a log shows at ``time_s``, from the latest message of each topic by then
    (its flight time counted from ``flight_start_s``, the log's flight start).

    A message older than its topic's rate allows (0.1 s for per-tick topics) is not shown:
    a body mocap lost, or a desired box reference that ended, disappears as it did live.
    """

    def fresh(topic: str) -> dict[str, Any] | None:
        message = latest.get(topic)
        if message is None:
            return None
        kind = "status" if topic.endswith("/status") else topic
        if time_s - message.time_s > _FRESH_S.get(kind, _TICK_FRESH_S):
            return None
        return message.data

    quads = {}
    for name in VEHICLES:
        state = fresh(f"/{name}/state")
        if state is None:
            continue
        status = fresh(f"/{name}/status") or {}
        setpoint = fresh(f"/{name}/setpoint")
        quads[name] = QuadView(
            _vector(state["position"]),
            _vector(state["orientation"]),
            None if setpoint is None else _vector(setpoint["position"]),
            armed=bool(status.get("armed", False)),
            flying=bool(status.get("flying", False)),
            link=str(status.get("link", "connected")),
            battery_v=float(status.get("battery_v", math.nan)),
            link_quality=float(status.get("link_quality", math.nan)),
            cable_tension_n=float(state.get("cable_tension", math.nan)),
        )
    box_pose = None
    tf = fresh("/tf")
    if tf is not None:
        for transform in tf["transforms"]:
            if transform["child_frame_id"] == "box":
                box_pose = (_xyz(transform["translation"]), _xyzw(transform["rotation"]))
    box = fresh("/box/state")
    desired = fresh("/box/desired")
    phase = latest.get("/station/phase")
    phase_data = {} if phase is None else phase.data
    tick = fresh("/station/tick")
    return DashboardFrame(
        time_s=time_s,
        step=int(phase_data.get("step", 0)),
        action=str(phase_data.get("action", "–")),
        state=str(phase_data.get("state", "–")),
        held=False,
        quads=quads,
        box_position=None if box_pose is None else box_pose[0],
        box_quaternion_xyzw=None if box_pose is None else box_pose[1],
        box_yaw_rad=math.nan if box is None else float(box["yaw"]),
        box_tilt_rad=math.nan if box is None else float(box.get("tip", box["tilt"])),
        desired=None if desired is None else (_vector(desired["position"]), desired["yaw"]),
        cable=_cable_of(fresh("/scene")),
        compute_ms=math.nan if tick is None else float(tick["compute_ms"]),
        flight_time_s=time_s - flight_start_s if time_s >= flight_start_s else math.nan,
        faces_rolled=0 if box is None else int(box.get("faces", 0)),
    )


def _cable_of(scene: dict[str, Any] | None) -> CableShape | None:
    """The cable entity of a ``/scene`` message as a shape, or None."""
    if scene is None:
        return None
    for entity in scene["entities"]:
        if entity["id"] != "cable" or not entity["lines"]:
            continue
        points = np.array([_xyz(p) for p in entity["lines"][0]["points"]])
        meta = {pair["key"]: pair["value"] for pair in entity["metadata"]}
        kind = meta.get("shape", "catenary")
        tension = float(meta.get("tension_n", "inf" if kind == "taut" else "nan"))
        contacts = points[1:3] if kind == "contact" and len(points) == 4 else np.zeros((0, 3))
        return CableShape(points, kind, tension, contacts)  # type: ignore[arg-type]
    return None


@dataclass(frozen=True, slots=True)
class TimelineMark:
    """A phase change on the timeline: when, and a short label (the step number at the
    step's first state change, none at the others)."""

    time_s: float
    label: str | None


SliderMark = float | tuple[float, str]


def slider_marks(marks: list[TimelineMark], start_s: float, end_s: float) -> tuple[SliderMark, ...]:
    """The timeline's marks as the slider shows them, readable however long the log.

    Marks that would sit on top of the last one shown are left out, and step numbers that
    would overlap the last number shown lose their number (each keeps its mark).
    """
    span = max(end_s - start_s, 1e-9)
    shown: list[SliderMark] = []
    last_mark = last_label = -math.inf
    for mark in marks:
        at = (mark.time_s - start_s) / span
        if at - last_mark < MARK_GAP:
            continue
        last_mark = at
        value = round(mark.time_s, 2)
        if mark.label is not None and at - last_label >= LABEL_GAP:
            last_label = at
            shown.append((value, mark.label))
        else:
            shown.append(value)
    return tuple(shown)


class ReplayModel:
    """A flight log as dashboard frames at any time (not thread-safe: one user thread).

    Args:
        log: the open flight log.
        shared: a model of the same log whose whole-log figures (mission, marks, lines, plot
            history) this one reuses; see :meth:`another`.

    Raises:
        ReplayError: the log holds no mission file or no messages.
        LogReadError: the file cannot be read.
    """

    def __init__(self, log: FlightLog, shared: ReplayModel | None = None) -> None:
        self.log = log
        if shared is not None:  # the same log's figures, a time of its own
            self.mission, self.overview = shared.mission, shared.overview
            self.start_s, self.end_s = shared.start_s, shared.end_s
            self.marks, self.lines, self.history = shared.marks, shared.lines, shared.history
            self._source = ReplaySource(log)
            self._source.seek(self.start_s)
            self._latest: dict[str, LoggedMessage] = self._source.state_at(self.start_s)
            return
        text = log.attachment("mission.yaml")
        if text is None:
            raise ReplayError(f"{log.path}: no mission.yaml attached: not a catenary flight log")
        try:
            mission = parse_mission(text.decode("utf-8", "replace"), f"{log.path}:mission.yaml")
        except MissionError as exc:
            raise ReplayError(f"{log.path}: its mission does not load: {exc}") from None
        if log.end_s <= log.start_s:
            raise ReplayError(f"{log.path}: no messages to replay")
        self.mission = mission.mission
        self.overview: Overview = overview_of(self.mission, build_plan(self.mission))
        # The timeline is the flight's: from its start (the wait on the ground is not replayed).
        start = log.flight_start_s
        self.start_s = start if start < log.end_s else log.start_s
        self.end_s = log.end_s
        self._source = ReplaySource(log)
        self._source.seek(self.start_s)
        self.marks = self._marks()
        self.lines = [
            LogLine(m.time_s, str(m.data.get("message", "")), m.data.get("level", 0) >= 3)
            for m in log.messages(["/log"])
        ]
        self.history = self._plot_history()
        self._latest = self._source.state_at(self.start_s)

    def another(self) -> ReplayModel:
        """A model of the same log with a time of its own, reading through its own handle
        of the file (close it with :meth:`close`); the figures of the whole log are shared.

        Raises:
            LogReadError: the file cannot be opened again.
        """
        return ReplayModel(FlightLog(self.log.path), self)

    def close(self) -> None:
        """Close the log this model reads."""
        self.log.close()

    def _marks(self) -> list[TimelineMark]:
        marks, last_step = [], None
        for mark in self._source.phase_marks():
            label = str(mark.step + 1) if mark.step != last_step else None
            last_step = mark.step
            marks.append(TimelineMark(mark.time_s, label))
        return marks

    def _plot_history(self) -> PlotHistory:
        """The plot rows of the whole flight, in one pass over the topics they need."""
        history = PlotHistory(keep_s=None)
        latest: dict[str, LoggedMessage] = {}
        next_s = -math.inf
        for message in self.log.messages(_PLOT_TOPICS):
            latest[message.topic] = message
            # /station/tick is a tick's last message: the row has the whole tick.
            if message.topic == "/station/tick" and message.time_s >= next_s:
                history.add(sample_of(frame_of_messages(latest, message.time_s, self.start_s)))
                next_s = message.time_s + SAMPLE_PERIOD_S
        return history

    @property
    def time_s(self) -> float:
        return self._source.time_s

    def seek(self, time_s: float) -> DashboardFrame:
        """Jump to a time (clamped to the log) and show it."""
        self._source.seek(time_s)
        self._latest = self._source.state_at(self._source.time_s)
        return self.frame()

    def advance(self, dt_s: float) -> DashboardFrame:
        """Play ``dt_s`` seconds forward (not past the end) and show the new time."""
        for message in self._source.advance(dt_s):
            self._latest[message.topic] = message
        return self.frame()

    def frame(self) -> DashboardFrame:
        """What the dashboard shows at the current time."""
        return frame_of_messages(self._latest, self._source.time_s, self.start_s)

    def lines_near(self, time_s: float) -> list[LogLine]:
        """The log lines from a little before ``time_s`` to a little after."""
        return [
            line
            for line in self.lines
            if time_s - LINES_BEFORE_S <= line.time_s <= time_s + LINES_AFTER_S
        ][-12:]


class ReplayTab:
    """One page's replay: its own timeline, controls, scene and time (not thread-safe: the
    player thread steps it, viser's threads only queue requests).

    Args:
        client: the page.
        model: a model of its own (:meth:`ReplayModel.another`), closed with the tab.
    """

    def __init__(self, client: viser.ClientHandle, model: ReplayModel) -> None:
        self.client = client
        self.model = model
        self._requests: queue.SimpleQueue[tuple[str, float]] = queue.SimpleQueue()
        self.playing = False
        self.speed = 1.0
        self.frames_drawn = 0
        self.shown: DashboardFrame | None = None
        """The frame last drawn (safe to read from other threads; the model is not)."""
        gui = client.gui
        self.scene = Scene(client, model.overview)
        with gui.add_folder("Replay"):
            marks = slider_marks(model.marks, model.start_s, model.end_s)
            self._slider = gui.add_slider(
                "Time (s)",
                min=round(model.start_s, 2),
                max=round(model.end_s, 2),
                step=0.01,
                initial_value=round(model.start_s, 2),
                marks=marks or None,
            )
            self._play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, hint="Space")
            self._speed = gui.add_button_group("Speed", tuple(f"{s:g}×" for s in SPEEDS))
            self._speed_shown = gui.add_markdown("**Speed** 1×")
            self._steps = gui.add_button_group("Step (← →)", ("◀ 0.1 s", "0.1 s ▶"))
        self._status = StatusPanel(gui, model.overview, "replay")
        with gui.add_folder("Plots"):
            self._plots = Plots(gui)
        self._log = LogPanel(gui, "Log near this time")
        self._slider.on_update(self._on_slider)
        self._play.on_click(lambda _: self._request("toggle"))
        self._speed.on_click(lambda event: self._request("speed", _parse_speed(event.target.value)))
        self._steps.on_click(
            lambda event: self._request("step", -STEP_S if "◀" in event.target.value else STEP_S)
        )
        gui.add_command("Play / pause", hotkey="space").on_trigger(
            lambda _: self._request("toggle")
        )
        gui.add_command("Step back", hotkey="arrowleft").on_trigger(
            lambda _: self._request("step", -STEP_S)
        )
        gui.add_command("Step forward", hotkey="arrowright").on_trigger(
            lambda _: self._request("step", STEP_S)
        )
        self._show(model.seek(model.start_s), jumped=True)

    def _on_slider(self, event: viser.GuiEvent) -> None:
        if event.client is not None:  # moved in a browser, not by the player itself
            self._request("seek", float(self._slider.value))

    def _request(self, what: str, value: float = 0.0) -> None:
        self._requests.put((what, value))

    def step(self, elapsed_s: float) -> None:
        """Apply the page's requests, then play ``elapsed_s`` of wall time if playing."""
        if self._handle_requests():
            self._show(self.model.frame(), jumped=True)
        elif self.playing:
            frame = self.model.advance(elapsed_s * self.speed)
            if self.model.time_s >= self.model.end_s:
                self._set_playing(False)
            self._show(frame)

    def _handle_requests(self) -> bool:
        """Apply the controls' requests; True when the time jumped."""
        jumped = False
        while True:
            try:
                what, value = self._requests.get_nowait()
            except queue.Empty:
                return jumped
            if what == "toggle":
                if not self.playing and self.model.time_s >= self.model.end_s:
                    self.model.seek(self.model.start_s)
                    jumped = True
                self._set_playing(not self.playing)
            elif what == "speed":
                self.speed = value
                self._speed_shown.content = f"**Speed** {value:g}×"
            elif what == "step":
                self._set_playing(False)
                self.model.seek(self.model.time_s + value)
                jumped = True
            elif what == "seek":
                self.model.seek(value)
                jumped = True

    def _set_playing(self, playing: bool) -> None:
        self.playing = playing
        self._play.label = "Pause" if playing else "Play"
        self._play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY

    def _show(self, frame: DashboardFrame, jumped: bool = False) -> None:
        if jumped:
            self.scene.clear_trails()
        self.scene.show(frame)
        self._status.note_reason(_reason_at(self.model, frame.time_s))
        self._status.show(frame)
        if jumped or self.frames_drawn % 5 == 0:
            self._plots.show(self.model.history, frame.time_s)
            self._log.show(self.model.lines_near(frame.time_s), frame.time_s)
        self._slider.value = round(min(max(frame.time_s, self.model.start_s), self.model.end_s), 2)
        self.frames_drawn += 1
        self.shown = frame


class ReplayDashboard:
    """A replay on a viser server, a :class:`ReplayTab` for each page that opens it (a new
    tab starts at the flight's start, paused, whatever the others are doing); :meth:`run`
    plays them until :meth:`stop`.

    Args:
        server: the viser server.
        model: the log's model; each page gets :meth:`ReplayModel.another` of it.
        stopped: set to end :meth:`run` (from any thread).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        model: ReplayModel,
        stopped: threading.Event | None = None,
    ) -> None:
        self._server = server
        self.model = model
        self._stopped = stopped or threading.Event()
        self._tabs: dict[int, ReplayTab] = {}
        self._gone: set[int] = set()
        """Pages that closed before their tab was ready."""
        self._closed = False
        self._lock = threading.Lock()
        """Held while the player steps the tabs, and to add or drop one."""
        # A page closed while its tab is being built makes viser warn of every message left
        # to send it; that is a reader closing a tab, not a fault.
        warnings.filterwarnings(
            "ignore", message="Queued a .* on a closed connection", category=UserWarning
        )
        aim_camera(server, model.overview)
        name_page(server, f"{model.overview.mission} · replay — catenary")
        arrows_step_time(server)
        server.on_client_connect(self._open_tab)
        server.on_client_disconnect(self._close_tab)

    def _open_tab(self, client: viser.ClientHandle) -> None:
        model = self.model.another()
        try:
            tab = ReplayTab(client, model)
        except BaseException:
            model.close()
            raise
        with self._lock:
            # A page that closed while its tab was being built is not waited for.
            gone = self._closed or client.client_id in self._gone
            if not gone:
                self._tabs[client.client_id] = tab
        if gone:
            model.close()

    def _close_tab(self, client: viser.ClientHandle) -> None:
        with self._lock:
            tab = self._tabs.pop(client.client_id, None)
            if tab is None:
                self._gone.add(client.client_id)
        if tab is not None:
            tab.model.close()

    def tabs(self) -> list[ReplayTab]:
        """The pages' tabs now, oldest first."""
        with self._lock:
            return list(self._tabs.values())

    def stop(self) -> None:
        self._stopped.set()

    def run(self) -> None:
        """Play every tab until :meth:`stop` (the player and its controls run here)."""
        period = 1.0 / RENDER_HZ
        last = time.perf_counter()
        while not self._stopped.wait(period):
            now = time.perf_counter()
            elapsed, last = now - last, now
            with self._lock:
                for tab in self._tabs.values():
                    tab.step(elapsed)
        self.close()

    def close(self) -> None:
        """Close every tab's log (the pages stay until the server stops)."""
        with self._lock:
            tabs, self._tabs, self._closed = list(self._tabs.values()), {}, True
        for tab in tabs:
            tab.model.close()


def _reason_at(model: ReplayModel, time_s: float) -> str:
    """The last log line at or before ``time_s`` (the reason of the state then)."""
    before = [line for line in model.lines if line.time_s <= time_s]
    return before[-1].text if before else ""


def _parse_speed(label: str) -> float:
    return float(label.rstrip("×"))


def replay(args: argparse.Namespace) -> int:
    """Run `catenary replay`: serve the dashboard over a log until Ctrl-C; exit code."""
    try:
        log = FlightLog(args.file)
    except LogReadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with log:
        try:
            model = ReplayModel(log)
        except (ReplayError, LogReadError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        stopping = threading.Event()  # Ctrl-C from here on ends the replay normally
        previous = {
            sig: signal.signal(sig, lambda *_: stopping.set())
            for sig in (signal.SIGINT, signal.SIGTERM)
        }
        try:
            return _serve(args, model, stopping)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def _serve(args: argparse.Namespace, model: ReplayModel, stopping: threading.Event) -> int:
    """Serve a loaded replay until ``stopping`` is set; the exit code."""
    try:
        server = start_server(args.dashboard_host, args.dashboard_port)
    except DashboardError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        warning = exposure_warning(args.dashboard_host, "watch this flight")
        if warning:
            print(warning, file=sys.stderr)
        dashboard = ReplayDashboard(server, model, stopping)
        duration = model.end_s - model.start_s
        print(
            f"replaying {model.overview.mission} ({duration:.1f} s, {len(model.marks)} phase "
            f"changes) on {url_of(args.dashboard_host, server.get_port())} — Ctrl-C to exit",
            flush=True,
        )
        dashboard.run()
    except LogReadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        stop_server(server)
    return 0
