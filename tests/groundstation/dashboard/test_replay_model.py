"""Tests for groundstation.dashboard.replay: a flight log as dashboard frames, and `catenary
replay`'s refusals.

The slow tests fly the paper's semicircle drag once in the simulated lab (about 30 s of flight,
some 12 s at maximum speed) through the real command line, then compare what the replay model
shows at a time with the log's messages read back independently with
:meth:`FlightLog.messages`. The fast ones build the messages or small MCAP files by hand.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import Writer

from groundstation.cli import main
from groundstation.dashboard.plots import COLUMNS, SAMPLE_PERIOD_S, sample_of
from groundstation.dashboard.replay import (
    LINES_AFTER_S,
    LINES_BEFORE_S,
    ReplayError,
    ReplayModel,
    frame_of_messages,
)
from groundstation.logs.reader import FlightLog, LoggedMessage
from tests.flown import flown_log

ROOT = Path(__file__).resolve().parents[3]
MISSION = ROOT / "missions" / "drag_semicircle.yaml"
COLUMN = {name: index for index, name in enumerate(COLUMNS)}
TICK_S = 1.0 / 120.0

slow = pytest.mark.slow


# --- the flown log -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The semicircle drag, flown once headless at maximum speed with its log."""
    return flown_log("drag_semicircle", tmp_path_factory).path


@pytest.fixture(scope="module")
def log(flown: Path) -> Iterator[FlightLog]:
    with FlightLog(flown) as opened:
        yield opened


@pytest.fixture(scope="module")
def messages(log: FlightLog) -> list[LoggedMessage]:
    """Every message of the log, in time order, read independently of the replay."""
    return list(log.messages())


@pytest.fixture(scope="module")
def model(log: FlightLog) -> ReplayModel:
    """One model for the module; every test seeks before it looks."""
    return ReplayModel(log)


def _latest(messages: Sequence[LoggedMessage], topic: str, time_s: float) -> LoggedMessage | None:
    """The last message of ``topic`` at or before ``time_s``, by a full scan."""
    found = None
    for message in messages:
        if message.time_s > time_s:
            break
        if message.topic == topic:
            found = message
    return found


def _box_transform(message: LoggedMessage) -> dict[str, Any]:
    (box,) = [t for t in message.data["transforms"] if t["child_frame_id"] == "box"]
    return box


def _phase_times(messages: Sequence[LoggedMessage]) -> dict[str, float]:
    """When each state of the drag step began (its /station/phase messages)."""
    return {
        m.data["state"]: m.time_s
        for m in messages
        if m.topic == "/station/phase" and m.data["action"] == "drag"
    }


@slow
def test_the_model_spans_the_log(model: ReplayModel, messages: list[LoggedMessage]) -> None:
    assert model.start_s == messages[0].time_s == 0.0
    assert model.end_s == max(m.time_s for m in messages)
    assert model.end_s > 25.0  # take-off, a 15.7 s drag and the landing
    assert model.overview.mission == "drag_semicircle"
    assert model.overview.steps == ("1:takeoff", "2:drag", "3:land")
    assert len(model.overview.paths) == 1


@slow
def test_a_new_model_starts_at_the_first_message(log: FlightLog) -> None:
    fresh = ReplayModel(log)
    assert fresh.time_s == log.start_s
    frame = fresh.frame()
    assert frame.time_s == log.start_s
    assert (frame.step, frame.action) == (0, "takeoff")
    assert set(frame.quads) == {"cf1", "cf2"}
    assert all(quad.position[2] < 0.05 for quad in frame.quads.values()), "on the ground"


@slow
def test_marks_are_the_phase_changes_labelled_at_each_steps_first(
    model: ReplayModel, messages: list[LoggedMessage]
) -> None:
    phases = [m for m in messages if m.topic == "/station/phase"]
    assert [mark.time_s for mark in model.marks] == [m.time_s for m in phases]
    first_of_step: dict[int, float] = {}
    for message in phases:
        first_of_step.setdefault(int(message.data["step"]), message.time_s)
    labelled = [(mark.time_s, mark.label) for mark in model.marks if mark.label is not None]
    assert labelled == [(first_of_step[s], str(s + 1)) for s in sorted(first_of_step)]
    assert [label for _, label in labelled] == ["1", "2", "3"]
    assert len(model.marks) > len(labelled), "the later changes of a step are unlabelled"


