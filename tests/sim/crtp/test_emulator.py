"""The emulator's protocol behaviour through a fake transport, on a hand-stepped lab."""

from __future__ import annotations

import itertools
import math
import random
import struct
from types import SimpleNamespace

import numpy as np
import pytest
from cflib.crazyflie.commander import Commander
from cflib.crazyflie.high_level_commander import HighLevelCommander
from cflib.crazyflie.localization import Localization

from sim.crtp.packets import Port, decode, encode
from sim.onboard import SupervisorState
from tests.sim.crtp.conftest import CLIENT, Rig

EBUSY, EINVAL, ENOEXEC = 16, 22, 8


def arm(rig: Rig) -> bytes:
    [(port, channel, reply)] = rig.request(Port.SUPERVISOR, 1, b"\x01\x01")
    assert (port, channel) == (Port.SUPERVISOR, 1)
    return reply


def bitfield(rig: Rig) -> int:
    [(_, _, reply)] = rig.request(Port.SUPERVISOR, 0, b"\x0c")
    assert reply[0] == 0x8C
    return struct.unpack("<H", reply[1:])[0]


def z_of(rig: Rig) -> float:
    return float(rig.lab.truth().vehicles["cf1"].position[2])


def test_handshake_replies(rig: Rig) -> None:
    [(port, channel, source)] = rig.request(Port.LINK, 1, b"\x00")
    assert (port, channel) == (Port.LINK, 1)
    assert len(source) == 30 and source.startswith(b"Bitcraze Crazyflie\0")
    [(_, _, version)] = rig.request(Port.PLATFORM, 1, b"\x00")
    assert version[0] == 0 and version[1] == 12
    [(_, _, firmware)] = rig.request(Port.PLATFORM, 1, b"\x01")
    assert firmware[0] == 1 and len(firmware) > 1
    [(_, _, reset)] = rig.request(Port.LOGGING, 1, b"\x05")
    assert reset == b"\x05\x00\x00"
    [(_, _, log_info)] = rig.request(Port.LOGGING, 0, b"\x03")
    [(_, _, param_info)] = rig.request(Port.PARAM, 0, b"\x03")
    log_count, log_crc, blocks, ops = struct.unpack("<HIBB", log_info[1:])
    param_count, param_crc = struct.unpack("<HI", param_info[1:])
    assert (log_count, blocks, ops) == (len(rig.emulator.log_toc), 16, 128)
    assert param_count == len(rig.emulator.param_toc)
    assert log_crc != param_crc
    [(_, _, mems)] = rig.request(Port.MEM, 0, b"\x01")
    assert mems == b"\x01\x00"
    ping = struct.pack("<Bd", 0, 1234.5)
    assert rig.request(Port.LINK, 0, ping) == [(Port.LINK, 0, ping)]
    assert rig.send(b"\xff") == [b"\xff"]
    assert rig.emulator.stats.null_replies == 1 and rig.emulator.stats.echo_replies == 1
    assert rig.emulator.stats.ignored == 0


def test_param_read_reply_matches_store(rig: Rig) -> None:
    for index, entry in enumerate(rig.emulator.param_toc.entries):
        [(_, channel, reply)] = rig.request(Port.PARAM, 1, struct.pack("<H", index))
        assert channel == 1 and struct.unpack_from("<HB", reply) == (index, 0)
        assert len(reply) > 3
        value = rig.emulator.params.value(entry.full_name)
        assert reply[3:] == rig.emulator.params._encoded(index)
        assert value == pytest.approx(entry.default if entry.default is not None else 0.13)


