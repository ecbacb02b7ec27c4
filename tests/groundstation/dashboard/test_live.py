"""Tests for groundstation.dashboard.live: the live dashboard draws a station's ticks and wires
its controls to the station's requests, without a browser.

Each test builds a real viser server on a free loopback port and a station on the simulated
lab (hover mission, not flown), then hands the dashboard tick reports — made by hand, or the
first real one of the station waiting for its start — and reads the scene's and the controls'
handles back. Clicks are simulated by calling the callbacks the dashboard registered on a
button, as viser does on a click (their event argument is unused).
"""

from __future__ import annotations

import asyncio
import functools
import math
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from drivers.sim import SimBackend
from groundstation.box import ContactGeometry
from groundstation.cable_shape import CABLE_SAMPLES, free_cable
from groundstation.dashboard.live import LiveDashboard
from groundstation.dashboard.scene import LABEL_ABOVE_M
from groundstation.dashboard.server import start_server, stop_server
from groundstation.metrics import FlightRecorder, compute_metrics
from groundstation.mission import load_mission
from groundstation.mission.schema import Mission
from groundstation.reports import TickReport
from groundstation.station import FlightResult, Outcome, Station
from groundstation.types import (
    BoxState,
    LinkState,
    MocapFrame,
    Pose,
    VehicleStatus,
    vector,
)
from tests.groundstation.dashboard.browser_support import wait_until
from tests.groundstation.dashboard.raw_client import RawClient

MISSIONS = Path(__file__).resolve().parents[3] / "missions"
LOOPBACK = "127.0.0.1"
CF1_AT = (-0.3, 0.05, 0.6)
CF2_AT = (0.3, -0.05, 0.62)
BOX_AT = (1.5, 1.5, 0.0775)


@functools.cache
def _mission(name: str) -> Mission:
    return load_mission(MISSIONS / f"{name}.yaml").mission


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((LOOPBACK, 0))
        return probe.getsockname()[1]


def _quaternion(yaw_rad: float) -> np.ndarray:
    return vector((0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2)), 4)


def _pose(at: tuple[float, float, float], yaw_rad: float = 0.0) -> Pose:
    return Pose(vector(at), _quaternion(yaw_rad))


def _status() -> VehicleStatus:
    return VehicleStatus(True, True, 3.9, 1.0, 0.6, LinkState.CONNECTED, False)


def _report(
    *,
    action: str = "move",
    state: str = "flying",
    poses: dict[str, Pose] | None = None,
    desired: tuple[np.ndarray, float] | None = None,
    in_contact: bool = False,
    held: bool = False,
    time_s: float = 5.0,
) -> TickReport:
    if poses is None:
        poses = {"cf1": _pose(CF1_AT, 0.4), "cf2": _pose(CF2_AT, -0.2), "box": _pose(BOX_AT, 0.3)}
    box = BoxState(vector(BOX_AT), vector((0.0, 0.0, 0.0)), 0.3, 0.0, 0.0, 0.0)
    contact = ContactGeometry(math.pi / 12, math.pi / 4, 0.05, 0.42) if in_contact else None
    return TickReport(
        frame=MocapFrame(round(time_s * 120), time_s, poses, time_s + 0.004),
        step=1,
        action=action,
        state=state,
        setpoints={},
        statuses={"cf1": _status(), "cf2": _status()},
        compute_ms=0.4,
        desired_box=desired,
        box=box,
        contact=contact,
        in_contact=in_contact,
        cable_tension_n={"cf1": 0.2, "cf2": 0.25},
        held=held,
    )


@dataclass
class Live:
    dashboard: LiveDashboard
    station: Station


@pytest.fixture
def live() -> Iterator[Live]:
    mission = _mission("hover")
    backend = SimBackend(mission, seed=0, speed=None)
    server = start_server(LOOPBACK, _free_port())
    try:
        station = Station(mission, backend.fleet, backend.mocap, wait_for_start=True)
        dashboard = LiveDashboard(server, station, mission)
        yield Live(dashboard, station)
        dashboard.close()
    finally:
        stop_server(server)
        backend.close()