@slow
@pytest.mark.parametrize("fraction", [0.07, 0.27, 0.5, 0.71, 0.93])
def test_seek_shows_the_latest_messages_at_that_time(
    model: ReplayModel, messages: list[LoggedMessage], fraction: float
) -> None:
    t = model.start_s + fraction * (model.end_s - model.start_s)
    frame = model.seek(t)
    assert frame.time_s == pytest.approx(t, abs=1e-9)
    assert model.time_s == frame.time_s
    for name in ("cf1", "cf2"):
        state = _latest(messages, f"/{name}/state", t)
        assert state is not None and t - state.time_s < 0.02
        quad = frame.quads[name]
        np.testing.assert_array_equal(quad.position, state.data["position"])
        np.testing.assert_array_equal(quad.quaternion_xyzw, state.data["orientation"])
    tf = _latest(messages, "/tf", t)
    assert tf is not None
    box = _box_transform(tf)
    np.testing.assert_array_equal(frame.box_position, [box["translation"][k] for k in "xyz"])
    phase = _latest(messages, "/station/phase", t)
    assert phase is not None
    assert (frame.step, frame.action, frame.state) == (
        phase.data["step"],
        phase.data["action"],
        phase.data["state"],
    )


@slow
def test_while_dragging_the_reference_and_the_pressed_cable_show(
    model: ReplayModel, messages: list[LoggedMessage]
) -> None:
    phases = _phase_times(messages)
    t = (phases["action"] + phases["done"]) / 2.0
    frame = model.seek(t)
    assert frame.state == "action"
    desired = _latest(messages, "/box/desired", t)
    assert desired is not None and frame.desired is not None
    np.testing.assert_array_equal(frame.desired[0], desired.data["position"])
    assert frame.desired[1] == desired.data["yaw"]
    box_state = _latest(messages, "/box/state", t)
    assert box_state is not None
    assert frame.box_yaw_rad == box_state.data["yaw"]
    # The cable as the /scene message drew it: legs over the box's two rear edges.
    scene = _latest(messages, "/scene", t)
    assert scene is not None
    (cable,) = [e for e in scene.data["entities"] if e["id"] == "cable"]
    meta = {pair["key"]: pair["value"] for pair in cable["metadata"]}
    points = [[p[k] for k in "xyz"] for p in cable["lines"][0]["points"]]
    assert frame.cable is not None
    assert frame.cable.kind == meta["shape"] == "contact"
    np.testing.assert_array_equal(frame.cable.points, points)
    np.testing.assert_array_equal(frame.cable.contacts, points[1:3])
    assert frame.cable.tension_n == float(meta["tension_n"])
    width = float(np.linalg.norm(np.subtract(points[2], points[1])))
    assert width == pytest.approx(0.155, abs=1e-6), "the contacts are a box width apart"


@slow
def test_no_reference_outside_the_drag(model: ReplayModel, messages: list[LoggedMessage]) -> None:
    phases = _phase_times(messages)
    for t in (phases["free"] + 1.0, phases["done"] + 1.0):  # approaching, then landing
        frame = model.seek(t)
        assert frame.desired is None, t
        assert math.isnan(sample_of(frame)[COLUMN["yaw_error"]])


@slow
def test_seeking_back_to_the_start_brings_the_quads_down(
    model: ReplayModel, messages: list[LoggedMessage]
) -> None:
    middle = (model.start_s + model.end_s) / 2.0
    high = model.seek(middle)
    low = model.seek(model.start_s)
    for name in ("cf1", "cf2"):
        in_flight = _latest(messages, f"/{name}/state", middle)
        first = _latest(messages, f"/{name}/state", model.start_s)
        assert in_flight is not None and first is not None
        assert high.quads[name].position[2] == in_flight.data["position"][2]
        assert low.quads[name].position[2] == first.data["position"][2]
        assert low.quads[name].position[2] < 0.05, "standing on the floor"
        assert high.quads[name].position[2] > low.quads[name].position[2] + 0.1, "flying"


