"""Unit tests of the pure decoders against cflib 0.1.34's own encoders."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from cflib.crazyflie.commander import Commander
from cflib.crazyflie.high_level_commander import HighLevelCommander
from cflib.crazyflie.localization import Localization
from cflib.crazyflie.log import LogTocElement
from cflib.crazyflie.param import Param, ParamTocElement
from cflib.crtp.crtpstack import CRTPPacket
from cflib.utils.encoding import compress_quaternion, decompress_quaternion

from sim.crtp import commander as cmd
from sim.crtp import localization as loc
from sim.crtp.logblocks import LogBlocks, encode_value
from sim.crtp.packets import MalformedPacketError, Port, decode, encode, is_null_header
from sim.crtp.params import ParamStore
from sim.crtp.toc import (
    LOG_FORMATS,
    LOG_TOC_ENTRIES,
    PARAM_FORMATS,
    PARAM_TOC_ENTRIES,
    LogType,
    ParamType,
    Toc,
    check_distinct_crcs,
)


def payload_of(datagram: bytes) -> bytes:
    return decode(datagram).payload


def rotation_angle(q1: np.ndarray, q2: np.ndarray) -> float:
    """Angle of the rotation between two unit quaternions (rad), sign-insensitive."""
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(q1, q2)))))


# --- header -----------------------------------------------------------------------------------


def test_header_round_trips_with_cflib_packets() -> None:
    for port in Port:
        for channel in range(4):
            pk = CRTPPacket()
            pk.set_header(port, channel)
            pk.data = b"\x01\x02"
            packet = decode(bytes([pk.header]) + bytes(pk.data))
            assert (packet.port, packet.channel, packet.payload) == (port, channel, b"\x01\x02")
            mine = decode(encode(port, channel, b"\x01\x02"))
            assert CRTPPacket(header=encode(port, channel)[0]).port == port
            assert (mine.port, mine.channel) == (port, channel)


def test_null_header_and_size_limits() -> None:
    assert is_null_header(0xFF) and is_null_header(0xF3)
    assert not is_null_header(0xFC) and not is_null_header(0xFD)
    with pytest.raises(MalformedPacketError, match="empty"):
        decode(b"")
    with pytest.raises(MalformedPacketError, match="oversize"):
        decode(bytes(32))
    assert len(decode(bytes(31)).payload) == 30
    with pytest.raises(ValueError):
        encode(2, 0, bytes(31))


# --- quaternions and setpoints ----------------------------------------------------------------


def test_compressed_quaternion_decodes_cflib_encoding() -> None:
    rng = np.random.default_rng(7)
    worst = 0.0
    for q in rng.normal(size=(5000, 4)):
        q /= np.linalg.norm(q)
        comp = compress_quaternion(q)
        mine = np.array(cmd.decompress_quaternion(comp))
        assert abs(np.linalg.norm(mine) - 1.0) < 1e-9
        np.testing.assert_allclose(mine, decompress_quaternion(comp), atol=1e-12)
        worst = max(worst, rotation_angle(mine, q))
    # 9-bit magnitudes: the reference measured at most 0.23° over 20,000 quaternions.
    assert worst < math.radians(0.3)


def test_full_state_scaling_from_cflib(cflib_encoder) -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        pos, vel, acc = rng.uniform(-3.0, 3.0, size=(3, 3))
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        rates = rng.uniform(-5.0, 5.0, size=3)
        Commander(cflib_encoder).send_full_state_setpoint(pos, vel, acc, q, *rates)
        packet = decode(cflib_encoder.last())
        assert (packet.port, packet.channel) == (Port.GENERIC_SETPOINT, 0)
        setpoint = cmd.decode_generic_setpoint(packet.payload)
        assert isinstance(setpoint, cmd.FullStateSetpoint)
        # cflib truncates to whole mm (mm/s, mm/s², mrad/s): at most 1e-3 off.
        for got, sent in (
            (setpoint.position, pos),
            (setpoint.velocity, vel),
            (setpoint.acceleration, acc),
            (setpoint.body_rates_rad_s, rates),
        ):
            np.testing.assert_allclose(got, sent, atol=1.0e-3 + 1e-12)
        assert rotation_angle(np.array(setpoint.quaternion_xyzw), q) < math.radians(0.3)
        if 1.0 - 2.0 * (q[0] ** 2 + q[1] ** 2) > 0.5:  # tilt < 60°: yaw well conditioned
            expected_yaw = math.atan2(
                2 * (q[3] * q[2] + q[0] * q[1]), 1 - 2 * (q[1] ** 2 + q[2] ** 2)
            )
            error = math.remainder(setpoint.yaw_rad - expected_yaw, math.tau)
            assert abs(error) < math.radians(0.6)


def test_position_stop_and_notify_from_cflib(cflib_encoder) -> None:
    commander = Commander(cflib_encoder)
    commander.send_position_setpoint(0.25, -1.5, 0.75, 45.0)
    assert cmd.decode_generic_setpoint(payload_of(cflib_encoder.last())) == (
        cmd.PositionSetpoint(0.25, -1.5, 0.75, 45.0)
    )
    commander.send_stop_setpoint()
    assert cmd.decode_generic_setpoint(payload_of(cflib_encoder.last())) == cmd.StopSetpoint()
    commander.send_notify_setpoint_stop(250)
    packet = decode(cflib_encoder.last())
    assert (packet.port, packet.channel) == (Port.GENERIC_SETPOINT, 1)
    assert cmd.decode_meta(packet.payload) == cmd.NotifySetpointStop(250)
    commander.send_setpoint(1.5, 2.5, -10.0, 0)
    packet = decode(cflib_encoder.last())
    assert packet.port == Port.COMMANDER
    assert cmd.decode_rpyt(packet.payload) == cmd.Rpyt(1.5, -2.5, -10.0, 0)  # cflib sends -pitch
    commander.send_hover_setpoint(0.1, 0.2, 5.0, 0.4)
    assert cmd.decode_generic_setpoint(payload_of(cflib_encoder.last())) == (
        cmd.UnsupportedCommand("setpoint_hover")
    )


def test_high_level_commands_from_cflib(cflib_encoder) -> None:
    hlc = HighLevelCommander(cflib_encoder)
    hlc.takeoff(0.5, 2.0)
    assert cmd.decode_high_level(payload_of(cflib_encoder.last())) == cmd.Takeoff(
        0, 0.5, 0.0, False, 2.0
    )
    hlc.land(0.0, 3.0, group_mask=2, yaw=None)
    assert cmd.decode_high_level(payload_of(cflib_encoder.last())) == cmd.Land(
        2, 0.0, 0.0, True, 3.0
    )
    hlc.go_to(1.0, -0.5, 0.75, 0.5, 2.5, relative=True, linear=True)
    got = cmd.decode_high_level(payload_of(cflib_encoder.last()))
    assert isinstance(got, cmd.GoTo)
    assert (got.relative, got.linear, got.group_mask) == (True, True, 0)
    np.testing.assert_allclose([got.x, got.y, got.z, got.yaw_rad, got.duration_s],
                               [1.0, -0.5, 0.75, 0.5, 2.5], rtol=1e-6)  # fmt: skip
    hlc.stop(group_mask=4)
    assert cmd.decode_high_level(payload_of(cflib_encoder.last())) == cmd.HighLevelStop(4)
    hlc.set_group_mask(3)
    assert cmd.decode_high_level(payload_of(cflib_encoder.last())) == cmd.SetGroupMask(3)
    hlc.start_trajectory(1)
    assert isinstance(cmd.decode_high_level(payload_of(cflib_encoder.last())),
                      cmd.UnsupportedCommand)  # fmt: skip


def test_truncated_and_non_finite_setpoints_are_malformed(cflib_encoder) -> None:
    Commander(cflib_encoder).send_full_state_setpoint(
        [0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0, 1], 0, 0, 0
    )
    full = payload_of(cflib_encoder.last())
    for cut in range(1, len(full)):
        with pytest.raises(MalformedPacketError, match="truncated"):
            cmd.decode_generic_setpoint(full[:cut])
    HighLevelCommander(cflib_encoder).takeoff(float("nan"), 2.0)
    with pytest.raises(MalformedPacketError, match="non_finite"):
        cmd.decode_high_level(payload_of(cflib_encoder.last()))
    with pytest.raises(MalformedPacketError, match="unknown_setpoint_type"):
        cmd.decode_generic_setpoint(b"\x63")
    with pytest.raises(MalformedPacketError, match="unknown_hl_command"):
        cmd.decode_high_level(b"\x63\x00")


def test_localization_from_cflib(cflib_encoder) -> None:
    localization = Localization(cflib_encoder)
    localization.send_extpos([0.5, -0.25, 1.0])
    packet = decode(cflib_encoder.last())
    assert (packet.port, packet.channel) == (Port.LOCALIZATION, 0)
    assert loc.decode_ext_position(packet.payload).position == (0.5, -0.25, 1.0)
    q = np.array([0.1, -0.2, 0.3, 0.9])
    q /= np.linalg.norm(q)
    localization.send_extpose([0.5, -0.25, 1.0], q)
    pose = loc.decode_localization_generic(payload_of(cflib_encoder.last()))
    assert isinstance(pose, loc.ExternalPose) and pose.kind == "extpose"
    np.testing.assert_allclose(pose.position, [0.5, -0.25, 1.0], rtol=1e-6)
    np.testing.assert_allclose(pose.quaternion_xyzw, q, atol=1e-6)
    packed = struct.pack("<Bhhh", 7, 100, -200, 300) * 2
    poses = loc.decode_ext_position_packed(packed)
    assert [p.peer_id for p in poses] == [7, 7] and poses[0].position == (0.1, -0.2, 0.3)
    with pytest.raises(MalformedPacketError):
        loc.decode_ext_position_packed(packed[:-1])


# --- TOCs -------------------------------------------------------------------------------------


def test_toc_items_parse_with_cflib_elements() -> None:
    for kind, entries, element, formats in (
        ("log", LOG_TOC_ENTRIES, LogTocElement, LOG_FORMATS),
        ("param", PARAM_TOC_ENTRIES, ParamTocElement, PARAM_FORMATS),
    ):
        toc = Toc(kind, entries)
        count, crc = struct.unpack_from("<HI", toc.info_v2(), 1)
        assert (count, crc) == (len(entries), toc.crc)
        for index, entry in enumerate(entries):
            item = toc.item_v2(index)
            assert struct.unpack_from("<BH", item) == (2, index)
            parsed = element(index, item[3:])
            assert (parsed.group, parsed.name) == (entry.group, entry.name)
            family = LogType if kind == "log" else ParamType
            layout = formats[family(entry.type_code)]
            probe = bytes(range(0x81, 0x81 + layout.size))
            assert struct.unpack(parsed.pytype, probe) == layout.unpack(probe)
            if kind == "param":
                assert parsed.access == (1 if entry.read_only else 0)
                assert not parsed.is_extended()
        assert toc.item_v2(len(entries)) == b"\x02"
    assert any(entry.read_only for entry in PARAM_TOC_ENTRIES)


def test_toc_crcs_distinct_and_content_sensitive() -> None:
    log, param = Toc("log", LOG_TOC_ENTRIES), Toc("param", PARAM_TOC_ENTRIES)
    check_distinct_crcs(log, param)
    assert log.crc != param.crc
    # Same entries under the other kind, and any change of content, change the CRC.
    assert Toc("log", LOG_TOC_ENTRIES).crc == log.crc
    assert Toc("param", LOG_TOC_ENTRIES[:0]).crc != Toc("log", LOG_TOC_ENTRIES[:0]).crc
    assert Toc("log", LOG_TOC_ENTRIES[:-1]).crc != log.crc
    assert Toc("log", LOG_TOC_ENTRIES[::-1]).crc != log.crc
    with pytest.raises(ValueError, match="collide"):
        check_distinct_crcs(log, log)


# --- params -----------------------------------------------------------------------------------


def test_param_read_write_and_read_only() -> None:
    toc = Toc("param", PARAM_TOC_ENTRIES)
    writes = []
    store = ParamStore(toc, {"ctrlMel.mass": 0.2}, on_write=lambda e, v: writes.append((e, v)))
    mass = toc.index_of("ctrlMel.mass")
    reply = store.read(struct.pack("<H", mass))
    assert struct.unpack("<HBf", reply)[:2] == (mass, 0)
    assert struct.unpack("<HBf", reply)[2] == pytest.approx(0.2)
    controller = toc.index_of("stabilizer.controller")
    echo = store.write(struct.pack("<HB", controller, 2))
    assert echo == struct.pack("<HB", controller, 2)
    assert store.value("stabilizer.controller") == 2
    assert writes[-1][0].full_name == "stabilizer.controller"
    revision = toc.index_of("firmware.revision0")
    before = store.value("firmware.revision0")
    assert store.write(struct.pack("<HI", revision, 1)) is None
    assert store.value("firmware.revision0") == before
    assert store.read(struct.pack("<H", 999)) == struct.pack("<HB", 999, 2)
    with pytest.raises(MalformedPacketError):
        store.write(struct.pack("<H", mass) + b"\x00\x00")  # a float needs 4 bytes


def test_param_set_by_name_uses_cflib_layout(cflib_encoder) -> None:
    toc = Toc("param", PARAM_TOC_ENTRIES)
    store = ParamStore(toc, {"ctrlMel.mass": 0.2})
    param = Param.__new__(Param)  # only set_value_raw's packing is needed
    param.cf = cflib_encoder
    param.set_value_raw("stabilizer.estimator", 0x08, 2)
    reply = store.misc(payload_of(cflib_encoder.last()))
    assert reply == b"\x00stabilizer\x00estimator\x00\x00"
    assert store.value("stabilizer.estimator") == 2
    param.set_value_raw("stabilizer.estimator", 0x06, 2.0)  # wrong type
    assert store.misc(payload_of(cflib_encoder.last()))[-1] == 22  # EINVAL
    param.set_value_raw("nope.nothing", 0x08, 1)
    assert store.misc(payload_of(cflib_encoder.last()))[-1] == 2  # ENOENT
    param.set_value_raw("cpu.flash", 0x09, 1)
    assert store.misc(payload_of(cflib_encoder.last()))[-1] == 13  # EACCES
    assert store.value("cpu.flash") == 1024


# --- log blocks -------------------------------------------------------------------------------


def _create(blocks: LogBlocks, block_id: int, names: list[str], fetch: int | None = None) -> int:
    body = b"".join(
        struct.pack(
            "<BH",
            fetch or blocks.toc.entries[blocks.toc.index_of(n)].type_code,
            blocks.toc.index_of(n),
        )
        for n in names
    )
    reply = blocks.control(bytes((6, block_id)) + body, "client", 0.0)
    assert reply[:2] == bytes((6, block_id))
    return reply[2]


def test_log_block_commands_and_errors() -> None:
    blocks = LogBlocks(Toc("log", LOG_TOC_ENTRIES))
    assert _create(blocks, 1, ["pm.vbat", "stateEstimate.z"]) == 0
    assert _create(blocks, 1, ["pm.vbat"]) == 17  # EEXIST
    too_big = ["stateEstimate.x", "stateEstimate.y", "stateEstimate.z", "stateEstimate.vx",
               "stateEstimate.vy", "stateEstimate.vz", "stateEstimate.roll"]  # fmt: skip
    assert _create(blocks, 2, too_big) == 7  # E2BIG: 28 bytes
    assert 2 not in blocks.blocks
    assert blocks.control(bytes((6, 3, 7, 0xFF, 0x7F)), "client", 0.0) == bytes((6, 3, 2))
    assert blocks.control(bytes((3, 9, 10)), "client", 0.0) == bytes((3, 9, 2))  # ENOENT
    assert blocks.control(bytes((2, 1)), "client", 0.0) == bytes((2, 1, 0))
    assert blocks.control(bytes((2, 1)), "client", 0.0) == bytes((2, 1, 2))
    for block_id in range(16):
        assert _create(blocks, block_id, ["pm.vbat"]) == 0
    assert _create(blocks, 16, ["pm.vbat"]) == 12  # ENOMEM: 16 blocks
    assert blocks.control(b"\x05", "client", 0.0) == bytes((5, 0, 0))
    assert blocks.blocks == {}
    with pytest.raises(MalformedPacketError):
        blocks.control(bytes((6, 1, 7, 0)), "client", 0.0)  # half an element


def test_log_block_schedule_and_data() -> None:
    blocks = LogBlocks(Toc("log", LOG_TOC_ENTRIES))
    assert _create(blocks, 4, ["pm.vbat", "supervisor.info", "stateEstimate.z"]) == 0
    assert _create(blocks, 5, ["stateEstimate.z"], fetch=int(LogType.INT16)) == 0
    assert blocks.control(bytes((3, 4, 2)), "client", 0.0) == bytes((3, 4, 0))  # 20 ms
    assert blocks.control(bytes((3, 5, 0)), "client", 0.0) == bytes((3, 5, 0))  # once
    sent = {4: 0, 5: 0}
    values = {"pm.vbat": 3.75, "supervisor.info": 0x0A, "stateEstimate.z": 0.5}
    for frame in range(1, 121):  # 1 s of 120 Hz polls
        now = frame / 120.0
        for block in blocks.due(now):
            sent[block.block_id] += 1
            data = blocks.data_packet(block, values, int(now * 1000))
            assert data[0] == block.block_id
            assert int.from_bytes(data[1:4], "little") == int(now * 1000)
            if block.block_id == 4:
                vbat, info, z = struct.unpack("<fHf", data[4:])
                assert (vbat, info, z) == (pytest.approx(3.75), 0x0A, 0.5)
            else:
                assert struct.unpack("<h", data[4:]) == (0,)  # 0.5 m as int16: truncated
    assert sent[4] in (49, 50, 51) and sent[5] == 1
    assert blocks.control(bytes((4, 4)), "client", 1.0) == bytes((4, 4, 0))
    assert blocks.due(2.0) == []


def test_log_value_encoding_clamps() -> None:
    assert encode_value(LogType.UINT8, 300.7) == b"\xff"
    assert encode_value(LogType.INT8, -3.9) == struct.pack("<b", -3)
    assert encode_value(LogType.UINT16, float("nan")) == b"\x00\x00"
    assert struct.unpack("<e", encode_value(LogType.FP16, 1e6))[0] == 65504.0


def test_log_block_append() -> None:
    blocks = LogBlocks(Toc("log", LOG_TOC_ENTRIES))
    toc = blocks.toc
    assert _create(blocks, 2, ["pm.vbat"]) == 0
    z = struct.pack("<BH", int(LogType.FLOAT), toc.index_of("stateEstimate.z"))
    assert blocks.control(bytes((7, 2)) + z, "client", 0.0) == bytes((7, 2, 0))
    assert blocks.control(bytes((7, 9)) + z, "client", 0.0) == bytes((7, 9, 2))  # ENOENT
    assert [toc.entries[i].full_name for i, _ in blocks.blocks[2].ops] == [
        "pm.vbat",
        "stateEstimate.z",
    ]
    data = blocks.data_packet(blocks.blocks[2], {"pm.vbat": 3.8, "stateEstimate.z": 0.25}, 5)
    assert struct.unpack("<ff", data[4:]) == (pytest.approx(3.8), 0.25)
    five_floats = z * 5  # 8 + 20 = 28 bytes > 26
    assert blocks.control(bytes((7, 2)) + five_floats, "client", 0.0) == bytes((7, 2, 7))
    assert len(blocks.blocks[2].ops) == 2  # a refused append changes nothing