@pytest.mark.slow
def test_arm_takeoff_full_state_land(rig: Rig, cflib_encoder) -> None:
    vehicle = rig.lab.vehicle("cf1")
    # Disarmed: the high-level commander answers EBUSY and nothing moves.
    HighLevelCommander(cflib_encoder).takeoff(0.5, 2.0)
    [(port, _, reply)] = [
        (p.port, p.channel, p.payload) for p in map(decode, rig.send(cflib_encoder.last()))
    ]
    assert port == Port.HIGH_LEVEL and reply[:3] == cflib_encoder.last()[1:4] and reply[3] == EBUSY
    assert rig.emulator.stats.refused["hl_takeoff"] == 1
    assert bitfield(rig) & 0b1011 == 0b0001  # can be armed; not armed, cannot fly

    assert arm(rig) == b"\x81\x01\x01"
    assert vehicle.status.armed
    assert bitfield(rig) & 0b1011 == 0b1010  # armed, can fly
    replies = rig.send(cflib_encoder.last())
    assert decode(replies[0]).payload[3] == 0
    rig.run_for(3.0)
    assert z_of(rig) == pytest.approx(0.5, abs=0.03)
    assert bitfield(rig) & (1 << 4)  # flying
    assert bitfield(rig) & (1 << 9)  # the take-off has run its duration

    # Full-state stream at 50 Hz to a point 0.2 m to the side and 0.1 m up, yaw 0.3 rad.
    start = rig.lab.truth().vehicles["cf1"].position.copy()
    goal = start + np.array([0.0, 0.2, 0.1])
    yaw = 0.3
    q = [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
    commander = Commander(cflib_encoder)
    for step in range(150):
        s = min(1.0, step / 100)
        commander.send_full_state_setpoint(
            start + s * (goal - start), [0, 0, 0], [0, 0, 0], q, 0, 0, 0
        )
        assert rig.send(cflib_encoder.last()) == []
        rig.run_for(0.02)
    truth = rig.lab.truth().vehicles["cf1"]
    np.testing.assert_allclose(truth.position, goal, atol=0.03)
    x, y, z, w = truth.quaternion_xyzw
    assert math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)) == pytest.approx(yaw, abs=0.05)
    assert vehicle.status.priority == "low_level"
    assert rig.emulator.stats.setpoints["full_state"] == 150
    assert rig.emulator.stats.last_setpoint_s == pytest.approx(rig.lab.time_s, abs=0.03)

    # A high-level command under low-level priority is refused until notify-setpoint-stop.
    HighLevelCommander(cflib_encoder).land(0.0, 2.0)
    land = cflib_encoder.last()
    assert decode(rig.send(land)[0]).payload[3] == EBUSY
    commander.send_notify_setpoint_stop()
    assert rig.send(cflib_encoder.last()) == []
    assert decode(rig.send(land)[0]).payload[3] == 0
    rig.run_for(3.0)
    assert z_of(rig) < 0.05
    assert vehicle.status.thrust_n == 0.0


@pytest.mark.slow
def test_a_second_takeoff_while_flying_is_refused(rig: Rig, cflib_encoder) -> None:
    arm(rig)
    hlc = HighLevelCommander(cflib_encoder)
    hlc.takeoff(0.5, 1.5)
    assert decode(rig.send(cflib_encoder.last())[0]).payload[3] == 0
    rig.run_for(2.0)
    hlc.takeoff(1.2, 1.0)  # the firmware plans a take-off only from idle
    assert decode(rig.send(cflib_encoder.last())[0]).payload[3] == EBUSY
    assert rig.emulator.stats.refused["hl_takeoff"] == 1
    rig.run_for(1.5)
    assert z_of(rig) == pytest.approx(0.5, abs=0.03)


@pytest.mark.slow
def test_go_to_relative_and_position_setpoint(rig: Rig, cflib_encoder) -> None:
    arm(rig)
    hlc = HighLevelCommander(cflib_encoder)
    hlc.takeoff(0.4, 1.5)
    rig.send(cflib_encoder.last())
    rig.run_for(2.0)
    here = rig.lab.truth().vehicles["cf1"].position.copy()
    hlc.go_to(0.1, -0.1, 0.1, 0.0, 1.5, relative=True)
    assert decode(rig.send(cflib_encoder.last())[0]).payload[3] == 0
    rig.run_for(2.5)
    offset = np.array([0.1, -0.1, 0.1])
    np.testing.assert_allclose(rig.lab.truth().vehicles["cf1"].position, here + offset, atol=0.03)
    Commander(cflib_encoder).send_position_setpoint(here[0], here[1], 0.3, 90.0)
    for _ in range(100):
        rig.send(cflib_encoder.last())
        rig.run_for(0.02)
    truth = rig.lab.truth().vehicles["cf1"]
    np.testing.assert_allclose(truth.position, [here[0], here[1], 0.3], atol=0.03)
    x, y, z, w = truth.quaternion_xyzw
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    assert yaw == pytest.approx(math.pi / 2, abs=0.05)  # the wire's yaw is in degrees


