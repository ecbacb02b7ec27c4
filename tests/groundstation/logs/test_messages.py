"""The flight log's messages: every one valid against its schema and Foxglove's, never NaN.

Messages come from hand-built tick reports (each case on its own) and from 11 s of the
paper's semicircle drag flown in the simulated lab (take-off, approach, contact and the start
of the drag), then a stop request and the landing.
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from jsonschema import Draft7Validator

from drivers.sim import SimBackend
from groundstation.box import ContactGeometry, contact_points
from groundstation.logs.messages import TelemetryEncoder, foxglove_time, log_time_ns
from groundstation.logs.schemas import SCHEMAS, TOPICS
from groundstation.mission import load_mission
from groundstation.mission.plan import box_geometry, build_plan
from groundstation.mission.schema import Mission
from groundstation.reports import State, TickReport, Transition
from groundstation.station import Station
from groundstation.types import (
    BoxState,
    LinkState,
    MocapFrame,
    Pose,
    Setpoint,
    VehicleStatus,
    vector,
)

MISSIONS = Path(__file__).resolve().parents[3] / "missions"
FOXGLOVE_TOPICS = {"/tf", "/scene", "/log"}
FLIGHT_S = 12.0
RATE_HZ = 120.0

Message = tuple[str, int, dict[str, Any]]
Validators = dict[str, list[Draft7Validator]]


@functools.cache
def _mission(name: str) -> Mission:
    return load_mission(MISSIONS / f"{name}.yaml").mission


def _encoder(name: str = "drag_semicircle") -> TelemetryEncoder:
    mission = _mission(name)
    return TelemetryEncoder(mission, build_plan(mission))


def _pose(x: float, y: float, z: float, yaw_rad: float = 0.0) -> Pose:
    return Pose(
        vector((x, y, z)), vector((0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2)), 4)
    )


def _status(battery_v: float = 3.9, thrust_n: float = 0.6) -> VehicleStatus:
    return VehicleStatus(True, True, battery_v, 1.0, thrust_n, LinkState.CONNECTED, False)


BOX_AT = (0.0, 1.0, 0.0775)
CF1_AT = (-0.6, 0.7, 0.5)
CF2_AT = (-0.6, 1.3, 0.5)


def _report(
    index: int = 0,
    poses: dict[str, Pose] | None = None,
    *,
    setpoints: dict[str, Setpoint] | None = None,
    statuses: dict[str, VehicleStatus] | None = None,
    desired: tuple[np.ndarray, float] | None = None,
    compute_ms: float = 0.3,
    tensions: dict[str, float] | None = None,
) -> TickReport:
    """A tick at frame ``index`` of a 120 Hz mocap: all bodies seen unless ``poses`` says."""
    if poses is None:
        poses = {"cf1": _pose(*CF1_AT), "cf2": _pose(*CF2_AT), "box": _pose(*BOX_AT)}
    time_s = index / RATE_HZ
    return TickReport(
        frame=MocapFrame(index, time_s, poses, time_s + 0.004),
        step=1,
        action="drag",
        state="action",
        setpoints={} if setpoints is None else setpoints,
        statuses={"cf1": _status(), "cf2": _status()} if statuses is None else statuses,
        compute_ms=compute_ms,
        desired_box=desired,
        box=None,
        contact=None,
        in_contact=False,
        cable_tension_n={"cf1": math.nan, "cf2": math.nan} if tensions is None else tensions,
    )


def _box_state(position: tuple[float, float, float] = BOX_AT, yaw_rad: float = 0.0) -> BoxState:
    return BoxState(vector(position), vector((0.1, 0.0, 0.0)), yaw_rad, 0.0, 0.01, 0.0)


CONTACT = ContactGeometry(math.pi / 12, math.pi / 4, 0.05, 0.42)
SETPOINTS = {
    name: Setpoint(vector(at), vector((0.1, 0.2, 0.0)), vector((0.0, 0.0, 0.1)), 0.1, 0.0)
    for name, at in (("cf1", CF1_AT), ("cf2", CF2_AT))
}


# --- checking -----------------------------------------------------------------------------


@pytest.fixture(scope="session")
def validators(official_schemas: dict[str, dict]) -> Validators:
    """Per topic: a validator of our schema and, for Foxglove's topics, of the official one."""
    result = {}
    for topic, name in TOPICS.items():
        result[topic] = [Draft7Validator(SCHEMAS[name])]
        if topic in FOXGLOVE_TOPICS:
            result[topic].append(Draft7Validator(official_schemas[name]))
    return result


