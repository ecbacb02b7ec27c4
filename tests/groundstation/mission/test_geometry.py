"""Impossible geometry and errors across sections; the first error in the file wins."""

from __future__ import annotations

import pytest

from tests.groundstation.mission.support import (
    DRAG,
    DRAG_ROLL,
    HOVER,
    ROLL,
    Check,
    assert_error,
    edit,
    line_of,
    loaded,
    step_line,
)

# --------------------------------------------------------------------------------------------
# impossible geometry and cross-section errors


def test_vehicles_farther_apart_than_the_cable(check: Check) -> None:
    text = edit(HOVER, "initial_position_m: [0.3, 0.0, 0.0]", "initial_position_m: [1.3, 0, 0]")
    result = check(text)
    assert_error(result, line_of(text, "  vehicles:"), "fleet.vehicles", "1.60 m apart", "1 m")


def test_vehicle_starting_outside_the_geofence(check: Check) -> None:
    text = edit(HOVER, "initial_position_m: [0.3, 0.0, 0.0]", "initial_position_m: [0.3, 0, -1]")
    result = check(text)
    assert_error(
        result,
        line_of(text, "[0.3, 0, -1]"),
        "fleet.vehicles[1].initial_position_m",
        "outside the geofence",
    )


@pytest.mark.parametrize("span", ["1.0", "1.2"])
def test_move_span_not_shorter_than_the_cable(check: Check, span: str) -> None:
    text = edit(HOVER, "span_m: 0.8", f"span_m: {span}")
    result = check(text)
    assert_error(result, line_of(text, f"span_m: {span}"), "plan[1].span_m", "1 m cable")


def test_contact_above_the_box(check: Check) -> None:
    text = edit(ROLL, "height_m: 0.12", "height_m: 0.2")
    result = check(text)
    assert_error(
        result, line_of(text, "height_m: 0.2"), "plan[1].contact.height_m", "above the box"
    )


def test_auto_contact_above_the_box(check: Check) -> None:
    text = edit(
        ROLL, "  - action: roll\n    faces: 1\n", "  - action: auto\n    target_m: [1, 0.5]\n"
    )
    text = edit(
        text,
        "    heading_rad: 0.0\n    duration_per_face_s: 4.0\n    contact:\n",
        "    duration_s: 4.0\n    roll_contact:\n",
    )
    text = edit(text, "height_m: 0.12", "height_m: 0.3")
    result = check(text)
    assert_error(
        result, line_of(text, "height_m: 0.3"), "plan[1].roll_contact.height_m", "above the box"
    )


def test_legs_longer_than_the_cable_allows(check: Check) -> None:
    text = edit(ROLL, "      height_m: 0.12\n", "      height_m: 0.12\n      leg_length_m: 0.5\n")
    result = check(text)
    longest = (1.0 - 0.155) / 2
    assert_error(
        result,
        line_of(text, "leg_length_m:"),
        "plan[1].contact.leg_length_m",
        "more cable than there is",
        f"{longest:.3f}",
    )


def test_drag_path_leaving_the_geofence(check: Check) -> None:
    text = edit(DRAG_ROLL, "end_m: [0.5, 0.0]", "end_m: [2.5, 0.0]")
    result = check(text)
    assert_error(result, step_line(text, 2), "plan[2]", "leaves the geofence")


def test_arc_leaving_the_geofence(check: Check) -> None:
    text = edit(DRAG, "max_m: [2.5, 2.5, 2.0]", "max_m: [0.5, 2.5, 2.0]")
    result = check(text)
    assert_error(result, step_line(text, 1), "plan[1]", "leaves the geofence")


def test_lowest_point_below_the_floor(check: Check) -> None:
    text = edit(HOVER, "[0.0, 0.0, 0.35]", "[0.0, 0.0, -0.1]")
    result = check(text)
    assert_error(result, line_of(text, "-0.1]"), "plan[1].lowest_point_m", "below the floor")