def test_invalid_duration_and_group_mask(rig: Rig, cflib_encoder) -> None:
    arm(rig)
    hlc = HighLevelCommander(cflib_encoder)
    hlc.takeoff(0.5, 0.0)
    assert decode(rig.send(cflib_encoder.last())[0]).payload[3] == EINVAL
    hlc.set_group_mask(0b10)
    rig.send(cflib_encoder.last())
    assert rig.emulator.params.value("hlCommander.groupmask") == 2
    hlc.takeoff(0.5, 1.0, group_mask=0b01)  # another group: ignored, status 0
    assert decode(rig.send(cflib_encoder.last())[0]).payload[3] == 0
    rig.run_for(1.0)
    assert z_of(rig) < 0.05
    hlc.takeoff(0.5, 1.0, group_mask=0b10)
    rig.send(cflib_encoder.last())
    rig.run_for(1.5)
    assert z_of(rig) > 0.4
    hlc.start_trajectory(0)
    assert decode(rig.send(cflib_encoder.last())[0]).payload[3] == ENOEXEC
    assert rig.emulator.stats.unsupported["hl_start_trajectory_2"] == 1


@pytest.mark.slow
def test_emergency_stop_paths(rig: Rig, cflib_encoder) -> None:
    vehicle = rig.lab.vehicle("cf1")
    for stop in (
        lambda: rig.request(Port.SUPERVISOR, 1, b"\x03"),
        lambda: rig.request(Port.LOCALIZATION, 1, b"\x03"),
        lambda: rig.request(
            Port.PARAM, 2, struct.pack("<HB", rig.emulator.param_toc.index_of("stabilizer.stop"), 1)
        ),
    ):
        rig.emulator.reboot()
        rig.run_for(0.02)  # the firmware needs one step to know where it is
        arm(rig)
        HighLevelCommander(cflib_encoder).takeoff(0.4, 1.0)
        rig.send(cflib_encoder.last())
        rig.run_for(1.5)
        assert vehicle.status.thrust_n > 0
        stop()
        rig.run_for(0.05)
        assert vehicle.status.locked and vehicle.status.thrust_n == 0.0
        assert rig.lab.truth().vehicles["cf1"].thrust_n == 0.0
        assert bitfield(rig) & (1 << 6)
    assert rig.emulator.stats.commands["emergency_stop"] == 2
    assert rig.emulator.stats.commands["param_stop"] == 1


@pytest.mark.slow
def test_zero_thrust_rpyt_stops_a_flying_quad_only(rig: Rig, cflib_encoder) -> None:
    vehicle = rig.lab.vehicle("cf1")
    Commander(cflib_encoder).send_setpoint(0, 0, 0, 0)  # what cflib's close_link sends
    rpyt = cflib_encoder.last()
    arm(rig)
    assert rig.send(rpyt) == []
    assert vehicle.status.priority == "none"  # on the ground: not forwarded
    HighLevelCommander(cflib_encoder).takeoff(0.4, 1.0)
    assert decode(rig.send(cflib_encoder.last())[0]).payload[3] == 0
    rig.run_for(1.2)
    assert vehicle.status.thrust_n > 0
    rig.send(rpyt)
    rig.run_for(0.05)
    assert vehicle.status.thrust_n == 0.0 and not vehicle.status.locked
    assert rig.emulator.stats.setpoints["rpyt"] == 2


def test_emergency_stop_watchdog(rig: Rig) -> None:
    vehicle = rig.lab.vehicle("cf1")
    arm(rig)
    rig.emulator.poll(rig.lab.time_s + 5.0)  # not armed yet: no watchdog
    assert not vehicle.status.locked
    rig.request(Port.SUPERVISOR, 1, b"\x04")
    t0 = rig.lab.time_s
    rig.emulator.poll(t0 + 0.9)
    assert not vehicle.status.locked
    rig.request(Port.LOCALIZATION, 1, b"\x04")  # the deprecated keep-alive works too
    rig.emulator.poll(t0 + 0.95)
    assert not vehicle.status.locked
    rig.emulator.poll(t0 + 1.05)
    assert vehicle.status.locked
    assert rig.emulator.stats.commands["emergency_stop_watchdog_expired"] == 1


def test_supervisor_single_bits_match_bitfield(rig: Rig) -> None:
    arm(rig)
    bits = bitfield(rig)
    for command in range(1, 12):
        [(_, _, reply)] = rig.request(Port.SUPERVISOR, 0, bytes((command,)))
        assert reply == bytes((0x80 | command, (bits >> (command - 1)) & 1))
    assert arm(rig) == b"\x81\x01\x01"  # arming twice succeeds
    [(_, _, reply)] = rig.request(Port.SUPERVISOR, 1, b"\x01\x00")
    assert reply == b"\x81\x01\x00"
    assert rig.lab.vehicle("cf1").status.state is SupervisorState.PRE_FLIGHT


