"""The simulated lab's NatNet server, read by the unmodified ``motioncapture`` package and by
raw sockets (the NatNet 4.1 layout decoded here independently of the server)."""

from __future__ import annotations

import itertools
import json
import math
import socket
import statistics
import struct
import subprocess
import sys

import pytest

from sim.natnet import NatNetServer
from tests.groundstation.mocap.natnet_lab import (
    RATE_HZ,
    LabServer,
    frame_of,
    free_udp_port,
    pose_at,
    quaternion,
)

# libmotioncapture in a child process: its connect() holds the GIL and would stall the server
# thread of this process. Prints one JSON line per frame: receipt time and the rigid bodies.
CLIENT = r"""
import json, sys, time
import numpy, motioncapture
port, seconds = sys.argv[1], float(sys.argv[2])
mocap = motioncapture.connect("optitrack", {"hostname": "127.0.0.1", "port_command": port})
end = time.perf_counter() + seconds
lines = []
while time.perf_counter() < end:
    mocap.waitForNextFrame()
    t = time.perf_counter()
    bodies = {
        name: [float(v) for v in body.position]
        + [body.rotation.x, body.rotation.y, body.rotation.z, body.rotation.w]
        for name, body in mocap.rigidBodies.items()
    }
    lines.append(json.dumps({"t": t, "bodies": bodies}))
print("\n".join(lines))
"""

F32 = 1e-6  # float32 on the wire


def read_with_motioncapture(port: int, seconds: float) -> list[dict]:
    done = subprocess.run(
        [sys.executable, "-c", CLIENT, str(port), str(seconds)],
        capture_output=True,
        text=True,
        timeout=seconds + 20,
        check=True,
    )
    # libmotioncapture prints "Using unicast from server ..." on stdout itself.
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def box_hidden(station: str, k: int) -> bool:
    return station == "box" and 40 <= k % 120 < 80


@pytest.fixture
def lab_server():
    servers: list[LabServer] = []

    def make(*args, **kwargs) -> LabServer:
        server = LabServer(*args, **kwargs)
        servers.append(server)
        return server

    yield make
    for server in servers:
        server.close()


@pytest.mark.slow
def test_motioncapture_reads_the_published_poses_at_120_hz(lab_server):
    bodies = {"cf1": "cf1", "cf2": "cf2", "box": "box"}
    server = lab_server(bodies, hidden=box_hidden).start()
    frames = read_with_motioncapture(server.command_port, 1.5)
    published = dict(server.published)

    assert len(frames) > 100
    seen_box = hidden_box = 0
    for frame in frames:
        received = frame["bodies"]
        k = frame_of(received["cf1"][0])
        assert k in published
        expected = {station: pose_at(station, k) for station in published[k]}
        if box_hidden("box", k):
            assert "box" not in received  # untracked → absent
            hidden_box += 1
        else:
            seen_box += 1
        assert set(received) == set(expected)
        for station, (position, quat) in expected.items():
            # z-up world in, z-up world out: no axis swapped, quaternion (x, y, z, w) kept.
            assert received[station][:3] == pytest.approx(position, abs=F32)
            assert received[station][3:] == pytest.approx(quat, abs=F32)
    assert seen_box > 20 and hidden_box > 20

    ks = [frame_of(f["bodies"]["cf1"][0]) for f in frames]
    assert ks == sorted(ks) and len(set(ks)) == len(ks)
    # Almost every frame of the span arrives (libmotioncapture keeps only the newest of a burst).
    assert len(ks) >= 0.9 * (ks[-1] - ks[0] + 1)
    times = [f["t"] for f in frames]
    rate = (len(times) - 1) / (times[-1] - times[0])
    assert rate == pytest.approx(RATE_HZ, rel=0.12)
    assert statistics.median(b - a for a, b in itertools.pairwise(times)) == (
        pytest.approx(1 / RATE_HZ, abs=0.002)
    )
    stats = server.stats
    assert stats.clients == (("127.0.0.1", server.data_port),)
    assert stats.connects == 1 and stats.bad_datagrams == 0


def test_a_yawed_body_comes_out_yawed_about_z():
    # Quarter turn about world z: (0, 0, sin 45°, cos 45°) — what a z-up client must read.
    assert quaternion(0, 0, math.pi / 2) == pytest.approx((0, 0, math.sqrt(0.5), math.sqrt(0.5)))
    assert quaternion(0.3, 0, 0) == pytest.approx((math.sin(0.15), 0, 0, math.cos(0.15)))


# --- raw sockets --------------------------------------------------------------------------


def command_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)
    return sock


def request(sock: socket.socket, port: int, message: int, payload: bytes = b"") -> bytes:
    sock.sendto(struct.pack("<HH", message, len(payload)) + payload, ("127.0.0.1", port))
    return sock.recv(65535)


