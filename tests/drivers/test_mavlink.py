"""The MAVLink driver: what it puts on the wire, how it judges a vehicle's parameters, and its
behaviour against the simulated PX4 (:mod:`sim.mavlink`) through real pymavlink on loopback.

The live tests wait on states (a heartbeat seen, armed reported), with deadlines far beyond
what they take, so a loaded machine slows them without failing them.
"""

from __future__ import annotations

import asyncio
import functools
import math
import socket
import time
from collections.abc import Callable, Coroutine, Iterator
from typing import Any

import pytest

from drivers.base import DriverError
from drivers.mavlink import MavlinkFleet
from drivers.mavlink.messages import (
    FORCE_DISARM,
    Target,
    command_message,
    mavlink,
    odometry_message,
    param_value,
    px4_mode_name,
    set_mode_params,
    setpoint_message,
    vision_position_message,
)
from drivers.mavlink.setup import check_parameters
from groundstation.mission.schema import FleetSpec
from groundstation.types import LinkState, MocapFrame, Pose, Setpoint, vector
from tests.drivers.conftest import EmulatedLab

H = math.sqrt(0.5)


def _sync(test: Callable[..., Coroutine[Any, Any, None]]) -> Callable[..., None]:
    """Run an async test on a loop of its own (the suite has no asyncio plugin)."""

    @functools.wraps(test)
    def run(*args: Any, **kwargs: Any) -> None:
        asyncio.run(test(*args, **kwargs))

    return run


TARGET = Target(1, 1)
LEVEL_EAST = vector((0.0, 0.0, 0.0, 1.0), 4)


# --- what goes on the wire ----------------------------------------------------------------


def test_a_setpoint_is_position_velocity_acceleration_and_yaw_in_local_ned() -> None:
    sp = Setpoint(
        vector((0.5, 0.2, 1.0)),
        vector((0.1, 0.0, 0.3)),
        vector((0.0, -0.2, 0.0)),
        yaw_rad=0.0,
        yaw_rate_rad_s=0.4,
    )
    message = setpoint_message(sp, TARGET, 1234)
    assert message is not None
    assert message.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
    assert message.type_mask == 2048  # only the yaw rate ignored
    assert (message.x, message.y, message.z) == pytest.approx((0.2, 0.5, -1.0))
    assert (message.vx, message.vy, message.vz) == pytest.approx((0.0, 0.1, -0.3))
    assert (message.afx, message.afy, message.afz) == pytest.approx((-0.2, 0.0, 0.0))
    assert message.yaw == pytest.approx(math.pi / 2)  # facing the station's x: east
    assert (message.target_system, message.target_component) == (1, 1)


def test_a_setpoint_with_a_non_finite_value_is_not_sent() -> None:
    assert setpoint_message(Setpoint(vector((0.0, math.nan, 1.0))), TARGET, 0) is None


def test_mocap_goes_as_vision_odometry_in_frd_frames() -> None:
    pose = Pose(vector((1.0, 2.0, 0.5)), LEVEL_EAST)
    message = odometry_message(pose, 10, 3)
    assert message.frame_id == mavlink.MAV_FRAME_LOCAL_FRD
    assert message.child_frame_id == mavlink.MAV_FRAME_BODY_FRD
    assert message.estimator_type == mavlink.MAV_ESTIMATOR_TYPE_VISION  # not MOCAP: not fused
    assert (message.x, message.y, message.z) == pytest.approx((2.0, 1.0, -0.5))
    assert list(message.q) == pytest.approx([H, 0.0, 0.0, H])
    assert message.reset_counter == 3
    assert math.isnan(message.vx) and math.isnan(message.pose_covariance[0])
    small = vision_position_message(pose, 10, 3)
    assert (small.x, small.y, small.z, small.yaw) == pytest.approx((2.0, 1.0, -0.5, math.pi / 2))


def test_offboard_is_asked_for_with_the_mode_numbers_not_the_packed_word() -> None:
    message = command_message(TARGET, mavlink.MAV_CMD_DO_SET_MODE, *set_mode_params(6, 0))
    assert (message.param1, message.param2, message.param3) == (1.0, 6.0, 0.0)


def test_the_emergency_stop_is_a_forced_disarm() -> None:
    message = command_message(TARGET, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_DISARM)
    assert (message.command, message.param1, message.param2) == (400, 0.0, 21196.0)