def _stamps(topic: str, message: dict[str, Any]) -> Iterator[dict[str, int]]:
    if topic == "/tf":
        yield from (transform["timestamp"] for transform in message["transforms"])
    elif topic == "/scene":
        yield from (entity["timestamp"] for entity in message["entities"])
    else:
        yield message["timestamp"]


def check(messages: list[Message], validators: Validators) -> None:
    """Every message on a known topic, valid, finite JSON, stamped with its log time."""
    for topic, time_ns, message in messages:
        assert topic in TOPICS, topic
        for validator in validators[topic]:
            errors = list(validator.iter_errors(message))
            assert not errors, f"{topic}: {errors[0].message} at {list(errors[0].absolute_path)}"
        json.dumps(message, allow_nan=False)
        assert isinstance(time_ns, int)
        for stamp in _stamps(topic, message):
            assert stamp == foxglove_time(time_ns)


def _by_topic(messages: list[Message], topic: str) -> list[dict[str, Any]]:
    return [message for t, _, message in messages if t == topic]


def _entity(scene: dict[str, Any], entity_id: str) -> dict[str, Any] | None:
    return next((e for e in scene["entities"] if e["id"] == entity_id), None)


def _points(line: dict[str, Any]) -> np.ndarray:
    return np.array([[p["x"], p["y"], p["z"]] for p in line["points"]])


# --- the schemas --------------------------------------------------------------------------


def test_schemas_are_named_by_their_titles_and_valid_draft_7() -> None:
    assert set(TOPICS.values()) == set(SCHEMAS)
    for name, schema in SCHEMAS.items():
        assert schema["title"] == name
        Draft7Validator.check_schema(schema)


def _field_lists(schema: dict[str, Any], path: str = "") -> Iterator[tuple[str, Any]]:
    """(path, (title, property names, required names)) of every object in a schema."""
    if "properties" in schema:
        yield (
            path,
            (schema.get("title"), list(schema["properties"]), set(schema.get("required", ()))),
        )
        for key, value in schema["properties"].items():
            yield from _field_lists(value, f"{path}.{key}")
    if "items" in schema:
        yield from _field_lists(schema["items"], f"{path}[]")


@pytest.mark.parametrize(
    "name", ["foxglove.FrameTransforms", "foxglove.SceneUpdate", "foxglove.Log"]
)
def test_foxglove_schemas_have_the_official_fields(
    name: str, official_schemas: dict[str, dict]
) -> None:
    ours, official = dict(_field_lists(SCHEMAS[name])), dict(_field_lists(official_schemas[name]))
    assert set(ours) == set(official)
    for path, (title, fields, required) in official.items():
        our_title, our_fields, our_required = ours[path]
        assert our_title == title, path
        assert our_fields == fields, path
        # The official time objects leave sec and nsec optional; ours require them.
        assert required <= our_required, path


def _parse_problems(schema: Any, path: str = "$") -> Iterator[str]:
    """What Foxglove's JSON Schema parser would reject."""
    if isinstance(schema, list):
        for index, item in enumerate(schema):
            yield from _parse_problems(item, f"{path}[{index}]")
        return
    if not isinstance(schema, dict):
        return
    kind = schema.get("type")
    if isinstance(kind, list):
        yield f"{path}: union type {kind}"
    if kind == "null":
        yield f"{path}: null type"
    if kind == "object" and "properties" not in schema:
        yield f"{path}: object without properties"
    if kind == "array" and schema.get("items", {}).get("type") == "array":
        yield f"{path}: array of arrays"
    for key, value in schema.items():
        if isinstance(value, dict | list):
            yield from _parse_problems(value, f"{path}.{key}")


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_schema_is_one_foxglove_can_parse(name: str) -> None:
    assert list(_parse_problems(SCHEMAS[name])) == []


def test_the_parser_check_catches_what_foxglove_rejects() -> None:
    bad = {
        "type": "object",
        "properties": {
            "a": {"type": ["number", "null"]},
            "b": {"type": "object"},
            "c": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
            "d": {"type": "null"},
        },
    }
    assert len(list(_parse_problems(bad))) == 4


# --- a flight in the simulated lab ----------------------------------------------------------