def _wxyz(quaternion_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = quaternion_xyzw
    return np.array([w, x, y, z])


def _click(button: object) -> None:
    """What viser does when a browser clicks ``button``: call its click callbacks."""
    for callback in button._impl.update_cb:  # type: ignore[attr-defined]
        callback(None)


# --- drawing -----------------------------------------------------------------------------------


def test_a_report_moves_the_quads_the_box_and_the_cable(live: Live) -> None:
    report = _report()
    live.dashboard._draw(report)
    scene = live.dashboard.scene
    for name in ("cf1", "cf2"):
        pose = report.frame.poses[name]
        handle = scene.quads[name]
        assert handle.visible
        np.testing.assert_allclose(handle.position, pose.position, atol=1e-12)
        np.testing.assert_allclose(handle.wxyz, _wxyz(pose.quaternion_xyzw), atol=1e-12)
    assert scene.box.visible
    np.testing.assert_allclose(scene.box.position, BOX_AT, atol=1e-12)
    np.testing.assert_allclose(scene.box.wxyz, _wxyz(_quaternion(0.3)), atol=1e-12)
    assert not scene.ghost.visible, "no box reference tracked"
    # A free catenary from cf1 to cf2: the tube's bones on the catenary's points.
    cable = free_cable(vector(CF1_AT), vector(CF2_AT), 1.0, 0.01)  # hover.yaml's cable
    points = scene.cable_points
    assert points is not None and points.shape == (CABLE_SAMPLES, 3)
    np.testing.assert_allclose(points[0], CF1_AT, atol=1e-9)
    np.testing.assert_allclose(points[-1], CF2_AT, atol=1e-9)
    assert np.min(points[:, 2]) < min(CF1_AT[2], CF2_AT[2]) - 0.1, "the cable sags"
    np.testing.assert_allclose(points, cable.points, atol=1e-9)
    assert len(scene.contact_points) == 0


def test_the_trails_end_where_the_quads_and_the_box_are_drawn(live: Live) -> None:
    """A trail's beads are where the frames that dropped them drew the thing."""
    first = _report(time_s=5.0)
    moved = {"cf1": (-0.1, 0.05, 0.7), "cf2": (0.5, -0.05, 0.7), "box": (1.6, 1.5, 0.0775)}
    poses = {name: _pose(at) for name, at in moved.items()}
    live.dashboard._draw(first)
    live.dashboard._draw(_report(time_s=5.05, poses=poses))  # too soon for a new bead
    assert all(len(live.dashboard.scene.trail_beads(name)) == 1 for name in moved)
    live.dashboard._draw(_report(time_s=5.15, poses=poses))
    for name, at in moved.items():
        beads = live.dashboard.scene.trail_beads(name)
        assert len(beads) == 2
        np.testing.assert_allclose(beads[-1], at, atol=1e-12)


def test_a_pressed_cable_shows_its_contacts(live: Live) -> None:
    live.dashboard._draw(_report(action="drag", state="action", in_contact=True))
    scene = live.dashboard.scene
    points = scene.cable_points
    assert points is not None and points.shape == (CABLE_SAMPLES, 3)
    contacts = scene.contact_points
    assert contacts.shape == (2, 3)
    # cf1 → contact → contact → cf2: both contacts are corners of the drawn cable.
    corners = [int(np.argmin(np.linalg.norm(points - c, axis=1))) for c in contacts]
    np.testing.assert_allclose(points[corners], contacts, atol=1e-12)
    assert 0 < corners[0] < corners[1] < CABLE_SAMPLES - 1
    # On the rear edges of the 0.155 m cube turned to yaw 0.3, 0.05 m above the floor.
    heading = np.array([math.cos(0.3), math.sin(0.3)])
    left = np.array([-heading[1], heading[0]])
    rear = np.array(BOX_AT[:2]) - 0.0775 * heading
    for contact, side in zip(contacts, (-1.0, 1.0), strict=True):
        np.testing.assert_allclose(contact[:2], rear + side * 0.0775 * left, atol=1e-6)
        assert contact[2] == pytest.approx(0.05, abs=1e-6)
    # Off the box again: the dots go.
    live.dashboard._draw(_report(time_s=5.1))
    assert len(scene.contact_points) == 0


def test_the_desired_box_shows_as_a_ghost(live: Live) -> None:
    desired = (np.array([1.4, 1.5, 0.0775]), math.pi / 2)
    live.dashboard._draw(_report(action="drag", state="action", desired=desired))
    ghost = live.dashboard.scene.ghost
    assert ghost.visible
    np.testing.assert_allclose(ghost.position, desired[0], atol=1e-12)
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(ghost.wxyz, [c, 0.0, 0.0, c], atol=1e-12)


def test_a_quad_mocap_does_not_see_is_hidden_with_the_cable(live: Live) -> None:
    scene = live.dashboard.scene
    live.dashboard._draw(_report())
    assert scene.quads["cf2"].visible and scene.cable_points is not None
    poses = {"cf1": _pose(CF1_AT), "box": _pose(BOX_AT)}
    live.dashboard._draw(_report(poses=poses, time_s=5.1))
    assert scene.quads["cf1"].visible
    assert not scene.quads["cf2"].visible
    assert scene.cable_points is None
    live.dashboard._draw(_report(poses={"cf1": _pose(CF1_AT), "cf2": _pose(CF2_AT)}, time_s=5.2))
    assert not scene.box.visible


def test_the_plots_get_the_quad_heights(live: Live) -> None:
    for k in range(10):
        live.dashboard._draw(_report(time_s=5.0 + 0.1 * k))
    # The "Quad heights" chart: time, cf1 z, cf2 z.
    heights = next(handle for handle in live.dashboard._plots._handles if "heights" in handle.title)
    times, cf1, cf2 = (np.asarray(series) for series in heights.data)
    np.testing.assert_allclose(times, 5.0 + 0.1 * np.arange(10), atol=1e-9)
    np.testing.assert_allclose(cf1, CF1_AT[2])
    np.testing.assert_allclose(cf2, CF2_AT[2])


def test_the_first_real_tick_of_a_waiting_station_is_drawn(live: Live) -> None:
    # Run the station until its first tick on the ground, then stop it before take-off.
    reports: list[TickReport] = []

    def first_tick(report: TickReport) -> None:
        reports.append(report)
        live.station.request_stop("test: seen one tick")

    live.station.tick_subscribers.append(first_tick)
    result = asyncio.run(live.station.run())
    assert result.outcome is Outcome.INTERRUPTED
    report = reports[0]
    assert report.state == "waiting"

    live.dashboard._draw(report)
    scene = live.dashboard.scene
    start = _mission("hover").vehicle("cf1").initial_position_m
    for name in ("cf1", "cf2"):
        np.testing.assert_allclose(
            scene.quads[name].position, report.frame.poses[name].position, atol=1e-12
        )
    # The quads stand where the mission puts them (mocap noise is about 1 mm).
    assert start is not None
    np.testing.assert_allclose(scene.quads["cf1"].position[:2], start[:2], atol=0.02)
    assert scene.box.visible
    np.testing.assert_allclose(scene.box.position[:2], [1.5, 1.5], atol=0.02)
    assert scene.cable_points is not None
    assert not live.dashboard._start.disabled, "waiting: the operator may start"


def test_the_drawing_thread_draws_the_latest_tick(live: Live) -> None:
    loop = asyncio.new_event_loop()
    try:
        live.dashboard.start(loop)
        report = _report()
        for subscriber in live.station.tick_subscribers:  # as the station publishes a tick
            subscriber(report)
        deadline = time.monotonic() + 5.0
        while live.dashboard.frames_drawn < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert live.dashboard.frames_drawn >= 1
        np.testing.assert_allclose(live.dashboard.scene.quads["cf1"].position, CF1_AT)
        time.sleep(0.2)
        assert live.dashboard.frames_drawn == 1, "an unchanged report is not drawn again"
        live.dashboard.close()
        assert not live.dashboard._thread.is_alive()
    finally:
        loop.close()


# --- controls ----------------------------------------------------------------------------------


def _enabled(live: Live) -> dict[str, bool]:
    d = live.dashboard
    buttons = {
        "start": d._start,
        "hold": d._hold,
        "land": d._land,
        "switch": d._switch,
        "estop": d._estop,
    }
    return {name: not button.disabled for name, button in buttons.items()}


def test_waiting_on_the_ground_only_start_land_and_stop_are_offered(live: Live) -> None:
    live.dashboard._update_controls(_report(action="takeoff", state="waiting"))
    assert _enabled(live) == {
        "start": True,
        "hold": False,
        "land": True,
        "switch": False,
        "estop": True,
    }


def test_in_preflight_only_land_and_stop_are_offered(live: Live) -> None:
    live.dashboard._update_controls(_report(action="drag", state="preflight"))
    assert _enabled(live) == {
        "start": False,
        "hold": False,
        "land": True,
        "switch": False,
        "estop": True,
    }


def test_flying_a_hover_step_start_and_switch_are_disabled(live: Live) -> None:
    for action in ("takeoff", "move", "hold"):
        live.dashboard._update_controls(_report(action=action, state="flying"))
        assert _enabled(live) == {
            "start": False,
            "hold": True,
            "land": True,
            "switch": False,
            "estop": True,
        }, action


@pytest.mark.parametrize("action", ["drag", "roll"])
def test_on_a_box_step_the_switch_is_offered(live: Live, action: str) -> None:
    live.dashboard._update_controls(_report(action=action, state="action"))
    enabled = _enabled(live)
    assert enabled["switch"] and not enabled["start"]


def test_hold_reads_resume_while_held(live: Live) -> None:
    live.dashboard._update_controls(_report(held=True))
    assert live.dashboard._hold.label == "Resume"
    live.dashboard._update_controls(_report(held=False))
    assert live.dashboard._hold.label == "Hold"


def _result() -> FlightResult:
    metrics = compute_metrics(FlightRecorder(), success=True, wall_time_s=1.0)
    return FlightResult(Outcome.COMPLETED, "every step done", metrics)


def test_after_the_flight_every_control_is_disabled(live: Live) -> None:
    live.dashboard.finish(_result())
    live.dashboard._update_controls(_report(action="drag", state="action"))
    assert not any(_enabled(live).values())


def _recording(
    monkeypatch: pytest.MonkeyPatch, station: Station, names: tuple[str, ...]
) -> list[tuple[str, tuple[object, ...]]]:
    """Replace the station's requests by recorders; the calls, in order."""
    calls: list[tuple[str, tuple[object, ...]]] = []

    def recorder(name: str) -> Callable[..., None]:
        return lambda *args: calls.append((name, args))

    for name in names:
        monkeypatch.setattr(station, name, recorder(name))
    return calls


REQUESTS = (
    "request_start",
    "request_hold",
    "request_stop",
    "request_switch",
    "request_emergency_stop",
)


def test_each_button_hands_its_request_to_the_station_loop(
    live: Live, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Hold, Land and the emergency stop act at once (Start and Switch ask first: they are
    answered in a browser's dialog, see test_guard)."""
    calls = _recording(monkeypatch, live.station, REQUESTS)
    d = live.dashboard
    loop = asyncio.new_event_loop()
    try:
        d.start(loop)
        _click(d._hold)
        _click(d._land)
        _click(d._estop)
        for callback in d._escape._impl.trigger_cb:  # the Escape key
            callback(None)  # type: ignore[arg-type]
        assert calls == [], "requests wait for the station's loop"
        loop.run_until_complete(asyncio.sleep(0.05))
    finally:
        d.close()
        loop.close()
    assert [name for name, _ in calls] == [
        "request_hold",
        "request_stop",
        "request_emergency_stop",
        "request_emergency_stop",
    ]
    assert calls[0][1] == (True,), "not held: Hold asks to hold"
    assert "dashboard" in str(calls[1][1][0])


def test_hold_toggles_from_what_the_station_does(
    live: Live, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _recording(monkeypatch, live.station, ("request_hold",))
    loop = asyncio.new_event_loop()
    try:
        live.dashboard.start(loop)
        live.station.held = True
        _click(live.dashboard._hold)
        loop.run_until_complete(asyncio.sleep(0.05))
    finally:
        live.dashboard.close()
        loop.close()
    assert calls == [("request_hold", (False,))], "held: the button resumes"


def test_no_request_reaches_the_station_before_start_or_after_the_flight(
    live: Live, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _recording(monkeypatch, live.station, REQUESTS)
    d = live.dashboard
    _click(d._estop)  # no loop yet: nothing to hand it to
    loop = asyncio.new_event_loop()
    try:
        d.start(loop)
        d.finish(_result())
        _click(d._land)
        _click(d._estop)
        loop.run_until_complete(asyncio.sleep(0.05))
    finally:
        d.close()
        loop.close()
    assert calls == []


def test_a_frame_reaches_a_page_as_one_batch_of_poses(live: Live) -> None:
    """A page applies a websocket frame at once, and poses in the picture they arrive for
    (geometry, colours and sizes a picture later): so a drawn frame must be one batch in
    which every moving part — quads, labels, box, cable, contacts, trails — is a pose."""
    client = RawClient(live.dashboard._server.get_port(), origin=None)
    try:
        client.find(lambda m: m.get("type") == "GuiButtonMessage", "the page's controls")
        report = _report(action="drag", state="action", in_contact=True, time_s=7.0)
        live.dashboard._draw(report)
        cf1 = [float(v) for v in report.frame.poses["cf1"].position]

        def moved_cf1(batch: list[dict[str, Any]]) -> bool:
            return any(
                m["type"] == "SetPositionMessage" and m["name"] == "/cf1" and m["position"] == cf1
                for m in batch
            )

        wait_until(lambda: any(map(moved_cf1, list(client.batches))), 10.0, "the frame")
        batch = next(b for b in list(client.batches) if moved_cf1(b))
        scene_types = {m["type"] for m in batch if "name" in m and m["name"].startswith("/")}
        assert scene_types <= {
            "SetPositionMessage",
            "SetOrientationMessage",
            "SetBonePositionMessage",
            "SetBoneOrientationMessage",
            "SetSceneNodeVisibilityMessage",
        }, f"a moving part changed other than by a pose: {scene_types}"
        bones: dict[str, dict[int, list[float]]] = {}
        for m in batch:
            if m["type"] == "SetBonePositionMessage":
                bones.setdefault(m["name"], {})[m["bone_index"]] = m["position"]
        cables = [name for name in bones if name.startswith("/cable/")]
        assert len(cables) == 1
        drawn = np.array([bones[cables[0]][i] for i in range(CABLE_SAMPLES)])
        np.testing.assert_allclose(drawn, live.dashboard.scene.cable_points, atol=1e-12)
        np.testing.assert_allclose(
            [bones["/contacts"][0], bones["/contacts"][1]],
            live.dashboard.scene.contact_points,
            atol=1e-12,
        )
        np.testing.assert_allclose(bones["/trails/cf1"][0], cf1, atol=1e-12)
        labels = [m for m in batch if m["type"] == "SetPositionMessage"]
        label = next(m["position"] for m in labels if m["name"] == "/labels/cf1")
        np.testing.assert_allclose(label, np.add(cf1, (0.0, 0.0, LABEL_ABOVE_M)), atol=1e-12)
    finally:
        client.close()
