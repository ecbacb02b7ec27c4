"""The dashboard's side panels: mission and state, vehicles, and the flight's log lines.

Plain viser GUI widgets filled from :class:`~.model.DashboardFrame`s; each update only
sends what changed (a markdown whose text is unchanged is not resent).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import viser

from groundstation.dashboard.model import DashboardFrame, Overview
from groundstation.types import VEHICLES

LOG_LINES = 12


@dataclass(frozen=True, slots=True)
class LogLine:
    """One line of the flight's log: a state change or a warning."""

    time_s: float
    text: str
    warning: bool = False


def _number(value: float, unit: str, digits: int = 2) -> str:
    return "–" if not math.isfinite(value) else f"{value:.{digits}f} {unit}"


def _flight_time(flight_time_s: float) -> str:
    """The flight's clock for the panel: from the start; on the ground before it."""
    return "on the ground" if math.isnan(flight_time_s) else f"{flight_time_s:.2f} s"


def _quality(value: float) -> str:
    return "–" if not math.isfinite(value) else f"{100.0 * value:.0f} %"


class _Markdown:
    """A markdown widget that only resends when its text changes."""

    def __init__(self, gui: viser.GuiApi, text: str = "") -> None:
        self._handle = gui.add_markdown(text)
        self._text = text

    def set(self, text: str) -> None:
        if text != self._text:
            self._text = text
            self._handle.content = text


class StatusPanel:
    """Mission, plan step, state and the reason of the last change; one line per vehicle."""

    def __init__(self, gui: viser.GuiApi, overview: Overview, mode: str) -> None:
        self._overview = overview
        self._mode = mode
        self._reason = ""
        with gui.add_folder("Flight"):
            self._flight = _Markdown(gui)
        with gui.add_folder("Vehicles"):
            self._vehicles = _Markdown(gui)

    def note_reason(self, reason: str) -> None:
        """The reason of the last state change."""
        self._reason = reason

    def show(self, frame: DashboardFrame) -> None:
        steps = self._overview.steps
        step = f"{frame.step + 1}/{len(steps)} {frame.action}" if steps else frame.action
        state = frame.state + (" (held)" if frame.held else "")
        lines = [
            f"**Mission** {self._overview.mission} · {self._mode}",
            f"**Time** {_flight_time(frame.flight_time_s)} · "
            f"**tick** {_number(frame.compute_ms, 'ms')}",
            f"**Step** {step}",
            f"**State** `{state}`",
            f"**Why** {self._reason or '–'}",
        ]
        if math.isfinite(frame.box_tilt_rad):
            faces = f" · {frame.faces_rolled} face(s) rolled" if frame.faces_rolled else ""
            lines.append(f"**Box tip** {math.degrees(frame.box_tilt_rad):.1f}°{faces}")
        self._flight.set("  \n".join(lines))
        rows = [
            "| | position (m) | armed | battery | link |",
            "|---|---|---|---|---|",
        ]
        for name in VEHICLES:
            quad = frame.quads.get(name)
            if quad is None:
                rows.append(f"| {name} | not seen | | | |")
                continue
            x, y, z = (float(v) for v in quad.position)
            link = _quality(quad.link_quality) if quad.link == "connected" else f"**{quad.link}**"
            rows.append(
                f"| {name} | {x:.2f}, {y:.2f}, {z:.2f} | {'yes' if quad.armed else 'no'} "
                f"| {_number(quad.battery_v, 'V')} | {link} |"
            )
        self._vehicles.set("\n".join(rows))


class LogPanel:
    """The latest log lines (live), or those around the replay's time."""

    def __init__(self, gui: viser.GuiApi, title: str = "Log") -> None:
        self._lines: deque[LogLine] = deque(maxlen=LOG_LINES)
        with gui.add_folder(title):
            self._markdown = _Markdown(gui, "–")

    def add(self, line: LogLine) -> None:
        self._lines.append(line)
        self._render(self._lines)

    def show(self, lines: Iterable[LogLine], now_s: float | None = None) -> None:
        """Show these lines (a replay: those near ``now_s``, later ones greyed)."""
        self._render(lines, now_s)

    def _render(self, lines: Iterable[LogLine], now_s: float | None = None) -> None:
        text = []
        for line in lines:
            words = line.text.replace("|", "/")
            if line.warning:
                words = f"⚠ **{words}**"
            if now_s is not None and line.time_s > now_s:
                words = f"<span style='opacity:0.45'>{words}</span>"
            text.append(f"`{line.time_s:7.2f}` {words}")
        self._markdown.set("  \n".join(text) or "–")