class _Flight:
    """The semicircle drag flown for 12 s (into the drag), then stopped; every tick and
    transition encoded."""

    def __init__(self) -> None:
        self.mission = _mission("drag_semicircle")
        backend = SimBackend(self.mission, seed=3, speed=None)
        self.station = Station(self.mission, backend.fleet, backend.mocap)
        self.encoder = TelemetryEncoder(self.mission, self.station.plan)
        self.ticks: list[tuple[TickReport, list[Message]]] = []
        self.messages: list[Message] = []
        self.station.tick_subscribers.append(self._tick)
        self.station.transition_subscribers.append(self._transition)
        try:
            asyncio.run(self.station.run())
        finally:
            backend.close()

    def _tick(self, report: TickReport) -> None:
        if report.frame.time_s >= FLIGHT_S:
            self.station.request_stop()
        messages = self.encoder.tick(report, report.box, report.contact, report.in_contact)
        self.ticks.append((report, messages))
        self.messages.extend(messages)

    def _transition(self, transition: Transition) -> None:
        self.messages.extend(self.encoder.transition(transition))


@pytest.fixture(scope="module")
def flight() -> _Flight:
    return _Flight()


@pytest.mark.slow
def test_every_flight_message_is_valid(flight: _Flight, validators: Validators) -> None:
    check(flight.messages, validators)
    assert {topic for topic, _, _ in flight.messages} == set(TOPICS)


@pytest.mark.slow
def test_flight_messages_are_logged_at_the_frame_time(flight: _Flight) -> None:
    for report, messages in flight.ticks:
        assert {time_ns for _, time_ns, _ in messages} == {log_time_ns(report.frame.time_s)}


@pytest.mark.slow
def test_flight_tf_has_the_desired_box_while_dragging(flight: _Flight) -> None:
    dragging = [
        (report, messages)
        for report, messages in flight.ticks
        if report.desired_box is not None and len(report.frame.poses) == 3
    ]
    assert len(dragging) > 100
    for _, messages in dragging:
        (tf,) = _by_topic(messages, "/tf")
        children = {transform["child_frame_id"] for transform in tf["transforms"]}
        assert children == {"cf1", "cf2", "box", "box_desired"}


@pytest.mark.slow
def test_flight_cable_ends_at_the_quads(flight: _Flight) -> None:
    shapes = set()
    for report, messages in flight.ticks:
        for scene in _by_topic(messages, "/scene"):
            cable = _entity(scene, "cable")
            assert cable is not None
            shapes.add(next(m["value"] for m in cable["metadata"] if m["key"] == "shape"))
            points = _points(cable["lines"][0])
            assert points[0] == pytest.approx(report.frame.poses["cf1"].position, abs=1e-12)
            assert points[-1] == pytest.approx(report.frame.poses["cf2"].position, abs=1e-12)
    assert {"catenary", "contact"} <= shapes


@pytest.mark.slow
def test_flight_logs_every_transition(flight: _Flight) -> None:
    lines = [log["message"] for log in _by_topic(flight.messages, "/log")]
    assert lines[0] == "step 1 takeoff: start → taking_off: climbing to 0.5 m"
    assert any(line.startswith("step 2 drag: free → initial_contact: ") for line in lines)
    warnings = [log for log in _by_topic(flight.messages, "/log") if log["level"] == 3]
    assert [w["message"] for w in warnings] == [
        "step 2 drag: action: aborting: interrupted by the user"
    ]
    phases = _by_topic(flight.messages, "/station/phase")
    assert len(phases) == len(lines)
    assert {phase["name"] for phase in phases} == {"1:takeoff", "2:drag"}


# --- hand-built ticks -------------------------------------------------------------------------


def test_tf_has_the_four_frames(validators: Validators) -> None:
    desired = (np.array([0.1, 1.0, 0.0775]), math.pi / 2)
    messages = _encoder().tick(_report(desired=desired), _box_state(), None, False)
    check(messages, validators)
    (tf,) = _by_topic(messages, "/tf")
    frames = {t["child_frame_id"]: t for t in tf["transforms"]}
    assert set(frames) == {"cf1", "cf2", "box", "box_desired"}
    assert all(t["parent_frame_id"] == "world" for t in tf["transforms"])
    assert frames["cf2"]["translation"] == {"x": -0.6, "y": 1.3, "z": 0.5}
    half = math.sqrt(0.5)
    assert frames["box_desired"]["rotation"] == pytest.approx(
        {"x": 0.0, "y": 0.0, "z": half, "w": half}
    )
    (wanted,) = _by_topic(messages, "/box/desired")
    assert wanted["position"] == [0.1, 1.0, 0.0775]
    assert wanted["velocity"] == [0.0, 0.0, 0.0]
    assert wanted["yaw"] == pytest.approx(math.pi / 2)
    assert wanted["tilt"] == 0.0