@slow
def test_seek_is_clamped_to_the_log(model: ReplayModel) -> None:
    assert model.seek(model.end_s + 100.0).time_s == model.end_s
    assert model.seek(model.start_s - 5.0).time_s == model.start_s


@slow
def test_advance_plays_forward_by_dt(model: ReplayModel, messages: list[LoggedMessage]) -> None:
    model.seek(12.0)
    before = model.frame()
    frame = model.advance(0.25)
    assert model.time_s == pytest.approx(12.25, abs=1e-9)
    assert frame.time_s == model.time_s
    for name in ("cf1", "cf2"):
        state = _latest(messages, f"/{name}/state", model.time_s)
        assert state is not None
        np.testing.assert_array_equal(frame.quads[name].position, state.data["position"])
        moved = np.linalg.norm(frame.quads[name].position - before.quads[name].position)
        assert moved > 1e-3, "dragging: the quads moved in a quarter second"


@slow
def test_playing_in_small_steps_shows_what_a_seek_shows(model: ReplayModel) -> None:
    model.seek(14.0)
    for _ in range(60):
        played = model.advance(1.0 / 60.0)
    sought = model.seek(model.time_s)
    # Each step ends on a whole nanosecond at or before its time: a few ns short after 60.
    assert played.time_s == sought.time_s == pytest.approx(15.0, abs=1e-6)
    for name in ("cf1", "cf2"):
        np.testing.assert_array_equal(played.quads[name].position, sought.quads[name].position)
    np.testing.assert_array_equal(played.box_position, sought.box_position)
    assert played.cable is not None and sought.cable is not None
    np.testing.assert_array_equal(played.cable.points, sought.cable.points)
    assert played.desired is not None and sought.desired is not None
    np.testing.assert_array_equal(played.desired[0], sought.desired[0])


@slow
def test_advance_stops_at_the_end(model: ReplayModel) -> None:
    model.seek(model.end_s - 0.1)
    model.advance(1.0)
    assert model.time_s == model.end_s
    model.advance(1.0)
    assert model.time_s == model.end_s


@slow
@pytest.mark.parametrize("t", [0.0, 10.0, 20.0, 30.0])
def test_lines_near_a_time(model: ReplayModel, messages: list[LoggedMessage], t: float) -> None:
    expected = [
        (m.time_s, m.data["message"])
        for m in messages
        if m.topic == "/log" and t - LINES_BEFORE_S <= m.time_s <= t + LINES_AFTER_S
    ][-12:]
    lines = model.lines_near(t)
    assert [(line.time_s, line.text) for line in lines] == expected
    assert expected, "each of these times has a state change within reach"
    assert not any(line.warning for line in lines), "a clean flight warns of nothing"


@slow
def test_the_plot_history_covers_the_flight(
    model: ReplayModel, messages: list[LoggedMessage]
) -> None:
    rows = model.history.window(model.end_s, span_s=math.inf)
    times = rows[COLUMN["t"]]
    duration = model.end_s - model.start_s
    assert len(times) > 0.8 * duration / SAMPLE_PERIOD_S
    assert times[0] >= model.start_s and times[-1] <= model.end_s
    assert np.all(np.diff(times) >= SAMPLE_PERIOD_S - 1e-9)
    tf = {m.time_s: m for m in messages if m.topic == "/tf"}
    cf1 = [(m.time_s, m.data["position"][2]) for m in messages if m.topic == "/cf1/state"]
    for k in range(1, len(times), 50):
        t = times[k]
        box = _box_transform(tf[t])  # each row is taken at a /tf message
        assert rows[COLUMN["box_x"], k] == box["translation"]["x"]
        assert rows[COLUMN["box_y"], k] == box["translation"]["y"]
        # cf1's height as logged at that tick or the one before (a row is taken at the tick's
        # /tf, the first of its messages, before its /cf1/state).
        recent = {z for time_s, z in cf1 if t - TICK_S - 1e-6 <= time_s <= t}
        assert rows[COLUMN["cf1_z"], k] in recent
    phases = _phase_times(messages)
    dragging = (times > phases["action"] + 0.5) & (times < phases["done"] - 0.5)
    assert np.all(np.isfinite(rows[COLUMN["position_error"], dragging]))
    assert np.max(rows[COLUMN["position_error"], dragging]) < 0.2
    assert np.all(np.isnan(rows[COLUMN["position_error"], times < phases["action"]]))