class Reader:
    """Reads a little-endian byte string field by field."""

    def __init__(self, data: bytes) -> None:
        self.data, self.at = data, 0

    def take(self, fmt: str) -> tuple:
        values = struct.unpack_from("<" + fmt, self.data, self.at)
        self.at += struct.calcsize("<" + fmt)
        return values

    def cstring(self) -> str:
        end = self.data.index(b"\0", self.at)
        text = self.data[self.at : end].decode()
        self.at = end + 1
        return text


def parse_frame_41(packet: bytes) -> dict:
    """Decode a NatNet 4.1 frame of data: every section, sizes checked, to the last byte."""
    r = Reader(packet)
    message, size = r.take("HH")
    assert message == 7 and size == len(packet) - 4
    (number,) = r.take("i")
    for _section in ("marker sets", "legacy markers"):
        assert r.take("ii") == (0, 0)
    count, nbytes = r.take("ii")
    assert nbytes == 38 * count
    bodies = {}
    for _ in range(count):
        body_id, x, y, z, qx, qy, qz, qw, error, params = r.take("i3f4ffh")
        bodies[body_id] = ((x, y, z), (qx, qy, qz, qw), error, params)
    for _section in ("skeletons", "assets", "labeled markers", "force plates", "devices"):
        assert r.take("ii") == (0, 0)
    timecode, sub, timestamp, mid, received, transmit, secs, frac, params, eod = r.take(
        "IIdQQQIIhi"
    )
    assert r.at == len(packet)
    assert (timecode, sub, params, eod) == (0, 0, 0, 0)
    assert mid <= received <= transmit
    assert secs + frac / 2**32 == pytest.approx(timestamp, abs=1e-6)  # 4.1 precision timestamp
    return {"number": number, "bodies": bodies, "timestamp": timestamp, "secs": secs}


def test_server_info_and_model_definitions(lab_server):
    bodies = {"cf1": "Quad_A", "cf2": "Quad_B", "box": "Crate"}
    server = lab_server(bodies).start(stream=False)
    with command_socket() as sock:
        info = request(sock, server.command_port, 0)  # NAT_CONNECT, libmotioncapture's empty one
        assert len(info) == 4 + 279
        assert struct.unpack_from("<HH", info) == (1, 279)
        assert info[4:260].rstrip(b"\0") == b"Motive"
        assert tuple(info[260:264]) == (3, 1, 0, 0)
        assert tuple(info[264:268]) == (4, 1, 0, 0)  # NatNet 4.1
        clock_hz, data_port, multicast = struct.unpack_from("<QH?", info, 268)
        assert (clock_hz, data_port, multicast) == (10_000_000, server.data_port, False)

        model = request(sock, server.command_port, 4)  # NAT_REQUEST_MODELDEF
    r = Reader(model)
    assert r.take("HH") == (5, len(model) - 4)
    (count,) = r.take("i")
    described = {}
    for _ in range(count):
        kind, size = r.take("ii")
        start = r.at
        name = r.cstring()
        body_id, parent, ox, oy, oz, markers = r.take("ii3fi")
        assert kind == 1 and r.at - start == size  # 4.1: the description's size in bytes
        assert (parent, ox, oy, oz, markers) == (-1, 0.0, 0.0, 0.0, 0)
        described[name] = body_id
    assert r.at == len(model)
    assert described == {"Quad_A": 1, "Quad_B": 2, "Crate": 3}


def test_frames_go_to_the_data_port_and_the_command_socket(lab_server):
    server = lab_server({"cf1": "Quad_A", "cf2": "Quad_B", "box": "Crate"}).start(stream=False)
    with (
        command_socket() as sock,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as data,
    ):
        # libmotioncapture listens on 0.0.0.0:DataPort; the SDK samples on the command socket.
        data.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        data.bind(("0.0.0.0", server.data_port))
        data.settimeout(2.0)
        request(sock, server.command_port, 0)
        # Before a keep-alive, frames go to the data port only: libmotioncapture reads the
        # first datagram on its command socket after the server info as the model definitions.
        server.publish(6, {"cf1": pose_at("cf1", 6)})
        assert parse_frame_41(data.recv(65535))["number"] == 6
        sock.settimeout(0.2)
        with pytest.raises(TimeoutError):
            sock.recv(65535)
        sock.settimeout(2.0)
        sock.sendto(struct.pack("<HH", 10, 0), ("127.0.0.1", server.command_port))  # keep-alive
        poses = {"cf1": pose_at("cf1", 7), "cf2": pose_at("cf2", 7)}  # the box is lost
        poses["cf2"] = (poses["cf2"][0], (float("nan"), 0.0, 0.0, 1.0))  # and cf2 garbage
        server.publish(7, {**poses, "stranger": pose_at("cf1", 1)})
        on_data, on_command = data.recv(65535), sock.recv(65535)
        assert on_data == on_command
        frame = parse_frame_41(on_data)
        assert frame["number"] == 7
        assert frame["timestamp"] == pytest.approx(7 / RATE_HZ)
        assert set(frame["bodies"]) == {1, 2, 3}
        position, quat, error, params = frame["bodies"][1]
        assert position == pytest.approx(pose_at("cf1", 7)[0], abs=F32)
        assert quat == pytest.approx(pose_at("cf1", 7)[1], abs=F32)
        assert (error, params & 1) == (0.0, 1)  # tracking valid
        assert frame["bodies"][2][3] & 1 == 0  # non-finite pose → not tracked
        assert frame["bodies"][3][3] & 1 == 0  # missing → not tracked

        # NAT_REQUEST_FRAMEOFDATA: the last frame again.
        assert request(sock, server.command_port, 6) == on_data
        echo = request(sock, server.command_port, 12, struct.pack("<Q", 1234))
        assert struct.unpack_from("<HHQ", echo) == (13, 16, 1234)
    assert server.stats.datagrams_sent == 1 + 2