def test_unseen_bodies_are_left_out(validators: Validators) -> None:
    report = _report(poses={"cf1": _pose(*CF1_AT)})
    messages = _encoder().tick(report, None, CONTACT, True)
    check(messages, validators)
    topics = {topic for topic, _, _ in messages}
    assert topics == {"/tf", "/cf1/state", "/cf1/status", "/cf2/status", "/station/tick", "/scene"}
    (tf,) = _by_topic(messages, "/tf")
    assert [t["child_frame_id"] for t in tf["transforms"]] == ["cf1"]
    (scene,) = _by_topic(messages, "/scene")
    assert _entity(scene, "box") is None
    assert _entity(scene, "cable") is None


def test_box_state_and_quad_messages(validators: Validators) -> None:
    report = _report(setpoints=SETPOINTS)
    messages = _encoder().tick(report, _box_state(yaw_rad=0.3), None, False)
    check(messages, validators)
    (box,) = _by_topic(messages, "/box/state")
    assert box["position"] == list(BOX_AT)
    assert box["velocity"] == [0.1, 0.0, 0.0]
    assert (box["yaw"], box["tilt"]) == (0.3, 0.01)
    (state,) = _by_topic(messages, "/cf1/state")
    assert state["position"] == list(CF1_AT)
    assert state["orientation"] == [0.0, 0.0, 0.0, 1.0]
    assert state["velocity"] == [0.1, 0.2, 0.0]  # the setpoint's
    (setpoint,) = _by_topic(messages, "/cf2/setpoint")
    assert setpoint["position"] == list(CF2_AT)
    assert setpoint["acceleration"] == [0.0, 0.0, 0.1]
    assert (setpoint["yaw"], setpoint["yaw_rate"]) == (0.1, 0.0)
    (tick,) = _by_topic(messages, "/station/tick")
    assert tick["compute_ms"] == 0.3
    assert tick["frame_age_ms"] == pytest.approx(4.0)
    assert tick["missed"] == 0 and tick["in_flight"] is False


def test_estimated_cable_tension_is_logged_only_when_known(validators: Validators) -> None:
    report = _report(tensions={"cf1": 0.42, "cf2": math.nan})
    messages = _encoder().tick(report, None, None, False)
    check(messages, validators)
    assert _by_topic(messages, "/cf1/state")[0]["cable_tension"] == 0.42
    assert "cable_tension" not in _by_topic(messages, "/cf2/state")[0]


def test_quad_velocity_is_zero_without_a_setpoint() -> None:
    messages = _encoder().tick(_report(), None, None, False)
    assert {topic for topic, _, _ in messages} >= {"/cf1/state", "/cf2/state"}
    assert not _by_topic(messages, "/cf1/setpoint")
    assert _by_topic(messages, "/cf1/state")[0]["velocity"] == [0.0, 0.0, 0.0]


def test_slow_topics_come_every_so_many_ticks() -> None:
    encoder = _encoder()
    per_tick = [encoder.tick(_report(index), None, None, False) for index in range(13 * 120)]
    scenes = [i for i, m in enumerate(per_tick) if _by_topic(m, "/scene")]
    statuses = [i for i, m in enumerate(per_tick) if _by_topic(m, "/cf1/status")]
    assert scenes == list(range(0, len(per_tick), 4))
    assert statuses == list(range(0, len(per_tick), 12))
    floors = [
        i
        for i, m in enumerate(per_tick)
        if any(_entity(s, "floor") for s in _by_topic(m, "/scene"))
    ]
    assert floors == [0, 600, 1200]  # the first scene update, then every 5 s
    paths = [
        i
        for i, m in enumerate(per_tick)
        if any(_entity(s, "desired_path") for s in _by_topic(m, "/scene"))
    ]
    assert paths == floors


def test_the_tick_carries_the_stations_missed_frames_and_whether_it_is_the_flights() -> None:
    """The station counts missed frames (one place); the log writes its count, not a guess."""
    encoder = _encoder()
    ticks = [
        _by_topic(
            encoder.tick(
                dataclasses.replace(_report(index), missed_frames=missed, flight_start_s=start),
                None,
                None,
                False,
            ),
            "/station/tick",
        )[0]
        for index, missed, start in ((0, 0, None), (1, 0, 1 / RATE_HZ), (5, 3, 1 / RATE_HZ))
    ]
    assert [t["missed"] for t in ticks] == [0, 0, 3]
    assert [t["in_flight"] for t in ticks] == [False, True, True]