# --- frames of hand-made messages --------------------------------------------------------------


def _state(x: float) -> dict[str, Any]:
    return {
        "position": [x, 0.0, 0.5],
        "velocity": [0.0, 0.0, 0.0],
        "orientation": [0.0, 0.0, 0.0, 1.0],
        "cable_tension": 0.2,
    }


def _status(battery_v: float) -> dict[str, Any]:
    return {"armed": True, "flying": True, "link": "connected", "battery_v": battery_v,
            "link_quality": 0.9}  # fmt: skip


def _at(topic: str, time_s: float, data: dict[str, Any]) -> tuple[str, LoggedMessage]:
    return topic, LoggedMessage(topic, time_s, data)


NOW_S = 10.0


def test_a_quad_state_older_than_a_tenth_of_a_second_is_not_shown() -> None:
    latest = dict(
        [
            _at("/cf1/state", NOW_S - 0.5, _state(-0.3)),
            _at("/cf2/state", NOW_S - 0.05, _state(0.3)),
        ]
    )
    frame = frame_of_messages(latest, NOW_S)
    assert set(frame.quads) == {"cf2"}
    np.testing.assert_array_equal(frame.quads["cf2"].position, [0.3, 0.0, 0.5])
    assert frame.quads["cf2"].cable_tension_n == 0.2
    assert frame.time_s == NOW_S


def test_a_status_is_shown_for_half_a_second() -> None:
    latest = dict(
        [
            _at("/cf1/state", NOW_S, _state(-0.3)),
            _at("/cf2/state", NOW_S, _state(0.3)),
            _at("/cf1/status", NOW_S - 0.4, _status(3.8)),
            _at("/cf2/status", NOW_S - 0.6, _status(3.7)),
        ]
    )
    frame = frame_of_messages(latest, NOW_S)
    cf1, cf2 = frame.quads["cf1"], frame.quads["cf2"]
    assert (cf1.armed, cf1.battery_v, cf1.link_quality) == (True, 3.8, 0.9)
    assert not cf2.armed and math.isnan(cf2.battery_v), "stale: unknown"


def _box_tf(x: float) -> dict[str, Any]:
    return {
        "transforms": [
            {
                "child_frame_id": "box",
                "translation": {"x": x, "y": 1.0, "z": 0.0775},
                "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            }
        ]
    }


def _cable_scene(points: list[list[float]], shape: str, tension: str | None) -> dict[str, Any]:
    meta = [{"key": "shape", "value": shape}]
    if tension is not None:
        meta.append({"key": "tension_n", "value": tension})
    line = {"points": [dict(zip("xyz", p, strict=True)) for p in points]}
    return {
        "entities": [{"id": "box", "lines": []}, {"id": "cable", "lines": [line], "metadata": meta}]
    }


CONTACT_POINTS = [[-0.6, 0.7, 0.5], [-0.08, 0.92, 0.05], [-0.08, 1.08, 0.05], [-0.6, 1.3, 0.5]]


def test_the_box_reference_and_cable_each_go_stale_at_their_rate() -> None:
    fresh = dict(
        [
            _at("/tf", NOW_S - 0.05, _box_tf(0.25)),
            _at("/box/desired", NOW_S - 0.05, {"position": [0.3, 1.0, 0.0775], "yaw": 0.1}),
            _at("/box/state", NOW_S - 0.05, {"yaw": 0.05, "tilt": 0.01}),
            _at("/scene", NOW_S - 0.25, _cable_scene(CONTACT_POINTS, "contact", "0.181")),
            _at("/station/tick", NOW_S - 0.05, {"compute_ms": 0.7}),
        ]
    )
    frame = frame_of_messages(fresh, NOW_S)
    np.testing.assert_array_equal(frame.box_position, [0.25, 1.0, 0.0775])
    assert frame.desired is not None
    np.testing.assert_array_equal(frame.desired[0], [0.3, 1.0, 0.0775])
    assert (frame.box_yaw_rad, frame.box_tilt_rad, frame.compute_ms) == (0.05, 0.01, 0.7)
    assert frame.cable is not None and frame.cable.kind == "contact"
    np.testing.assert_array_equal(frame.cable.contacts, CONTACT_POINTS[1:3])
    assert frame.cable.tension_n == 0.181

    later = frame_of_messages(fresh, NOW_S + 0.1)  # /tf etc. 0.15 s old, /scene 0.35 s
    assert later.box_position is None and later.desired is None
    assert math.isnan(later.box_yaw_rad) and math.isnan(later.compute_ms)
    assert later.cable is None


def test_a_taut_cable_without_a_logged_tension_pulls_infinitely() -> None:
    scene = _cable_scene([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5]], "taut", None)
    frame = frame_of_messages(dict([_at("/scene", NOW_S, scene)]), NOW_S)
    assert frame.cable is not None
    assert (frame.cable.kind, frame.cable.tension_n) == ("taut", math.inf)
    assert frame.cable.contacts.shape == (0, 3)