def test_extpose_recorded(rig: Rig, cflib_encoder) -> None:
    localization = Localization(cflib_encoder)
    for i in range(5):
        localization.send_extpose([0.1 * i, 0.2, 0.3], [0.0, 0.0, 0.0, 1.0])
        assert rig.send(cflib_encoder.last()) == []
    localization.send_extpos([1.0, 2.0, 3.0])
    rig.send(cflib_encoder.last())
    stats = rig.emulator.stats
    assert stats.localization["extpose"] == 5 and stats.localization["extpos"] == 1
    assert rig.emulator.last_external_pose is not None
    np.testing.assert_allclose(rig.emulator.last_external_pose.position, [1.0, 2.0, 3.0])
    assert rig.emulator.external_pose_age_s(rig.lab.time_s + 0.25) == pytest.approx(0.25)


def test_log_block_streams_lab_values(rig: Rig) -> None:
    toc = rig.emulator.log_toc
    names = ["pm.vbat", "stateEstimate.z", "supervisor.info", "controller.cmd_thrust"]
    body = b"".join(
        struct.pack("<BH", toc.entries[toc.index_of(n)].type_code, toc.index_of(n)) for n in names
    )
    assert rig.request(Port.LOGGING, 1, b"\x06\x07" + body) == [(Port.LOGGING, 1, b"\x06\x07\x00")]
    assert rig.request(Port.LOGGING, 1, b"\x03\x07\x02") == [(Port.LOGGING, 1, b"\x03\x07\x00")]
    start = len(rig.transport.sent)
    rig.run_for(1.0)
    data = [decode(d) for d, addr in rig.transport.sent[start:] if addr == CLIENT]
    assert all((p.port, p.channel, p.payload[0]) == (Port.LOGGING, 2, 7) for p in data)
    assert len(data) in (49, 50, 51)
    vbat, z, info, thrust = struct.unpack("<ffHf", data[-1].payload[4:])
    assert 3.6 <= vbat <= 3.9
    assert z == pytest.approx(float(rig.lab.truth().vehicles["cf1"].position[2]), abs=1e-4)
    assert info == rig.emulator.supervisor_info() and thrust == 0.0
    stamps = [int.from_bytes(p.payload[1:4], "little") for p in data]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert stamps[-1] == pytest.approx(rig.lab.time_s * 1000, abs=10)


def test_garbage_is_counted_and_ignored(rig: Rig, cflib_encoder) -> None:
    Commander(cflib_encoder).send_full_state_setpoint(
        [0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0, 1], 0, 0, 0
    )
    full_state = cflib_encoder.last()
    Localization(cflib_encoder).send_extpose([0, 0, 1], [0, 0, 0, 1])
    extpose = cflib_encoder.last()
    garbage = {
        b"": "empty",
        bytes(40): "oversize",
        encode(1, 0, b"\x00"): "unknown_port",
        encode(Port.LINK, 2)[:1] + b"": None,  # link sink: dropped silently, not garbage
        encode(Port.SUPERVISOR, 2, b"\x01"): "unknown_channel",
        full_state[:10]: "truncated",
        extpose[:20]: "truncated",
        encode(Port.GENERIC_SETPOINT, 0): "truncated",
        encode(Port.GENERIC_SETPOINT, 0, b"\x42"): "unknown_setpoint_type",
        encode(
            Port.HIGH_LEVEL, 0, struct.pack("<BBff?f", 7, 0, math.inf, 0, False, 1)
        ): "non_finite",
        encode(Port.PARAM, 1, b"\x01"): "truncated",
        encode(Port.LOGGING, 1, b"\x63\x01"): "unknown_log_command",
        encode(Port.LOGGING, 0, b"\x09"): "unknown_toc_command",
        encode(Port.SUPERVISOR, 1, b"\x7f"): "unknown_supervisor_command",
        encode(Port.PLATFORM, 1, b"\x33"): "unknown_version_command",
    }
    for datagram, reason in garbage.items():
        before = rig.emulator.stats.ignored_by_reason[reason] if reason else None
        assert rig.send(datagram) == []
        if reason:
            assert rig.emulator.stats.ignored_by_reason[reason] == before + 1, datagram
    assert rig.emulator.stats.ignored == sum(1 for r in garbage.values() if r)
    # Random bytes: anything may happen to the vehicle, but never an exception.
    generator = random.Random(11)
    for _ in range(3000):
        rig.send(bytes(generator.randrange(256) for _ in range(generator.randrange(0, 34))))
    assert rig.emulator.stats.internal_errors == 0
    assert rig.emulator.stats.datagrams_in == len(garbage) + 3000
    ping = encode(Port.LINK, 0, struct.pack("<Bd", 0, 1.0))
    assert rig.send(ping) == [ping]