def test_unknown_status_values_are_left_out(validators: Validators) -> None:
    statuses = {"cf1": _status(battery_v=math.nan, thrust_n=math.nan), "cf2": _status()}
    messages = _encoder().tick(_report(statuses=statuses), None, None, False)
    check(messages, validators)
    (cf1,) = _by_topic(messages, "/cf1/status")
    assert cf1 == {
        "timestamp": {"sec": 0, "nsec": 0},
        "armed": True,
        "flying": True,
        "locked": False,
        "link_quality": 1.0,
        "link": "connected",
    }
    (cf2,) = _by_topic(messages, "/cf2/status")
    assert (cf2["battery_v"], cf2["thrust_n"]) == (3.9, 0.6)


def test_nan_is_never_emitted(validators: Validators) -> None:
    nan = math.nan
    setpoints = {
        "cf1": Setpoint(vector((nan, 0.0, 0.5))),
        "cf2": Setpoint(vector(CF2_AT), yaw_rad=math.inf),
    }
    poses = {"cf1": _pose(*CF1_AT), "cf2": _pose(*CF2_AT), "box": _pose(nan, 1.0, 0.1)}
    report = _report(
        poses=poses, setpoints=setpoints, desired=(np.array([nan, 0.0, 0.0]), 0.0), compute_ms=nan
    )
    messages = _encoder().tick(report, _box_state(position=(0.0, nan, 0.0)), CONTACT, True)
    check(messages, validators)
    topics = {topic for topic, _, _ in messages}
    assert topics == {"/tf", "/cf1/state", "/cf2/state", "/cf1/status", "/cf2/status", "/scene"}
    (scene,) = _by_topic(messages, "/scene")
    assert _entity(scene, "cable") is None  # in contact, but the box is nowhere


def test_free_cable_hangs_between_the_quads(validators: Validators) -> None:
    messages = _encoder().tick(_report(), None, CONTACT, False)
    check(messages, validators)
    (scene,) = _by_topic(messages, "/scene")
    cable = _entity(scene, "cable")
    assert cable["lifetime"]["sec"] == 0 and cable["lifetime"]["nsec"] > 0
    (line,) = cable["lines"]
    points = _points(line)
    assert len(points) == 24
    assert points[0] == pytest.approx(CF1_AT)
    assert points[-1] == pytest.approx(CF2_AT)
    assert np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)) == pytest.approx(1.0, rel=1e-2)
    assert points[:, 2].min() < 0.5 - 0.3  # a 1 m cable over 0.6 m sags about 0.4 m
    tension = float(next(m["value"] for m in cable["metadata"] if m["key"] == "tension_n"))
    assert 0.0 < tension < 0.2


def test_taut_cable_is_a_straight_red_line(validators: Validators) -> None:
    poses = {"cf1": _pose(0.0, 0.0, 0.5), "cf2": _pose(0.0, 1.0 + 1e-4, 0.5)}
    messages = _encoder().tick(_report(poses=poses), None, None, False)
    check(messages, validators)
    cable = _entity(_by_topic(messages, "/scene")[0], "cable")
    (line,) = cable["lines"]
    assert _points(line).tolist() == [[0.0, 0.0, 0.5], [0.0, 1.0001, 0.5]]
    assert line["color"]["r"] == pytest.approx(1.0)
    assert cable["metadata"] == [{"key": "shape", "value": "taut"}]


@pytest.mark.parametrize("yaw_rad", [0.0, math.pi / 2, -2.5])
def test_pressed_cable_runs_round_the_rear_edges(yaw_rad: float, validators: Validators) -> None:
    poses = {"cf1": _pose(*CF1_AT), "cf2": _pose(*CF2_AT), "box": _pose(*BOX_AT, yaw_rad)}
    box = _box_state(yaw_rad=yaw_rad)
    messages = _encoder().tick(_report(poses=poses), box, CONTACT, True)
    check(messages, validators)
    (line,) = _entity(_by_topic(messages, "/scene")[0], "cable")["lines"]
    points = _points(line)
    assert len(points) == 4
    assert points[0] == pytest.approx(CF1_AT)
    assert points[3] == pytest.approx(CF2_AT)
    geometry = box_geometry(_mission("drag_semicircle"))
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    for point, on_box in zip(points[1:3], contact_points(geometry, 0.05), strict=True):
        assert point == pytest.approx(np.array(BOX_AT) + turn @ on_box)
    assert points[1][2] == pytest.approx(0.05)  # the contact height above the floor
    assert np.linalg.norm(points[2] - points[1]) == pytest.approx(0.155)


