"""Tests for groundstation.dashboard.model: the overview of a mission and frames of tick reports.

Tick reports are built by hand (as in tests/groundstation/logs/test_messages.py); the cable they
give is checked against the catenary solver and against contact points worked out from the
box's size, so no output of the code under test is copied into an expectation.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest

from groundstation.box import ContactGeometry
from groundstation.cable_shape import CABLE_SAMPLES
from groundstation.catenary import solve_catenary
from groundstation.dashboard.model import frame_of_report, overview_of
from groundstation.mission import load_mission, parse_mission
from groundstation.mission.plan import build_plan
from groundstation.mission.schema import Mission
from groundstation.reports import TickReport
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
RATE_HZ = 120.0


@functools.cache
def _mission(name: str) -> Mission:
    return load_mission(MISSIONS / f"{name}.yaml").mission


# --- overview ---------------------------------------------------------------------------------


def test_overview_of_the_semicircle_drag() -> None:
    mission = _mission("drag_semicircle")
    plan = build_plan(mission)
    overview = overview_of(mission, plan)

    assert overview.mission == "drag_semicircle"
    assert overview.steps == ("1:takeoff", "2:drag", "3:land")
    assert overview.fence_min_m == (-2.5, -2.5, 0.0)
    assert overview.fence_max_m == (2.5, 2.5, 2.0)
    assert overview.floor_friction == 0.2
    assert overview.zones == ()
    assert overview.cable_length_m == 1.0
    assert overview.cable_density_kg_m == 0.01
    np.testing.assert_array_equal(overview.start_positions["cf1"], [-0.8, 0.7, 0.0])
    np.testing.assert_array_equal(overview.start_positions["cf2"], [-0.8, 1.3, 0.0])

    (path,) = overview.paths
    drag = plan[1]
    assert drag.action == "drag" and drag.box_path is not None
    duration = drag.box_path.duration_s
    np.testing.assert_allclose(path[0], drag.box_path.sample(0.0).position, atol=1e-12)
    np.testing.assert_allclose(path[-1], drag.box_path.sample(duration).position, atol=1e-12)
    # The paper's semicircle x = sin t, y = cos t at the box's centre height: from (0, 1) to
    # (0, -1) through (1, 0), every point on the unit circle.
    centre_z = 0.155 / 2.0
    np.testing.assert_allclose(path[0], [0.0, 1.0, centre_z], atol=1e-9)
    np.testing.assert_allclose(path[-1], [0.0, -1.0, centre_z], atol=1e-9)
    np.testing.assert_allclose(np.hypot(path[:, 0], path[:, 1]), 1.0, atol=1e-9)
    np.testing.assert_allclose(path[:, 2], centre_z, atol=1e-12)
    assert np.max(path[:, 0]) == pytest.approx(1.0, abs=1e-3)
    assert np.all(np.isfinite(path))
    # Sampled every 0.1 s of the 15.708 s path, plus its end.
    assert len(path) == math.ceil(duration / 0.1) + 1


def test_overview_box_size_is_length_width_height_along_the_box_axes() -> None:
    # The mission file gives width, length, height; the scene wants the box's x (length) first.
    text = (MISSIONS / "drag_semicircle.yaml").read_text(encoding="utf-8")
    text = text.replace("size_m: [0.155, 0.155, 0.155]", "size_m: [0.2, 0.3, 0.155]")
    assert "[0.2, 0.3, 0.155]" in text
    mission = parse_mission(text, "wide.yaml").mission
    overview = overview_of(mission, build_plan(mission))
    assert overview.box_size_m == (0.3, 0.2, 0.155)


def test_overview_draws_only_drag_paths_and_names_the_friction_zones() -> None:
    mission = _mission("drag_then_roll")
    plan = build_plan(mission)
    overview = overview_of(mission, plan)
    assert overview.steps == ("1:takeoff", "2:move", "3:drag", "4:roll", "5:land")
    (path,) = overview.paths  # the roll step has no path
    drag = next(step for step in plan if step.action == "drag")
    assert drag.box_path is not None
    np.testing.assert_allclose(path[-1][:2], [0.5, 0.0], atol=1e-9)  # the line's end_m
    (zone,) = overview.zones
    assert (zone.name, zone.min_m, zone.max_m, zone.friction) == (
        "rough",
        (0.55, -1.0),
        (2.0, 1.0),
        1.0,
    )


def test_overview_of_a_flight_without_drag_has_no_paths() -> None:
    mission = _mission("hover")
    overview = overview_of(mission, build_plan(mission))
    assert overview.paths == ()
    assert overview.steps == ("1:takeoff", "2:move", "3:move", "4:hold", "5:land")
    np.testing.assert_array_equal(overview.start_positions["cf2"], [0.3, 0.0, 0.0])


# --- frames of tick reports -------------------------------------------------------------------


def _pose(x: float, y: float, z: float, yaw_rad: float = 0.0) -> Pose:
    return Pose(
        vector((x, y, z)), vector((0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2)), 4)
    )


def _status(battery_v: float = 3.9, link: LinkState = LinkState.CONNECTED) -> VehicleStatus:
    return VehicleStatus(True, True, battery_v, 0.8, 0.6, link, False)


BOX_AT = (0.0, 1.0, 0.0775)
CF1_AT = (-0.6, 0.7, 0.5)
CF2_AT = (-0.6, 1.3, 0.5)
CONTACT = ContactGeometry(math.pi / 12, math.pi / 4, 0.05, 0.42)


def _box_state(position: tuple[float, float, float] = BOX_AT, yaw_rad: float = 0.0) -> BoxState:
    return BoxState(vector(position), vector((0.1, 0.0, 0.0)), yaw_rad, 0.0, 0.02, 0.0)


def _report(
    poses: dict[str, Pose] | None = None,
    *,
    box: BoxState | None = None,
    contact: ContactGeometry | None = None,
    in_contact: bool = False,
    tensions: dict[str, float] | None = None,
    statuses: dict[str, VehicleStatus] | None = None,
    setpoints: dict[str, Setpoint] | None = None,
    desired: tuple[np.ndarray, float] | None = None,
    index: int = 600,
) -> TickReport:
    if poses is None:
        poses = {"cf1": _pose(*CF1_AT), "cf2": _pose(*CF2_AT), "box": _pose(*BOX_AT)}
    time_s = index / RATE_HZ
    return TickReport(
        frame=MocapFrame(index, time_s, poses, time_s + 0.004),
        step=1,
        action="drag",
        state="action" if in_contact else "free",
        setpoints={} if setpoints is None else setpoints,
        statuses={"cf1": _status(), "cf2": _status()} if statuses is None else statuses,
        compute_ms=0.3,
        desired_box=desired,
        box=box,
        contact=contact,
        in_contact=in_contact,
        cable_tension_n={"cf1": math.nan, "cf2": math.nan} if tensions is None else tensions,
        held=False,
        box_tip_rad=0.02 if box is not None else math.nan,
        faces_rolled=1,
        flight_start_s=time_s - 2.5,
    )


def test_a_frame_shows_the_tick_as_reported() -> None:
    setpoints = {"cf1": Setpoint(vector((-0.5, 0.7, 0.55)))}
    desired = (np.array([0.01, 1.0, 0.0775]), 0.05)
    statuses = {"cf1": _status(3.7), "cf2": _status(4.1, LinkState.LOST)}
    report = _report(
        box=_box_state(yaw_rad=0.2),
        setpoints=setpoints,
        desired=desired,
        statuses=statuses,
        tensions={"cf1": 0.12, "cf2": math.nan},
    )
    frame = frame_of_report(report, _mission("drag_semicircle"))

    assert frame.time_s == 600 / RATE_HZ
    assert (frame.step, frame.action, frame.state, frame.held) == (1, "drag", "free", False)
    assert frame.compute_ms == 0.3
    assert frame.desired is desired
    np.testing.assert_array_equal(frame.box_position, BOX_AT)
    np.testing.assert_array_equal(frame.box_quaternion_xyzw, [0.0, 0.0, 0.0, 1.0])
    assert frame.box_yaw_rad == 0.2 and frame.box_tilt_rad == 0.02  # the station's tip
    assert frame.faces_rolled == 1
    assert frame.flight_time_s == pytest.approx(2.5)  # the flight's clock, from its start
    cf1, cf2 = frame.quads["cf1"], frame.quads["cf2"]
    np.testing.assert_array_equal(cf1.position, CF1_AT)
    np.testing.assert_array_equal(cf2.position, CF2_AT)
    assert cf1.target is not None
    np.testing.assert_array_equal(cf1.target, [-0.5, 0.7, 0.55])
    assert cf2.target is None
    assert (cf1.armed, cf1.flying, cf1.battery_v, cf1.link_quality) == (True, True, 3.7, 0.8)
    assert (cf1.link, cf2.link) == ("connected", "lost")
    assert cf1.cable_tension_n == 0.12
    assert math.isnan(cf2.cable_tension_n)


def test_a_quad_without_status_shows_its_link_closed() -> None:
    frame = frame_of_report(_report(statuses={"cf1": _status()}), _mission("drag_semicircle"))
    cf2 = frame.quads["cf2"]
    assert cf2.link == "closed"
    assert not cf2.armed and not cf2.flying
    assert math.isnan(cf2.battery_v) and math.isnan(cf2.link_quality)


def test_not_in_contact_the_cable_hangs_free() -> None:
    mission = _mission("drag_semicircle")
    frame = frame_of_report(_report(box=_box_state()), mission)
    cable = frame.cable
    assert cable is not None
    assert cable.kind == "catenary"
    np.testing.assert_array_equal(cable.points[0], CF1_AT)
    np.testing.assert_array_equal(cable.points[-1], CF2_AT)
    solution = solve_catenary(CF1_AT, CF2_AT, 1.0, 0.01)
    # The cable's lowest sample is the one nearest the vertex: within half a sample's arc.
    low = cable.points[np.argmin(cable.points[:, 2])]
    half_spacing_m = 1.0 / (CABLE_SAMPLES - 1) / 2.0
    assert float(np.linalg.norm(low - solution.lowest_point)) <= half_spacing_m + 1e-9
    end_force = max(np.linalg.norm(solution.force_on_1), np.linalg.norm(solution.force_on_2))
    assert cable.tension_n == pytest.approx(float(end_force), rel=1e-12)


def test_a_contact_geometry_alone_is_not_contact() -> None:
    # The step has a contact, but the cable is not on the box yet (free state).
    mission = _mission("drag_semicircle")
    report = _report(box=_box_state(), contact=CONTACT, in_contact=False)
    cable = frame_of_report(report, mission).cable
    assert cable is not None and cable.kind == "catenary"


@pytest.mark.parametrize(
    ("tensions", "expected"),
    [
        ({"cf1": 0.3, "cf2": math.nan}, 0.3),
        ({"cf1": 0.3, "cf2": 0.5}, 0.5),
        ({"cf1": math.nan, "cf2": math.nan}, math.nan),
    ],
)
def test_in_contact_the_cable_is_pressed_on_the_box(
    tensions: dict[str, float], expected: float
) -> None:
    mission = _mission("drag_semicircle")
    report = _report(box=_box_state(), contact=CONTACT, in_contact=True, tensions=tensions)
    cable = frame_of_report(report, mission).cable
    assert cable is not None
    assert cable.kind == "contact"
    # The 0.155 m cube at (0, 1), unturned: the rear edges at x = -0.0775, y = 1 -/+ 0.0775,
    # the contact 0.05 m above the floor.
    half = 0.155 / 2.0
    contacts = np.array([[-half, 1.0 - half, 0.05], [-half, 1.0 + half, 0.05]])
    np.testing.assert_allclose(cable.contacts, contacts, atol=1e-12)
    np.testing.assert_allclose(cable.points, [CF1_AT, *contacts, CF2_AT], atol=1e-12)
    if math.isnan(expected):
        assert math.isnan(cable.tension_n)
    else:
        assert cable.tension_n == expected


def test_a_pressed_cable_turns_with_the_estimated_box_yaw() -> None:
    mission = _mission("drag_semicircle")
    # The estimated box (its yaw continuous) a quarter turn round; mocap's pose unturned.
    box = _box_state(position=(0.0, 1.0, 0.0775), yaw_rad=math.pi / 2)
    report = _report(box=box, contact=CONTACT, in_contact=True)
    cable = frame_of_report(report, mission).cable
    assert cable is not None
    half = 0.155 / 2.0
    # Heading +y: the rear face at y = 1 - half; the box's -y edge (cf1) at world +x.
    expected = np.array([[half, 1.0 - half, 0.05], [-half, 1.0 - half, 0.05]])
    np.testing.assert_allclose(cable.contacts, expected, atol=1e-12)


def test_a_pressed_cable_falls_back_on_the_mocap_box_pose() -> None:
    mission = _mission("drag_semicircle")
    poses = {"cf1": _pose(*CF1_AT), "cf2": _pose(*CF2_AT), "box": _pose(0.5, 0.0, 0.0775, math.pi)}
    report = _report(poses, box=None, contact=CONTACT, in_contact=True)
    frame = frame_of_report(report, mission)
    assert math.isnan(frame.box_yaw_rad)
    cable = frame.cable
    assert cable is not None and cable.kind == "contact"
    half = 0.155 / 2.0
    # Heading -x: the rear face at x = 0.5 + half; the box's -y edge (cf1) at world +y.
    expected = np.array([[0.5 + half, half, 0.05], [0.5 + half, -half, 0.05]])
    np.testing.assert_allclose(cable.contacts, expected, atol=1e-12)


def test_a_missing_quad_leaves_it_out_and_draws_no_cable() -> None:
    mission = _mission("drag_semicircle")
    poses = {"cf1": _pose(*CF1_AT), "box": _pose(*BOX_AT)}
    for in_contact in (False, True):
        report = _report(poses, box=_box_state(), contact=CONTACT, in_contact=in_contact)
        frame = frame_of_report(report, mission)
        assert set(frame.quads) == {"cf1"}
        assert frame.cable is None


def test_an_unseen_box_has_no_pose_but_keeps_its_estimate() -> None:
    mission = _mission("drag_semicircle")
    poses = {"cf1": _pose(*CF1_AT), "cf2": _pose(*CF2_AT)}
    frame = frame_of_report(_report(poses, box=_box_state(yaw_rad=0.4)), mission)
    assert frame.box_position is None and frame.box_quaternion_xyzw is None
    assert frame.box_yaw_rad == 0.4
    assert frame.cable is not None and frame.cable.kind == "catenary"