def test_px4_integer_parameters_are_read_bytewise() -> None:
    import struct

    wire = struct.unpack("<f", struct.pack("<i", 15))[0]  # ~2.1e-44, as PX4 sends it
    assert param_value(wire, mavlink.MAV_PARAM_TYPE_INT32) == 15.0
    assert param_value(0.5, mavlink.MAV_PARAM_TYPE_REAL32) == 0.5


def test_mode_names_are_px4s() -> None:
    assert px4_mode_name(6 << 16) == "OFFBOARD"
    assert px4_mode_name(4 << 16 | 6 << 24) == "AUTO.LAND"


# --- parameters ---------------------------------------------------------------------------

GOOD = {"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 0.0, "EKF2_EV_CTRL": 11.0, "EKF2_HGT_REF": 3.0}


def test_a_mocap_lab_setup_has_nothing_to_say() -> None:
    verdict = check_parameters(GOOD)
    assert verdict.refusals == () and verdict.warnings == ()


@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("EKF2_EV_CTRL", 0.0, "mocap position is not fused"),
        ("COM_OF_LOSS_T", 10.0, "fly on 10 s"),
        ("COM_OBL_RC_ACT", -1.0, "failsafe is disabled"),
    ],
)
def test_unsafe_parameters_are_refused(name: str, value: float, words: str) -> None:
    verdict = check_parameters({**GOOD, name: value})
    assert len(verdict.refusals) == 1 and words in verdict.refusals[0]


@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("EKF2_EV_CTRL", 3.0, "compass"),
        ("EKF2_HGT_REF", 1.0, "not vision"),
        ("COM_OF_LOSS_T", 3.0, "noticed late"),
        ("COM_OBL_RC_ACT", 6.0, "falls"),
        ("EKF2_HGT_REF", None, "could not be read"),
    ],
)
def test_doubtful_parameters_are_warned_about(name: str, value: float | None, words: str) -> None:
    verdict = check_parameters({**GOOD, name: value})
    assert verdict.refusals == ()
    assert any(words in warning for warning in verdict.warnings), verdict.warnings


# --- against the simulated PX4 --------------------------------------------------------------


def _fleet(lab: EmulatedLab, **changes: object) -> MavlinkFleet:
    vehicles = tuple(
        v.model_copy(update={"uri": f"udpout:127.0.0.1:{lab.ports[v.name]}"})
        for v in lab.mission.fleet.vehicles
    )
    spec = lab.mission.fleet.model_copy(update={"vehicles": vehicles, "driver": "mavlink"})
    spec = spec.model_copy(update={"mavlink": spec.mavlink.model_copy(update=changes)})
    return MavlinkFleet(FleetSpec.model_validate(spec.model_dump()))