def test_the_phase_is_shown_however_old() -> None:
    phase = {"step": 2, "action": "land", "state": "landing"}
    frame = frame_of_messages(dict([_at("/station/phase", 1.0, phase)]), 100.0)
    assert (frame.step, frame.action, frame.state) == (2, "land", "landing")


# --- files that cannot be replayed -------------------------------------------------------------


def _write_mcap(path: Path, *, mission: bytes | None, messages: int) -> Path:
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="test_replay_model")
        schema = writer.register_schema(
            "catenary.VehicleState", "jsonschema", json.dumps({"type": "object"}).encode()
        )
        channel = writer.register_channel("/cf1/state", "json", schema)
        for k in range(messages):
            ns = k * 10_000_000
            data = json.dumps({"timestamp": {"sec": 0, "nsec": ns}, **_state(0.01 * k)})
            writer.add_message(channel, ns, data.encode(), ns)
        if mission is not None:
            writer.add_attachment(0, 0, "mission.yaml", "application/yaml", mission)
        writer.finish()
    return path


def test_a_log_without_a_mission_is_not_replayable(tmp_path: Path) -> None:
    path = _write_mcap(tmp_path / "other.mcap", mission=None, messages=20)
    with FlightLog(path) as log, pytest.raises(ReplayError) as caught:
        ReplayModel(log)
    message = str(caught.value)
    assert message.startswith(f"{path}:")
    assert "mission.yaml" in message and "\n" not in message


def test_a_log_whose_mission_does_not_load_is_not_replayable(tmp_path: Path) -> None:
    path = _write_mcap(tmp_path / "bad.mcap", mission=b"version: 1\nname: [unclosed\n", messages=20)
    with FlightLog(path) as log, pytest.raises(ReplayError, match="does not load"):
        ReplayModel(log)


def test_a_log_without_messages_is_not_replayable(tmp_path: Path) -> None:
    path = _write_mcap(tmp_path / "empty.mcap", mission=MISSION.read_bytes(), messages=0)
    with FlightLog(path) as log, pytest.raises(ReplayError, match="no messages"):
        ReplayModel(log)


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    return lines[0]


def test_replay_of_a_missing_file_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nowhere.mcap"
    assert main(["replay", str(missing)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert str(missing) in line


def test_replay_of_a_file_that_is_not_mcap_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("not a flight log\n" * 20, encoding="utf-8")
    assert main(["replay", str(text)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert str(text) in line and "MCAP" in line


def test_replay_of_a_log_without_a_mission_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write_mcap(tmp_path / "other.mcap", mission=None, messages=20)
    assert main(["replay", str(path)]) == 2
    assert "mission.yaml" in _one_error_line(capsys.readouterr().err)