def test_take_off_above_the_geofence(check: Check) -> None:
    text = edit(HOVER, "height_m: 0.6", "height_m: 2.5")
    result = check(text)
    assert_error(result, line_of(text, "height_m: 2.5"), "plan[0].height_m", "geofence")


def test_plan_step_before_take_off(check: Check) -> None:
    text = edit(HOVER, "plan:\n", "plan:\n  - action: hold\n    duration_s: 1.0\n")
    result = check(text)
    assert_error(result, step_line(text, 0), "plan[0].action", "'hold' before any take-off")


def test_plan_step_after_landing(check: Check) -> None:
    text = HOVER + "  - action: hold\n    duration_s: 1.0\n"
    result = check(text)
    assert_error(result, step_line(text, 5), "plan[5].action", "'hold' before any take-off")


def test_take_off_while_flying(check: Check) -> None:
    text = edit(
        HOVER, "  - action: hold\n", "  - action: takeoff\n    height_m: 0.5\n  - action: hold\n"
    )
    result = check(text)
    assert_error(result, step_line(text, 3), "plan[3].action", "take-off while already flying")


def test_take_off_again_after_landing_is_fine(check: Check) -> None:
    text = HOVER + "  - action: takeoff\n    height_m: 0.5\n  - action: land\n"
    assert check(text).code == 0


def test_crazyflie_driver_without_uri(check: Check) -> None:
    text = edit(HOVER, "driver: sim", "driver: crazyflie")
    text = edit(edit(text, "      uri: sim://cf1\n", ""), "      uri: sim://cf2\n", "")
    result = check(text)
    assert_error(
        result, line_of(text, "- name: cf1"), "fleet.vehicles[0]", "cf1 needs a uri", "crazyflie"
    )


def test_crazyflie_driver_with_a_sim_uri(check: Check) -> None:
    text = edit(HOVER, "driver: sim", "driver: crazyflie")
    result = check(text)
    assert_error(
        result,
        line_of(text, "uri: sim://cf1"),
        "fleet.vehicles[0].uri",
        "'sim://cf1' is not a crazyflie uri",
        "radio://",
    )


@pytest.mark.parametrize(
    ("driver", "uri"),
    [("sim", "radio://0/80/2M"), ("mavlink", "sim://cf2"), ("crazyflie", "http://cf")],
)
def test_uri_scheme_must_match_the_driver(check: Check, driver: str, uri: str) -> None:
    text = edit(HOVER, "driver: sim", f"driver: {driver}")
    good = {"sim": "sim://cf1", "mavlink": "udp:127.0.0.1:14550", "crazyflie": "radio://0/80/2M"}
    text = edit(text, "uri: sim://cf1", f"uri: {good[driver]}")
    text = edit(text, "uri: sim://cf2", f"uri: {uri}")
    result = check(text)
    assert_error(
        result, line_of(text, f"uri: {uri}"), "fleet.vehicles[1].uri", f"not a {driver} uri"
    )


def test_crazyflie_driver_with_radio_uris_passes(check: Check) -> None:
    text = edit(HOVER, "driver: sim", "driver: crazyflie")
    text = edit(text, "uri: sim://cf1", "uri: radio://0/80/2M/E7E7E7E701")
    text = edit(text, "uri: sim://cf2", "uri: radio://0/80/2M/E7E7E7E702")
    assert check(text).code == 0


@pytest.mark.parametrize("kind", ["optitrack", "vicon", "qualisys", "vrpn"])
def test_real_mocap_without_host(check: Check, kind: str) -> None:
    text = edit(HOVER, "kind: sim", f"kind: {kind}")
    result = check(text)
    assert_error(result, line_of(text, "mocap:"), "mocap", f"mocap kind '{kind}' needs a host")