def test_close_stops_replies_and_logging(rig: Rig) -> None:
    toc = rig.emulator.log_toc
    index = toc.index_of("pm.vbat")
    rig.request(Port.LOGGING, 1, b"\x06\x01" + struct.pack("<BH", 7, index))
    rig.request(Port.LOGGING, 1, b"\x03\x01\x01")
    rig.run_for(0.1)
    assert rig.emulator.stats.log_packets_out > 0
    rig.emulator.close()
    assert rig.transport.closed and not rig.emulator.is_open
    sent = len(rig.transport.sent)
    rig.run_for(0.2)
    assert rig.send(b"\xff") == [] and len(rig.transport.sent) == sent
    rig.emulator.close()  # idempotent


def test_reboot_restores_boot_values(rig: Rig) -> None:
    toc = rig.emulator.param_toc
    rig.request(Port.PARAM, 2, struct.pack("<HB", toc.index_of("stabilizer.controller"), 2))
    rig.request(Port.PARAM, 2, struct.pack("<HB", toc.index_of("stabilizer.stop"), 1))
    assert rig.lab.vehicle("cf1").status.locked
    assert rig.emulator.params.value("stabilizer.controller") == 2
    rig.emulator.reboot()
    assert not rig.lab.vehicle("cf1").status.locked
    assert rig.emulator.params.value("stabilizer.controller") == 0
    assert rig.emulator.params.value("stabilizer.stop") == 0
    assert rig.emulator.params.value("ctrlMel.mass") == pytest.approx(0.13)


def test_estimator_reset_reads_back_zero(rig: Rig) -> None:
    index = rig.emulator.param_toc.index_of("kalman.resetEstimation")
    write = struct.pack("<HB", index, 1)
    assert rig.request(Port.PARAM, 2, write) == [(Port.PARAM, 2, write)]  # echoed as written
    rig.emulator.poll()
    [(_, _, reply)] = rig.request(Port.PARAM, 1, struct.pack("<H", index))
    assert reply == struct.pack("<HBB", index, 0, 0)


def test_telemetry_covers_the_log_toc_with_firmware_conventions(rig: Rig) -> None:
    values = rig.emulator.telemetry()
    assert set(values) == {entry.full_name for entry in rig.emulator.log_toc.entries}
    truth = rig.lab.truth().vehicles["cf1"]
    assert values["stateEstimate.z"] == pytest.approx(float(truth.position[2]))
    assert values["stateEstimateZ.x"] == round(float(truth.position[0]) * 1000)
    assert values["supervisor.info"] == rig.emulator.supervisor_info()
    # Yaw 30° then nose down 10° (right-handed about body y): the log's pitch is -10°.
    yaw, pitch = math.radians(30), math.radians(10)
    qz = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    qy = (0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2))
    x1, y1, z1, w1 = qz
    x2, y2, z2, w2 = qy
    q = (
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    )
    tilted = SimpleNamespace(
        position=(1, 2, 3), velocity=(0, 0, 0), quaternion_xyzw=q, thrust_n=1.0
    )
    rig.emulator._state = lambda: tilted
    values = rig.emulator.telemetry()
    assert values["stateEstimate.yaw"] == pytest.approx(30.0)
    assert values["stateEstimate.pitch"] == pytest.approx(-10.0)
    assert values["stateEstimate.roll"] == pytest.approx(0.0, abs=1e-9)
    assert values["controller.cmd_thrust"] == pytest.approx(132000.0)


def test_external_poses_settle_the_estimator_variance_and_a_reset_undoes_it(
    rig: Rig, cflib_encoder
) -> None:
    names = ("kalman.varPX", "kalman.varPY", "kalman.varPZ")
    assert min(rig.emulator.telemetry()[name] for name in names) >= 1.0  # booted, no mocap yet
    localization = Localization(cflib_encoder)
    for _ in range(12):
        localization.send_extpose([0.0, 0.0, 0.01], [0.0, 0.0, 0.0, 1.0])
        rig.send(cflib_encoder.last())
        rig.run_for(1 / 120)
    std = rig.emulator.params.value("locSrv.extPosStdDev")
    assert max(rig.emulator.telemetry()[name] for name in names) < std**2
    index = rig.emulator.param_toc.index_of("kalman.resetEstimation")
    rig.request(Port.PARAM, 2, struct.pack("<HB", index, 1))
    rig.emulator.poll()
    assert min(rig.emulator.telemetry()[name] for name in names) >= 1.0