class Station:
    """A stand-in for the station's loop: forwards the lab's true poses at 120 Hz."""

    def __init__(self, lab: EmulatedLab, fleet: MavlinkFleet) -> None:
        self.lab, self.fleet = lab, fleet

    async def until(self, condition: Callable[[], bool], timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < deadline, f"not reached: {self.fleet.status()}"
            truth = self.lab.truth()
            poses = {
                name: Pose(vector(v.position), vector(v.quaternion_xyzw, 4))
                for name, v in truth.vehicles.items()
            }
            self.fleet.forward_mocap(MocapFrame(0, time.monotonic(), poses, time.monotonic()))
            await asyncio.sleep(1 / 120)


@pytest.fixture
def px4() -> Iterator[EmulatedLab]:
    lab = EmulatedLab("mavlink")
    yield lab
    lab.stop()


@_sync
async def test_connect_arms_both_in_offboard_and_the_emergency_stop_disarms(
    px4: EmulatedLab,
) -> None:
    fleet = _fleet(px4)
    await fleet.connect()
    try:
        station = Station(px4, fleet)
        status = fleet.status()
        assert all(s.link is LinkState.CONNECTED for s in status.values())
        assert all(s.battery_v == pytest.approx(3.9, abs=0.1) for s in status.values())
        fleet.reset_estimators()
        await station.until(lambda: all(s.estimator_ready for s in fleet.status().values()))
        fleet.arm()
        await station.until(lambda: all(s.armed for s in fleet.status().values()))
        assert {s.mode for s in fleet.status().values()} == {"OFFBOARD"}
        assert all(s.fault == "" for s in fleet.status().values())
        fleet.emergency_stop()
        await station.until(lambda: not any(s.armed for s in fleet.status().values()))
        commands = px4.call(lambda: px4.emulators["cf1"].stats.commands.copy())
        assert commands["COMPONENT_ARM_DISARM:0"] >= 2  # the arming, then the forced disarm
    finally:
        await fleet.close()
    assert all(s.link is LinkState.CLOSED for s in fleet.status().values())


@_sync
async def test_offboard_refused_without_a_stream_names_the_reason_and_arms_nothing(
    px4: EmulatedLab,
) -> None:
    setpoints = frozenset({"SET_POSITION_TARGET_LOCAL_NED"})  # the link loses every one
    px4.call(lambda: setattr(px4.emulators["cf2"], "drop", setpoints))
    fleet = _fleet(px4)
    await fleet.connect()
    try:
        station = Station(px4, fleet)
        fleet.reset_estimators()
        await station.until(lambda: all(s.estimator_ready for s in fleet.status().values()))
        fleet.arm()
        await station.until(lambda: fleet.status()["cf2"].fault != "")
        fault = fleet.status()["cf2"].fault
        assert "OFFBOARD refused by the vehicle: temporarily rejected" in fault
        assert "no offboard signal" in fault  # the vehicle's own words
        await asyncio.sleep(1.5)  # heartbeats of 1 Hz have had time to say otherwise
        assert not any(s.armed for s in fleet.status().values())
    finally:
        await fleet.close()


@_sync
async def test_the_vehicle_refuses_to_arm_without_a_position_estimate(px4: EmulatedLab) -> None:
    fleet = _fleet(px4)
    await fleet.connect()  # no mocap forwarded: the vehicle has no local position
    try:
        vehicle = fleet.vehicle("cf1")
        assert not vehicle.arm_motors(time.monotonic() + 10.0)
        assert "arming refused by the vehicle: temporarily rejected" in vehicle.fault
        assert "no local position" in vehicle.fault
        assert not fleet.status()["cf1"].armed
    finally:
        await fleet.close()


@_sync
async def test_unsafe_parameters_refuse_the_connect_in_words() -> None:
    lab = EmulatedLab("mavlink", px4_params={"EKF2_EV_CTRL": 0})
    try:
        fleet = _fleet(lab)
        with pytest.raises(DriverError) as error:
            await fleet.connect()
        text = str(error.value)
        assert f"cf1 (udpout:127.0.0.1:{lab.ports['cf1']}): unsafe parameters" in text
        assert "EKF2_EV_CTRL = 0" in text
    finally:
        lab.stop()


@_sync
async def test_a_vehicle_that_never_answers_is_one_line_within_the_timeout(
    px4: EmulatedLab,
) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as quiet:  # bound, never answers
        quiet.bind(("127.0.0.1", 0))
        port = quiet.getsockname()[1]
        spec = _fleet(px4)._specs
        vehicles = tuple(
            v.model_copy(update={"uri": f"udpout:127.0.0.1:{port}"}) if v.name == "cf2" else v
            for v in spec
        )
        fleet = MavlinkFleet(
            FleetSpec(driver="mavlink", vehicles=vehicles, mavlink={"connect_timeout_s": 1.5})
        )
        started = time.monotonic()
        with pytest.raises(DriverError) as error:
            await fleet.connect()
        assert time.monotonic() - started < 6.0
        assert str(error.value) == (
            f"cf2 (udpout:127.0.0.1:{port}): no heartbeat from system 2 component 1"
        )


@_sync
async def test_the_link_is_lost_half_a_second_after_the_vehicle_falls_silent(
    px4: EmulatedLab,
) -> None:
    fleet = _fleet(px4)
    await fleet.connect()
    try:
        station = Station(px4, fleet)
        await station.until(lambda: fleet.status()["cf1"].estimator_ready)
        last_spoke_s = px4.silence("cf1")
        await station.until(lambda: fleet.status()["cf1"].link is LinkState.LOST, 5.0)
        assert time.monotonic() - last_spoke_s >= 0.5
        assert fleet.status()["cf2"].link is LinkState.CONNECTED
        assert "no message for more than 0.50 s" in fleet.vehicle("cf1").lost_reason
    finally:
        await fleet.close()
