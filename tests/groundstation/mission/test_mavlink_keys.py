"""The mavlink driver's mission keys: connection strings, ids, baud, ``fleet.mavlink``.

Each bad file is a shipped mission edited; the expected line is found in the edited text.
"""

from __future__ import annotations

import pytest

from groundstation.mission.links import parse_mavlink_address
from tests.groundstation.mission.support import Check, assert_error, edit, line_of, mission_text

HOVER = mission_text("hover")
MAVLINK = edit(
    edit(
        edit(HOVER, "driver: sim", "driver: mavlink"),
        "uri: sim://cf1",
        "uri: udpout:127.0.0.1:14540",
    ),
    "uri: sim://cf2",
    "uri: udpout:127.0.0.1:14541",
)


def test_a_mavlink_fleet_is_valid(check: Check) -> None:
    result = check(MAVLINK)
    assert result.code == 0, result.err


@pytest.mark.parametrize(
    ("uri", "fragment"),
    [
        ("udpout:127.0.0.1", "needs HOST:PORT"),
        ("udpout:127.0.0.1:99999", "the port must be a number 1-65535"),
        ("udpout:127.0.0.1:port", "the port must be a number"),
        ("serial:", "needs a device"),
    ],
)
def test_a_bad_connection_string_is_located(check: Check, uri: str, fragment: str) -> None:
    text = edit(MAVLINK, "uri: udpout:127.0.0.1:14540", f"uri: '{uri}'")
    assert_error(check(text), line_of(text, uri), "fleet.vehicles[0].uri", fragment)


def test_a_serial_link_needs_a_baud_and_a_real_rate(check: Check) -> None:
    text = edit(MAVLINK, "uri: udpout:127.0.0.1:14541", "uri: /dev/ttyACM0")
    assert_error(check(text), line_of(text, "- name: cf2"), "fleet.vehicles[1]", "needs a baud")
    text = edit(text, "uri: /dev/ttyACM0", "uri: /dev/ttyACM0\n      baud: 57601")
    assert_error(check(text), line_of(text, "baud:"), "fleet.vehicles[1].baud", "57600")
    text = edit(text, "baud: 57601", "baud: 57600")
    assert check(text).code == 0


def test_a_baud_on_a_network_link_is_refused(check: Check) -> None:
    text = edit(
        MAVLINK, "uri: udpout:127.0.0.1:14541", "uri: udpout:127.0.0.1:14541\n      baud: 57600"
    )
    assert_error(check(text), line_of(text, "baud:"), "fleet.vehicles[1].baud", "serial link")


def test_two_vehicles_on_one_link_need_two_system_ids(check: Check) -> None:
    text = edit(MAVLINK, "uri: udpout:127.0.0.1:14541", "uri: udpout:127.0.0.1:14540")
    text = edit(
        text,
        "profile: crazybolt\n      initial_position_m: [0.3",
        "profile: crazybolt\n      system_id: 1\n      initial_position_m: [0.3",
    )
    assert_error(
        check(text), line_of(text, "system_id: 1"), "fleet.vehicles[1].system_id", "system 1"
    )


@pytest.mark.parametrize(
    ("value", "fragment"),
    [
        ("0", "must be at least 1"),
        ("256", "must be at most 255"),
        ("true", "not true"),
    ],
)
def test_system_ids_are_1_to_255(check: Check, value: str, fragment: str) -> None:
    text = edit(
        MAVLINK,
        "profile: crazybolt\n      initial_position_m: [0.3",
        f"profile: crazybolt\n      system_id: {value}\n      initial_position_m: [0.3",
    )
    assert_error(check(text), line_of(text, "system_id:"), "fleet.vehicles[1].system_id", fragment)


def test_mavlink_keys_are_refused_for_another_driver(check: Check) -> None:
    text = edit(
        HOVER,
        "profile: crazybolt\n      initial_position_m: [0.3",
        "profile: crazybolt\n      system_id: 2\n      initial_position_m: [0.3",
    )
    assert_error(
        check(text),
        line_of(text, "system_id:"),
        "fleet.vehicles[1].system_id",
        "mavlink driver only",
    )


def test_fleet_mavlink_settings_are_checked(check: Check) -> None:
    text = edit(MAVLINK, "\nmocap:", "\n  mavlink: {mocap_message: vpe}\nmocap:")
    assert_error(check(text), line_of(text, "mavlink:"), "fleet.mavlink.mocap_message", "odometry")
    text = edit(MAVLINK, "\nmocap:", "\n  mavlink: {mocap_rate_hz: 200}\nmocap:")
    assert_error(
        check(text),
        line_of(text, "mavlink:"),
        "fleet.mavlink.mocap_rate_hz",
        "faster than the mocap",
    )


def test_connection_strings_parse_to_what_pymavlink_opens() -> None:
    assert (
        parse_mavlink_address("udpout:10.0.0.7:14540").pymavlink_device() == "udpout:10.0.0.7:14540"
    )
    assert parse_mavlink_address("udp:0.0.0.0:14550").pymavlink_device() == "udpin:0.0.0.0:14550"
    assert parse_mavlink_address("serial:/dev/ttyUSB0").pymavlink_device() == "/dev/ttyUSB0"
    assert parse_mavlink_address("COM3").is_serial
