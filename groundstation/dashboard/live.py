"""The dashboard of a live flight: watch the station and command it from the browser.

Threads: the station's tick and transition callbacks (on the asyncio loop) only store the
latest report and queue transitions — a few microseconds, so the tick never waits on the
browser. A dashboard thread draws the latest report at up to :data:`RENDER_HZ` (scene,
panels, plots, notifications), and only once every browser has applied the frame before
(:mod:`~.pacing`): a slow browser gets fewer, fresh frames instead of a growing queue, and
each browser is told how far behind the flight what it draws is. Button clicks arrive on
viser's threads and are handed to the asyncio loop with ``call_soon_threadsafe``, where the
station takes them at its next tick.

Start and Switch ask first, in a dialog shown only to the browser that pressed them; Land,
EMERGENCY STOP and its Escape key act at once. Which browsers may press anything at all is
the guard's business (:mod:`~.viser_guard`), not this module's.
"""

from __future__ import annotations

import asyncio
import queue
import threading
import time
from collections.abc import Callable

import viser

from groundstation.dashboard.model import frame_of_report, overview_of
from groundstation.dashboard.pacing import FramePacer, drawn_behind
from groundstation.dashboard.panels import LogLine, LogPanel, StatusPanel
from groundstation.dashboard.plots import PlotHistory, Plots, sample_of
from groundstation.dashboard.scene import Scene, aim_camera
from groundstation.dashboard.server import name_page
from groundstation.dashboard.viser_guard import ask_applied, on_applied
from groundstation.mission.schema import Mission
from groundstation.reports import State, TickReport, Transition
from groundstation.station import FlightResult, Station

RENDER_HZ = 30.0
PLOT_EVERY = 15
"""Redraw the plots every this many scene frames (2 Hz)."""
NOTIFY_S = 8.0
BOX_ACTIONS = ("drag", "roll")