def test_real_mocap_with_host_passes() -> None:
    text = edit(HOVER, "kind: sim", "kind: vicon\n  host: 192.168.1.10")
    mocap = loaded(text).mission.mocap
    assert (mocap.kind, mocap.host) == ("vicon", "192.168.1.10")


def test_mocap_bodies_sharing_a_name(check: Check) -> None:
    text = edit(HOVER, "rate_hz: 120", "rate_hz: 120\n  bodies: {cf1: a, cf2: a, box: b}")
    result = check(text)
    assert_error(result, line_of(text, "bodies:"), "mocap.bodies", "share")


def test_mocap_bodies_missing_one(check: Check) -> None:
    text = edit(HOVER, "rate_hz: 120", "rate_hz: 120\n  bodies: {cf1: a, cf2: b}")
    result = check(text)
    assert_error(result, line_of(text, "bodies:"), "mocap.bodies", "missing: box")


@pytest.mark.parametrize(
    "fence",
    [
        "{min_m: [-2.0, 2.0, 0.0], max_m: [2.0, 2.0, 2.0]}",
        "{min_m: [-2.0, -2.0, 0.0], max_m: [2.0, 2.0, -1.0]}",
        "{min_m: [3.0, -2.0, 0.0], max_m: [2.0, 2.0, 2.0]}",
    ],
    ids=["equal-y", "inverted-z", "inverted-x"],
)
def test_geofence_min_not_below_max(check: Check, fence: str) -> None:
    text = edit(HOVER, "{min_m: [-2.0, -2.0, 0.0], max_m: [2.0, 2.0, 2.0]}", fence)
    result = check(text)
    assert_error(result, line_of(text, "geofence:"), "safety.geofence", "min_m must be below")


@pytest.mark.parametrize(
    ("low", "high"), [("[2.5, -1.0]", "[2.0, 1.0]"), ("[0.55, 1.0]", "[2.0, 1.0]")]
)
def test_zone_min_not_below_max(check: Check, low: str, high: str) -> None:
    text = edit(edit(DRAG_ROLL, "[0.55, -1.0]", low), "max_m: [2.0, 1.0]", f"max_m: {high}")
    result = check(text)
    assert_error(result, line_of(text, "- name: rough"), "surface.zones[0]", "zone min_m")


def test_min_altitude_above_the_ceiling(check: Check) -> None:
    text = edit(HOVER, "min_altitude_m: 0.15", "min_altitude_m: 2.5")
    result = check(text)
    assert_error(result, line_of(text, "safety:"), "safety", "min_altitude_m")


def test_waypoints_need_one_time_per_point(check: Check) -> None:
    path = (
        "      type: line\n      end_m: [0.5, 0.0]\n      duration_s: 5.5\n      timing: min_jerk\n"
    )
    waypoints = (
        "      type: waypoints\n      points_m: [[0, 0], [0.25, 0.1], [0.5, 0]]\n"
        "      times_s: [0, 2]\n"
    )
    text = edit(DRAG_ROLL, path, waypoints)
    result = check(text)
    assert_error(result, line_of(text, "    path:"), "plan[2].path", "one time per point")


def test_cable_too_heavy_to_lift(check: Check) -> None:
    # 1 kg of cable outweighs what the two quads can carry: unflyable, never a traceback.
    text = edit(DRAG_ROLL, "linear_density_kg_m: 0.01", "linear_density_kg_m: 1.0")
    result = check(text)
    assert_error(result, line_of(text, "linear_density_kg_m:"), "cable.linear_density_kg_m")


# --------------------------------------------------------------------------------------------
# the first error in the file is the one reported


def test_first_error_in_file_order_wins(check: Check) -> None:
    text = edit(HOVER, "rate_hz: 120", "rate_hz: -1")
    text = edit(text, "mass_kg: 0.08", "mass_kg: -1")
    result = check(text)
    assert_error(result, line_of(text, "rate_hz: -1"), "mocap.rate_hz", "must be at least 10")
