"""The simulated PX4 through a client written against pymavlink alone (not the project's
driver): the rules a ground station can get wrong, and a flight to a NED position that the
mocap (the lab's truth) must confirm.

The lab is served in real time on free ports by :class:`tests.drivers.conftest.EmulatedLab`;
waits are on states (an ACK, a mode in the heartbeat), with generous deadlines.
"""

from __future__ import annotations

import itertools
import math
import os
import struct
import time
from collections.abc import Iterator
from typing import Any

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

from tests.drivers.conftest import EmulatedLab

pytestmark = pytest.mark.slow

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3
POSITION_ONLY = 3576  # type_mask: position only (velocity, acceleration, yaw, yaw rate ignored)


class Client:
    """A bare pymavlink ground station for one simulated vehicle."""

    def __init__(self, lab: EmulatedLab, name: str, system: int) -> None:
        self.lab, self.name, self.system = lab, name, system
        self.link = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{lab.ports[name]}", source_system=255, source_component=190
        )
        self.link.mav.heartbeat_send(6, 8, 0, 0, 4)

    def wait(self, kind: str, timeout_s: float = 10.0, **fields: Any) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.mocap()
            message = self.link.recv_match(type=kind, blocking=True, timeout=0.02)
            if message is not None and all(getattr(message, k) == v for k, v in fields.items()):
                return message
        raise AssertionError(f"no {kind} {fields} within {timeout_s} s")

    def command(self, command: int, *params: float) -> int:
        padded = [*params, *[0.0] * (7 - len(params))]
        self.link.mav.command_long_send(self.system, 1, command, 0, *padded)
        return int(self.wait("COMMAND_ACK", command=command).result)

    def mocap(self) -> None:
        """Forward the mocap's pose (the lab's truth), ENU → NED, as VISION_POSITION_ESTIMATE."""
        if not getattr(self, "forwarding", False):
            return
        truth = self.lab.truth().vehicles[self.name]
        x, y, z = truth.position
        qx, qy, qz, qw = truth.quaternion_xyzw
        yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        self.link.mav.vision_position_estimate_send(0, y, x, -z, 0.0, 0.0, math.pi / 2 - yaw)

    def setpoint(self, north: float, east: float, down: float) -> None:
        self.link.mav.set_position_target_local_ned_send(
            0, self.system, 1, 1, POSITION_ONLY, north, east, down, 0, 0, 0, 0, 0, 0, 0, 0
        )

    def stream(self, seconds: float, target: tuple[float, float, float]) -> None:
        """Stream ``target`` (with the mocap) for ``seconds`` of the vehicle's time."""
        lab = self.lab.lab
        end = lab.time_s + seconds
        while lab.time_s < end:
            self.mocap()
            self.setpoint(*target)
            time.sleep(0.02)

    def mode(self) -> tuple[int, int]:
        beat = self.wait("HEARTBEAT")
        return (beat.custom_mode >> 16) & 0xFF, (beat.custom_mode >> 24) & 0xFF

    def close(self) -> None:
        self.link.close()


@pytest.fixture
def lab() -> Iterator[EmulatedLab]:
    lab = EmulatedLab("mavlink")
    yield lab
    lab.stop()


@pytest.fixture
def cf1(lab: EmulatedLab) -> Iterator[Client]:
    client = Client(lab, "cf1", 1)
    yield client
    client.close()


def test_heartbeat_is_px4s_and_offboard_then_arm_flies_where_the_mocap_sees_it(
    lab: EmulatedLab, cf1: Client
) -> None:
    beat = cf1.wait("HEARTBEAT")
    assert (beat.type, beat.autopilot) == (2, 12)  # quadrotor, PX4
    assert beat.base_mode & 128 == 0  # disarmed
    assert cf1.command(511, 32, 20_000) == ACCEPTED  # LOCAL_POSITION_NED at 50 Hz
    assert cf1.command(400, 1) == TEMPORARILY_REJECTED  # no position estimate yet
    cf1.forwarding = True  # type: ignore[attr-defined]
    start = lab.truth().vehicles["cf1"].position  # (-0.3, 0, ~0) in the world
    here = (start[1], start[0], -start[2])
    assert cf1.command(176, 1, 6, 0) == TEMPORARILY_REJECTED  # no setpoint stream yet
    cf1.stream(1.5, here)
    assert cf1.command(176, 1, 6, 0) == ACCEPTED
    assert cf1.command(400, 1) == ACCEPTED
    target = (0.4, -0.3, -0.8)  # NED: 0.4 m north (world y), 0.8 m up
    cf1.stream(5.0, target)
    x, y, z = lab.truth().vehicles["cf1"].position
    assert (y, x, -z) == pytest.approx(target, abs=0.08)
    assert cf1.mode() == (6, 0)
    now_ms = lab.call(lambda: lab.lab.time_s) * 1e3
    local = cf1.wait("LOCAL_POSITION_NED")
    while local.time_boot_ms < now_ms:  # older ones queued while the test streamed
        local = cf1.wait("LOCAL_POSITION_NED")
    assert (local.x, local.y, local.z) == pytest.approx(target, abs=0.1)