class LiveDashboard:
    """Shows one station's flight on a viser server and gives the operator its controls.

    Args:
        server: a started viser server (see :func:`~.server.start_server`).
        station: the station to show and command; subscribe before it runs.
        mission: its mission.
    """

    def __init__(self, server: viser.ViserServer, station: Station, mission: Mission) -> None:
        self._server = server
        self._station = station
        self._mission = mission
        self._loop: asyncio.AbstractEventLoop | None = None
        self._latest: TickReport | None = None
        self._reported_at = 0.0
        """When the latest report came in (``time.monotonic()``, s)."""
        self._pacer = FramePacer()
        self._ages: dict[int, viser.GuiMarkdownHandle] = {}
        self._transitions: queue.SimpleQueue[Transition] = queue.SimpleQueue()
        self._finished: FlightResult | None = None
        self._stop = threading.Event()
        self.frames_drawn = 0
        """How many frames the dashboard thread has drawn (for tests and benchmarks)."""
        self.ages_s: dict[int, float] = {}
        """By browser: how far behind the flight the last frame it applied was (s)."""
        self.render_ms: list[float] = []
        """Time to draw each frame (ms), newest last (bounded)."""

        overview = overview_of(mission, station.plan)
        gui = server.gui
        self._history = PlotHistory()
        aim_camera(server, overview)
        self.scene = Scene(server, overview)
        with gui.add_folder("Controls"):
            self._start = gui.add_button(
                "Start", color="green", icon=viser.Icon.PLANE_DEPARTURE, hint="Take off and fly"
            )
            self._hold = gui.add_button("Hold", icon=viser.Icon.PLAYER_PAUSE)
            self._land = gui.add_button("Land", color="yellow", icon=viser.Icon.PLANE_ARRIVAL)
            self._switch = gui.add_button(
                "Switch drag/roll", icon=viser.Icon.ARROWS_EXCHANGE, hint="Current box step"
            )
            self._estop = gui.add_button(
                "EMERGENCY STOP", color="red", icon=viser.Icon.ALERT_OCTAGON, hint="Escape key"
            )
        self._status = StatusPanel(gui, overview, "live")
        name_page(server, f"{overview.mission} · live — catenary")
        with gui.add_folder("Plots"):
            self._plots = Plots(gui)
        self._log = LogPanel(gui)
        self._escape = gui.add_command(
            "Emergency stop", hotkey="escape", description="Motors off now"
        )
        self._start.on_click(self._ask_start)
        self._hold.on_click(lambda _: self._toggle_hold())
        self._land.on_click(
            lambda _: self._command(
                lambda: station.request_stop("land requested from the dashboard"),
                "landing requested",
            )
        )
        self._switch.on_click(self._ask_switch)
        self._estop.on_click(lambda _: self._emergency_stop())
        self._escape.on_trigger(lambda _: self._emergency_stop())
        server.on_client_connect(self._on_client)
        server.on_client_disconnect(lambda client: self._gone(client.client_id))
        on_applied(server, self._on_applied)
        station.tick_subscribers.append(self._on_tick)
        station.transition_subscribers.append(self._on_transition)
        self._thread = threading.Thread(target=self._draw_loop, name="dashboard", daemon=True)

    # --- wiring --------------------------------------------------------------------------

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        """Start drawing; controls are handed to ``loop`` (the station's)."""
        self._loop = loop
        self._thread.start()

    def finish(self, result: FlightResult) -> None:
        """The flight is over: show how it ended and disable the controls."""
        self._finished = result

    def close(self) -> None:
        """Stop drawing (the server is stopped by its owner)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _on_tick(self, report: TickReport) -> None:
        self._reported_at = time.monotonic()
        self._latest = report

    # --- the browsers' answers (viser threads) -------------------------------------------

    def _on_client(self, client: viser.ClientHandle) -> None:
        self._ages[client.client_id] = client.gui.add_markdown("drawn –", order=-0.5)

    def _gone(self, client_id: int) -> None:
        self._pacer.gone(client_id)
        self._ages.pop(client_id, None)
        self.ages_s.pop(client_id, None)

    def _on_applied(self, client_id: int, frame: int) -> None:
        applied = self._pacer.answered(client_id, frame, time.monotonic())
        shown = self._ages.get(client_id)
        if applied is None or shown is None:
            return
        self.ages_s[client_id] = applied.age_s
        shown.content = drawn_behind(applied.age_s)

    def _on_transition(self, transition: Transition) -> None:
        self._transitions.put(transition)

    # --- controls (viser threads) --------------------------------------------------------

    def _command(self, request: Callable[[], None], words: str) -> None:
        if self._loop is None or self._loop.is_closed() or self._finished is not None:
            self._notify("Not flying", "the flight is over", "gray")
            return
        self._loop.call_soon_threadsafe(request)
        self._notify("Operator", words, "blue")

    def _ask_start(self, event: viser.GuiEvent) -> None:
        self._confirm(
            event,
            "Start the flight?",
            f"Both quadrotors arm and take off to fly **{self._mission.name}**.",
            "Take off",
            lambda: self._command(self._station.request_start, "start requested"),
        )

    def _ask_switch(self, event: viser.GuiEvent) -> None:
        report = self._latest
        if report is None or report.action not in BOX_ACTIONS:
            return
        step, action = report.step, report.action
        other = BOX_ACTIONS[1 - BOX_ACTIONS.index(action)]

        def switch() -> None:
            now = self._latest
            if now is None or (now.step, now.action) != (step, action):
                self._notify("Not switched", f"step {step + 1} is no longer a {action}", "gray")
                return
            self._command(self._station.request_switch, "switch requested")

        self._confirm(
            event,
            f"Switch step {step + 1} to {other}?",
            f"The step goes on as a {other}: from where the box is to where the step was to "
            "leave it.",
            f"Switch to {other}",
            switch,
        )

    def _confirm(
        self,
        event: viser.GuiEvent,
        question: str,
        detail: str,
        yes: str,
        act: Callable[[], None],
    ) -> None:
        """Ask the browser that pressed a button; ``act`` once it answers yes."""
        client = event.client
        if client is None:  # viser names the client of every click
            return
        answered = threading.Lock()
        with client.gui.add_modal(question) as modal:
            client.gui.add_markdown(detail)
            confirm = client.gui.add_button(yes, color="green")
            cancel = client.gui.add_button("Cancel")

        def answer(go: bool) -> None:
            if not answered.acquire(blocking=False):
                return  # a second click on the closing dialog
            modal.close()
            if go:
                act()

        confirm.on_click(lambda _: answer(True))
        cancel.on_click(lambda _: answer(False))

    def _toggle_hold(self) -> None:
        hold = not self._station.held
        self._command(lambda: self._station.request_hold(hold), "hold" if hold else "resume")

    def _emergency_stop(self) -> None:
        self._command(self._station.request_emergency_stop, "EMERGENCY STOP: motors off")

    def _notify(self, title: str, body: str, color: str) -> None:
        for client in self._server.get_clients().values():
            client.add_notification(
                title, body, color=color, auto_close_seconds=NOTIFY_S, with_close_button=True
            )

    # --- drawing (dashboard thread) ------------------------------------------------------

    def _draw_loop(self) -> None:
        period = 1.0 / RENDER_HZ
        drawn: tuple[TickReport | None, bool] = (None, False)
        next_at = time.perf_counter()
        while not self._stop.is_set():
            self._drain_transitions()
            report, reported_at = self._latest, self._reported_at
            new = report is not None and (report, self._finished is not None) != drawn
            if new and self._pacer.ready(time.monotonic()):
                assert report is not None
                drawn = (report, self._finished is not None)
                started = time.perf_counter()
                self._draw(report)
                self.render_ms.append((time.perf_counter() - started) * 1e3)
                del self.render_ms[:-1000]
                self.frames_drawn += 1
                clients = set(self._server.get_clients())
                self._pacer.sent(self.frames_drawn, clients, time.monotonic(), reported_at)
                ask_applied(self._server, self.frames_drawn)
            next_at += period
            self._stop.wait(max(next_at - time.perf_counter(), 0.0))
            next_at = max(next_at, time.perf_counter() - period)

    def _draw(self, report: TickReport) -> None:
        frame = frame_of_report(report, self._mission)
        self._update_controls(report)
        self.scene.show(frame)
        self._status.show(frame)
        self._history.add(sample_of(frame))
        if self.frames_drawn % PLOT_EVERY == 0:
            self._plots.show(self._history, frame.time_s)

    def _drain_transitions(self) -> None:
        while True:
            try:
                t = self._transitions.get_nowait()
            except queue.Empty:
                return
            words = f"step {t.step + 1} {t.action}: {t.state.value}: {t.reason}"
            self._log.add(LogLine(t.time_s, words, t.warning))
            self._status.note_reason(t.reason)
            if t.warning:
                self._notify("Warning", words, "red")

    def _update_controls(self, report: TickReport) -> None:
        over = self._finished is not None
        waiting = report.state == State.WAITING.value
        grounded = waiting or report.state == State.PREFLIGHT.value  # nothing to hold or switch
        _set(self._start, "disabled", over or not waiting)
        _set(self._hold, "label", "Resume" if report.held else "Hold")
        _set(self._hold, "disabled", over or grounded)
        _set(self._land, "disabled", over)
        _set(self._switch, "disabled", over or grounded or report.action not in BOX_ACTIONS)
        _set(self._estop, "disabled", over)
        if self._finished is not None:
            result = self._finished
            self._status.note_reason(f"flight over — {result.outcome.value}: {result.reason}")


def _set(handle: object, name: str, value: object) -> None:
    """Set a widget property only when it changes (each set is a message to every browser)."""
    if getattr(handle, name) != value:
        setattr(handle, name, value)