def test_command_socket_clients_lapse_without_keepalive(lab_server):
    now = [100.0]
    server = lab_server(clock=lambda: now[0], client_timeout_s=5.0).start(stream=False)
    with command_socket() as sock:
        request(sock, server.command_port, 0)
        sock.settimeout(0.3)
        now[0] += 4.0
        sock.sendto(struct.pack("<HH", 10, 0), ("127.0.0.1", server.command_port))  # keepalive
        now[0] += 4.0
        server.publish(1, {"cf1": pose_at("cf1", 1)})
        assert parse_frame_41(sock.recv(65535))["number"] == 1
        now[0] += 5.1
        server.publish(2, {"cf1": pose_at("cf1", 2)})
        with pytest.raises(TimeoutError):
            sock.recv(65535)
    stats = server.stats
    # The data-port address (libmotioncapture's, which never sends keep-alives) stays.
    assert stats.clients == (("127.0.0.1", server.data_port),)
    assert stats.datagrams_sent == 2 + 1


GARBAGE = [
    b"",  # empty
    b"\x00",  # shorter than a header
    b"\x04\x00\x10\x00abc",  # declares 16 bytes, carries 3
    b"\xe7\x03\x00\x00",  # unknown message 999
    b"\x07\x00\x00\x00",  # a frame of data: the server's to send, not to receive
    b"\x01\x00\x00\x00",  # server info, likewise
    bytes(range(256)) * 4,
]


def test_garbage_is_counted_and_ignored(lab_server):
    server = lab_server().start(stream=False)
    with command_socket() as sock:
        for junk in GARBAGE:
            sock.sendto(junk, ("127.0.0.1", server.command_port))
        sock.settimeout(0.3)
        with pytest.raises(TimeoutError):
            sock.recv(65535)  # no answer to any of it
        sock.settimeout(2.0)
        # Still serving: a connect with the official Python sample's 271-byte payload.
        payload = b"Ping" + bytes(260) + bytes([0, 4, 2, 0, 0]) + bytes(2)
        info = request(sock, server.command_port, 0, payload)
        assert struct.unpack_from("<HH", info) == (1, 279)
        # A trailing NUL beyond the declared size (the sample's modeldef request) is fine.
        sock.sendto(b"\x04\x00\x00\x00\x00", ("127.0.0.1", server.command_port))
        assert struct.unpack_from("<H", sock.recv(65535)) == (5,)
    stats = server.stats
    assert stats.bad_datagrams == len(GARBAGE)
    assert stats.connects == 1 and stats.requests == 2


def test_sim_lab_frames_stream_as_the_lab_reports_them(build_lab, lab_server):
    from tests.sim.conftest import make_mission

    lab = build_lab(make_mission())
    frames = [lab.step_to_next_frame() for _ in range(3)]
    bodies = {"cf1": "cf1", "cf2": "cf2", "box": "box"}
    server = lab_server(bodies).start(stream=False)
    with command_socket() as sock:
        request(sock, server.command_port, 0)
        sock.sendto(struct.pack("<HH", 10, 0), ("127.0.0.1", server.command_port))  # keep-alive
        for frame in frames:
            server.call_soon(lambda frame=frame: server.server.publish_frame(frame))
            got = parse_frame_41(sock.recv(65535))
            assert got["number"] == frame.index
            assert got["timestamp"] == pytest.approx(frame.time_s)
            for body_id, station in enumerate(bodies, start=1):
                position, quat, _, params = got["bodies"][body_id]
                assert params & 1
                assert position == pytest.approx(frame.poses[station].position, abs=F32)
                assert quat == pytest.approx(frame.poses[station].quaternion_xyzw, abs=F32)


def test_bad_configurations_are_refused():
    with pytest.raises(ValueError, match="differ"):
        NatNetServer({"cf1": "a", "cf2": "a"})
    with pytest.raises(ValueError, match="name"):
        NatNetServer({"cf1": "x" * 300})
    with pytest.raises(ValueError, match="no bodies"):
        NatNetServer({})
    with pytest.raises(ValueError, match="ports"):
        NatNetServer({"cf1": "a"}, data_port=0)
    with pytest.raises(RuntimeError, match="not running"):
        NatNetServer({"cf1": "a"}, data_port=free_udp_port()).publish(0, 0.0, {})