def test_box_cube_has_the_mission_size_and_mocap_pose(validators: Validators) -> None:
    poses = {"box": _pose(*BOX_AT, 0.4)}
    messages = _encoder().tick(_report(poses=poses), None, None, False)
    check(messages, validators)
    (cube,) = _entity(_by_topic(messages, "/scene")[0], "box")["cubes"]
    assert cube["size"] == {"x": 0.155, "y": 0.155, "z": 0.155}
    assert cube["pose"]["position"] == {"x": 0.0, "y": 1.0, "z": 0.0775}
    assert cube["pose"]["orientation"]["z"] == pytest.approx(math.sin(0.2))


def test_floor_zones_and_desired_paths(validators: Validators) -> None:
    mission = _mission("drag_then_roll")
    plan = build_plan(mission)
    messages = TelemetryEncoder(mission, plan).tick(_report(), None, None, False)
    check(messages, validators)
    (scene,) = _by_topic(messages, "/scene")
    floor = _entity(scene, "floor")
    assert floor["lifetime"] == {"sec": 0, "nsec": 0}
    base, rough = floor["cubes"]
    assert rough["size"]["x"] == pytest.approx(1.45) and rough["size"]["y"] == pytest.approx(2.0)
    assert rough["pose"]["position"]["x"] == pytest.approx(1.275)
    assert rough["color"] != base["color"]  # tinted by friction
    assert {"key": "rough", "value": "friction 1"} in floor["metadata"]
    drags = [step for step in plan if step.action == "drag"]
    assert drags and len(drags) < len(plan)
    lines = _entity(scene, "desired_path")["lines"]
    assert len(lines) == len(drags)
    for step, line in zip(drags, lines, strict=True):
        points = _points(line)
        assert len(points) == math.ceil(step.box_path.duration_s / 0.1 - 1e-9) + 1
        assert points[0] == pytest.approx(step.box_path.sample(0.0).position)
        assert points[-1] == pytest.approx(step.box_path.sample(step.box_path.duration_s).position)


def test_a_plan_without_drags_draws_no_desired_path() -> None:
    messages = _encoder("hover").tick(_report(), None, None, False)
    (scene,) = _by_topic(messages, "/scene")
    assert _entity(scene, "floor") is not None
    assert _entity(scene, "desired_path") is None


def test_transitions_become_a_phase_and_a_log_line(validators: Validators) -> None:
    encoder = _encoder()
    transitions = [
        Transition(3.5, 1, "drag", State.FREE, "approaching the box for drag"),
        Transition(6.25, 1, "drag", State.INITIAL_CONTACT, "closing in on the rear face"),
        Transition(9.0, 1, "drag", State.INITIAL_CONTACT, "aborting: mocap lost", warning=True),
    ]
    messages = [m for t in transitions for m in encoder.transition(t)]
    check(messages, validators)
    assert [time_ns for _, time_ns, _ in messages] == [3_500_000_000] * 2 + [6_250_000_000] * 2 + [
        9_000_000_000
    ] * 2
    logs = _by_topic(messages, "/log")
    assert [(log["level"], log["message"]) for log in logs] == [
        (2, "step 2 drag: start → free: approaching the box for drag"),
        (2, "step 2 drag: free → initial_contact: closing in on the rear face"),
        (3, "step 2 drag: initial_contact: aborting: mocap lost"),
    ]
    assert logs[1]["timestamp"] == {"sec": 6, "nsec": 250_000_000}
    phase = _by_topic(messages, "/station/phase")[1]
    assert phase == {
        "timestamp": {"sec": 6, "nsec": 250_000_000},
        "step": 1,
        "name": "2:drag",
        "action": "drag",
        "state": "initial_contact",
        "reason": "closing in on the rear face",
    }


def test_time_conversion() -> None:
    assert log_time_ns(1.5) == 1_500_000_000
    assert log_time_ns(0.1 + 0.2) == 300_000_000
    assert foxglove_time(12_000_000_007) == {"sec": 12, "nsec": 7}