def test_offboard_loss_holds_then_lands_and_disarms(lab: EmulatedLab, cf1: Client) -> None:
    cf1.forwarding = True  # type: ignore[attr-defined]
    start = lab.truth().vehicles["cf1"].position
    cf1.stream(1.5, (start[1], start[0], -start[2]))
    assert cf1.command(176, 1, 6, 0) == ACCEPTED
    assert cf1.command(400, 1) == ACCEPTED
    cf1.stream(3.0, (start[1], start[0], -0.6))
    # The stream stops, the mocap goes on.
    cf1.wait("STATUSTEXT", 20.0, text="failsafe: offboard signal lost, holding")
    commander = lab.emulators["cf1"].commander
    started, last = lab.call(lambda: (commander.failsafe_started_s, commander.last_setpoint_s))
    assert 1.0 < started - last <= 1.0 + 1.5 / 120  # COM_OF_LOSS_T, to the frame (vehicle time)
    assert cf1.mode() == (4, 3)  # AUTO.LOITER: holding
    assert lab.truth().vehicles["cf1"].position[2] > 0.4
    cf1.wait("STATUSTEXT", 20.0, text="failsafe: landing")  # after COM_FAIL_ACT_T
    cf1.wait("STATUSTEXT", 30.0, text="landed: disarmed")
    assert lab.truth().vehicles["cf1"].position[2] < 0.05


def test_the_packed_mode_word_is_accepted_and_does_nothing(lab: EmulatedLab, cf1: Client) -> None:
    cf1.forwarding = True  # type: ignore[attr-defined]
    start = lab.truth().vehicles["cf1"].position
    cf1.stream(1.5, (start[1], start[0], -start[2]))
    assert cf1.command(176, 1, 0x60000, 0) == ACCEPTED  # PX4 casts param2 to a byte: 0
    assert cf1.mode() == (3, 0)  # still POSCTL


def test_commands_are_answered_for_this_system_only(cf1: Client) -> None:
    assert cf1.command(22, 0, 0, 0, 0, 0, 0, 1.0) == DENIED  # take-off: no global position
    assert cf1.command(31000) == UNSUPPORTED
    assert cf1.command(511, 9999, 1000) == DENIED  # a message it cannot stream
    cf1.link.mav.command_long_send(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # for system 7
    with pytest.raises(AssertionError):
        cf1.wait("COMMAND_ACK", 1.0)


def test_message_intervals_are_honoured(lab: EmulatedLab, cf1: Client) -> None:
    assert cf1.command(511, 31, 100_000) == ACCEPTED  # ATTITUDE_QUATERNION at 10 Hz
    stamps = [cf1.wait("ATTITUDE_QUATERNION").time_boot_ms for _ in range(8)]
    gaps = sorted(b - a for a, b in itertools.pairwise(stamps))
    assert gaps[len(gaps) // 2] == pytest.approx(100, abs=9)  # in the vehicle's own time
    assert cf1.command(511, 31, -1) == ACCEPTED  # off
    stopped_ms = cf1.wait("HEARTBEAT") and lab.call(lambda: lab.lab.time_s) * 1e3
    later = []
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        message = cf1.link.recv_match(type="ATTITUDE_QUATERNION", blocking=True, timeout=0.1)
        if message is not None:
            later.append(message.time_boot_ms)
    assert all(stamp <= stopped_ms for stamp in later)  # none sent after it was turned off


def test_integer_parameters_travel_bytewise(cf1: Client) -> None:
    cf1.link.mav.param_request_read_send(1, 1, b"EKF2_EV_CTRL", -1)
    value = cf1.wait("PARAM_VALUE", param_id="EKF2_EV_CTRL")
    assert value.param_type == 6
    assert struct.unpack("<i", struct.pack("<f", value.param_value))[0] == 11
    cf1.link.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 2.5, 9)
    echoed = cf1.wait("PARAM_VALUE", param_id="COM_OF_LOSS_T")
    assert echoed.param_value == pytest.approx(2.5)


def test_garbage_and_malformed_datagrams_are_counted_and_ignored(
    lab: EmulatedLab, cf1: Client
) -> None:
    cf1.wait("HEARTBEAT")
    sock = cf1.link.port
    address = ("127.0.0.1", lab.ports["cf1"])
    good = cf1.link.mav.command_long_encode(1, 1, 31000, 0, 0, 0, 0, 0, 0, 0, 0).pack(cf1.link.mav)
    corrupt = bytearray(good)
    corrupt[-1] ^= 0xFF
    for datagram in (b"", b"hello", good[:7], bytes(corrupt)):
        sock.sendto(datagram, address)
    assert cf1.command(31000) == UNSUPPORTED  # still answering
    stats = lab.call(lambda: lab.emulators["cf1"].stats)
    assert stats.ignored_by_reason["empty"] == 1
    assert stats.ignored_by_reason["bad_prefix"] == 1
    assert stats.ignored_by_reason["truncated"] == 1
    assert stats.ignored_by_reason["bad_crc"] == 1


def test_mocap_typed_odometry_is_not_fused(lab: EmulatedLab, cf1: Client) -> None:
    nan = math.nan
    for _ in range(20):
        cf1.link.mav.odometry_send(
            0, 20, 12, 0.0, -0.3, 0.0, [1, 0, 0, 0], nan, nan, nan, nan, nan, nan,
            [nan] * 21, [nan] * 21, 0, 6,  # estimator type MOCAP
        )  # fmt: skip
        time.sleep(0.01)
    assert cf1.command(400, 1) == TEMPORARILY_REJECTED  # still no position
    stats = lab.call(lambda: lab.emulators["cf1"].stats)
    assert stats.not_fused["mocap_estimator"] == 20
