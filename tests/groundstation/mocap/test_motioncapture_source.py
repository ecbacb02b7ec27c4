"""MotionCaptureSource: libmotioncapture in a worker process, read by the station's loop.

Against the simulated lab's NatNet server (in a thread of this process: the source's worker is a
child process, so libmotioncapture's GIL-holding connect cannot stall it), fake NatNet servers,
absent servers, and a scripted stand-in for the worker.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import math
import os
import signal
import socket
import statistics
import struct
import sys
import threading
import time
from collections.abc import Awaitable

import pytest

from groundstation.mission.schema import MocapSpec
from groundstation.mocap.motioncapture_source import MocapError, MotionCaptureSource
from sim.natnet import NatNetServer
from tests.groundstation.mocap.natnet_lab import (
    RATE_HZ,
    LabServer,
    frame_of,
    free_udp_port,
    pose_at,
)

RENAMED = {"cf1": "Quad_A", "cf2": "Quad_B", "box": "Crate"}
PERIOD = 1 / RATE_HZ


@pytest.fixture
def lab_server():
    servers: list[LabServer] = []

    def make(*args, **kwargs) -> LabServer:
        server = LabServer(*args, **kwargs)
        servers.append(server)
        return server.start()

    yield make
    for server in servers:
        server.close()


def source_for(port: int, **kwargs) -> MotionCaptureSource:
    return MotionCaptureSource("optitrack", f"127.0.0.1:{port}", RENAMED, RATE_HZ, **kwargs)


TICK_S = 0.01


async def with_ticker(awaitable: Awaitable, period_s: float = TICK_S) -> tuple[list[float], object]:
    """Await ``awaitable`` while a task ticks every ``period_s``: (the gaps between ticks, s;
    the result or the error)."""
    gaps: list[float] = []
    running = True

    async def tick() -> None:
        last = time.perf_counter()
        while running:
            await asyncio.sleep(period_s)
            now = time.perf_counter()
            gaps.append(now - last)
            last = now

    ticker = asyncio.create_task(tick())
    await asyncio.sleep(0)
    try:
        outcome: object = await awaitable
    except MocapError as error:
        outcome = error
    finally:
        running = False
        await ticker
    return gaps, outcome


def kept_ticking(gaps: list[float], waited_s: float) -> bool:
    """Whether the loop went on ticking through a wait of ``waited_s``: a loop frozen by the
    wait (a blocking call holding the GIL in this process) shows one gap as long as the wait.
    Shorter stalls are the machine's scheduling (a second process hogging one of two cores
    stalls the loop by up to ~0.1 s), not the source's."""
    return max(gaps) < waited_s / 2 and len(gaps) >= waited_s / TICK_S / 4


def box_hidden(station: str, k: int) -> bool:
    return station == "box" and 60 <= k % 120 < 90


@pytest.mark.slow
def test_frames_come_keyed_by_station_name_at_the_mocap_rate(lab_server):
    server = lab_server(RENAMED, hidden=box_hidden)

    async def run():
        source = source_for(server.command_port)
        await source.start()
        try:
            frames = [await source.next_frame() for _ in range(150)]
            return frames, source.rate_hz_measured, source.missed_frames
        finally:
            await source.close()

    frames, rate, missed = asyncio.run(run())
    published = dict(server.published)
    hidden = 0
    for frame in frames:
        k = frame_of(float(frame.poses["cf1"].position[0]))
        expected = published[k]
        assert set(frame.poses) == set(expected)  # station names, not the mocap's
        hidden += "box" not in frame.poses
        for station, (position, quat) in expected.items():
            pose = frame.poses[station]
            assert pose.position == pytest.approx(position, abs=1e-6)
            assert pose.quaternion_xyzw == pytest.approx(quat, abs=1e-6)
    assert hidden > 10
    times = [f.time_s for f in frames]
    steps = [b - a for a, b in itertools.pairwise(times)]
    assert min(steps) > 0
    assert statistics.median(steps) == pytest.approx(PERIOD, abs=0.002)
    assert all(f.received_s >= f.time_s for f in frames)
    indices = [f.index for f in frames]
    assert indices[0] == 0 and indices == sorted(set(indices))
    ks = [frame_of(float(f.poses["cf1"].position[0])) for f in frames]
    assert abs((indices[-1] - indices[0]) - (ks[-1] - ks[0])) <= 3  # index ~ frame number
    assert rate == pytest.approx(RATE_HZ, rel=0.12)
    assert missed <= 15


@pytest.mark.slow
def test_the_loop_keeps_ticking_while_the_source_starts(lab_server):
    server = lab_server(RENAMED)

    async def run():
        source = source_for(server.command_port)
        started = time.perf_counter()
        gaps, outcome = await with_ticker(source.start())
        took = time.perf_counter() - started
        frame = await source.next_frame()
        await source.close()
        return gaps, outcome, took, frame

    gaps, outcome, took, frame = asyncio.run(run())
    assert outcome is None and set(frame.poses) == {"cf1", "cf2", "box"}
    assert took > 0.05  # a process started, imported libmotioncapture and connected
    assert kept_ticking(gaps, took), (took, max(gaps), len(gaps))


def server_info(version: tuple[int, int, int, int], data_port: int) -> bytes:
    payload = b"Motive".ljust(256, b"\0") + bytes((3, 1, 0, 0)) + bytes(version)
    payload += struct.pack("<QH?", 10_000_000, data_port, False) + bytes(4)
    return struct.pack("<HH", 1, len(payload)) + payload


class FakeNatNet:
    """Answers the first ``answers`` NAT_CONNECTs with server info, then nothing at all."""

    def __init__(self, version: tuple[int, int, int, int] = (4, 1, 0, 0), answers: int = 1):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.connects = 0
        self._info = server_info(version, free_udp_port())
        self._answers = answers
        self._running = True
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while self._running:
            try:
                data, address = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            if data[:2] == b"\0\0":
                self.connects += 1
                if self.connects <= self._answers:
                    self.sock.sendto(self._info, address)

    def close(self) -> None:
        self._running = False
        self._thread.join(2.0)
        self.sock.close()


@pytest.fixture
def fake_natnet():
    fakes: list[FakeNatNet] = []

    def make(**kwargs) -> FakeNatNet:
        fakes.append(FakeNatNet(**kwargs))
        return fakes[-1]

    yield make
    for fake in fakes:
        fake.close()


def process_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.slow
def test_a_connect_that_hangs_times_out_without_freezing_the_loop(fake_natnet):
    # The probe gets its answer; libmotioncapture's own NAT_CONNECT does not, and its connect()
    # then blocks for ever holding the GIL — of the worker process only.
    fake = fake_natnet(answers=1)

    async def run():
        source = source_for(fake.port, connect_timeout_s=1.5)
        started = time.perf_counter()
        gaps, outcome = await with_ticker(source.start())
        return gaps, outcome, time.perf_counter() - started, source.worker_pid

    gaps, error, took, pid = asyncio.run(run())
    assert isinstance(error, MocapError)
    assert str(error) == f"optitrack at 127.0.0.1:{fake.port}: no answer within 1.5 s"
    assert 1.4 < took < 2.5
    assert kept_ticking(gaps, took), (took, max(gaps), len(gaps))
    assert fake.connects == 2  # the probe's and the worker's
    assert pid is not None and process_gone(pid)


def test_absent_servers_fail_fast_with_one_line():
    port = free_udp_port()

    async def error_of(kind: str) -> tuple[str, float]:
        source = MotionCaptureSource(kind, f"127.0.0.1:{port}", RENAMED, connect_timeout_s=3.0)
        started = time.perf_counter()
        with pytest.raises(MocapError) as caught:
            await source.start()
        return str(caught.value), time.perf_counter() - started

    for kind, words in [
        ("optitrack", "connection refused (no NatNet server running?)"),
        ("vicon", f"connection refused on TCP port {port}"),
        ("qualisys", f"connection refused on TCP port {port}"),
    ]:
        message, took = asyncio.run(error_of(kind))
        assert message == f"{kind} at 127.0.0.1:{port}: {words}"
        assert "\n" not in message
        assert took < 1.0


def test_a_silent_port_times_out(fake_natnet):
    fake = fake_natnet(answers=0)

    async def run():
        source = source_for(fake.port, connect_timeout_s=0.8)
        started = time.perf_counter()
        with pytest.raises(MocapError) as caught:
            await source.start()
        return str(caught.value), time.perf_counter() - started

    message, took = asyncio.run(run())
    assert message == f"optitrack at 127.0.0.1:{fake.port}: no NatNet server answered within 0.8 s"
    assert 0.75 < took < 1.5
    assert fake.connects >= 2  # resent while waiting


def test_natnet_4_2_is_refused_before_libmotioncapture_misreads_it(fake_natnet):
    fake = fake_natnet(version=(4, 2, 0, 0), answers=5)

    async def run():
        with pytest.raises(MocapError, match=r"Motive streams NatNet 4\.2\.0\.0, which"):
            await source_for(fake.port, connect_timeout_s=2.0).start()

    asyncio.run(run())
    assert fake.connects == 1  # the probe's: no worker was started


class RacyNatNet:
    """A NatNet server that sends a frame to the worker's command socket before the model
    definitions (the first time), then streams to the data port at 120 Hz."""

    def __init__(self) -> None:
        # Never started: it only packs packets, as the simulated lab's server makes them.
        self.packer = NatNetServer(RENAMED, data_port=free_udp_port())
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.001)
        self.port = self.sock.getsockname()[1]
        self.connects = 0
        self._running = True
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _frame(self, k: int) -> bytes:
        poses = {s: pose_at(s, k) for s in RENAMED}
        return self.packer._frame_packet(k, k / RATE_HZ, poses)

    def _serve(self) -> None:
        k, due = 0, time.perf_counter()
        while self._running:
            try:
                data, address = self.sock.recvfrom(65535)
            except TimeoutError:
                data = b""
            if data[:2] == b"\0\0":
                self.connects += 1
                self.sock.sendto(self.packer._server_info(), address)
                if self.connects == 2:  # the worker's first connect (after the probe's)
                    self.sock.sendto(self._frame(0), address)
            elif data[:2] == b"\x04\0":
                self.sock.sendto(self.packer._model_definitions(), address)
            if time.perf_counter() >= due:
                k, due = k + 1, due + PERIOD
                self.sock.sendto(self._frame(k), ("127.0.0.1", self.packer.data_port))

    def close(self) -> None:
        self._running = False
        self._thread.join(2.0)
        self.sock.close()


@pytest.mark.slow
def test_nameless_bodies_make_the_worker_connect_again(caplog):
    fake = RacyNatNet()

    async def run():
        source = source_for(fake.port)
        await source.start()
        try:
            return await source.next_frame()
        finally:
            await source.close()

    try:
        with caplog.at_level(logging.WARNING):
            frame = asyncio.run(run())
    finally:
        fake.close()
    assert set(frame.poses) == {"cf1", "cf2", "box"}
    k = frame_of(float(frame.poses["cf1"].position[0]))
    assert frame.poses["box"].position == pytest.approx(pose_at("box", k)[0], abs=1e-6)
    assert fake.connects == 3  # probe, the connect that missed the names, the one again
    assert "rigid bodies without names: connecting again (1)" in caplog.text


@pytest.mark.slow
def test_a_server_that_sends_no_frames(lab_server):
    server = lab_server(RENAMED, publishing=False)

    async def run():
        with pytest.raises(MocapError) as caught:
            await source_for(server.command_port, connect_timeout_s=1.0).start()
        return str(caught.value)

    message = asyncio.run(run())
    assert message == (
        f"optitrack at 127.0.0.1:{server.command_port}: connected, but no frames within 1 s"
        " (is it streaming to this host?)"
    )


@pytest.mark.slow
def test_vrpn_without_a_server_finds_no_bodies():
    async def run():
        source = MotionCaptureSource(
            "vrpn", f"127.0.0.1:{free_udp_port()}", RENAMED, connect_timeout_s=2.0
        )
        with pytest.raises(MocapError) as caught:
            await source.start()
        return str(caught.value)

    message = asyncio.run(run())
    assert message.startswith("vrpn at 127.0.0.1:") and "no rigid bodies within 2 s" in message


async def frames_until(source, condition, timeout_s: float) -> list:
    frames = []
    async with asyncio.timeout(timeout_s):
        while True:
            frames.append(await source.next_frame())
            if condition(frames[-1]):
                return frames


@pytest.mark.slow
def test_a_lost_stream_gives_pose_less_frames_until_it_comes_back(lab_server):
    server = lab_server(RENAMED)

    async def run():
        source = source_for(server.command_port)
        await source.start()
        try:
            for _ in range(30):
                assert (await source.next_frame()).poses
            missed_before = source.missed_frames
            server.pause()
            paused = time.perf_counter()
            await frames_until(source, lambda f: not f.poses, 1.0)
            lost_after = time.perf_counter() - paused
            lost_at = time.perf_counter()
            assert source.lost and "no frames for" in source.error
            assert source.error.startswith(f"optitrack at 127.0.0.1:{server.command_port}: ")
            lost = [await source.next_frame() for _ in range(12)]
            assert all(not f.poses for f in lost)
            assert lost[0].time_s == pytest.approx(lost_at, abs=0.02)  # now, on the clock
            steps = [b.time_s - a.time_s for a, b in itertools.pairwise(lost)]
            assert statistics.median(steps) == pytest.approx(PERIOD, abs=0.002)
            assert [f.index for f in lost] == sorted({f.index for f in lost})

            server.resume()
            back = await frames_until(source, lambda f: bool(f.poses), 1.0)
            assert not source.lost and source.error is None
            assert set(back[-1].poses) == {"cf1", "cf2", "box"}
            assert source.missed_frames - missed_before >= 10  # the silent stretch

            server.stop_server()
            stopped = time.perf_counter()
            await frames_until(source, lambda f: not f.poses, 1.0)
            return lost_after, time.perf_counter() - stopped, source.lost
        finally:
            await source.close()

    lost_after, stopped_after, lost = asyncio.run(run())
    assert 0.04 < lost_after < 0.15  # lost_after_s = 0.05 s at 120 Hz
    assert stopped_after < 0.15 and lost


@pytest.mark.slow
def test_a_dead_worker_gives_pose_less_frames_and_says_why(lab_server):
    server = lab_server(RENAMED)

    async def run():
        source = source_for(server.command_port)
        await source.start()
        try:
            assert (await source.next_frame()).poses
            os.kill(source.worker_pid, signal.SIGKILL)
            killed = time.perf_counter()
            await frames_until(source, lambda f: not f.poses, 1.0)
            took = time.perf_counter() - killed
            later = [await source.next_frame() for _ in range(5)]
            return took, source.error, later
        finally:
            await source.close()

    took, error, later = asyncio.run(run())
    assert took < 0.15
    assert error.startswith(f"optitrack at 127.0.0.1:{server.command_port}: mocap worker exited")
    assert "status -9" in error
    assert all(not f.poses for f in later)


# A stand-in for the worker (run as the "interpreter"): a scripted stream of messages.
SCRIPTED_WORKER = r"""
import json, sys, time
start = time.perf_counter()

def send(message):
    print(json.dumps(message), flush=True)

def frame(at, k, **bodies):
    while time.perf_counter() < start + at:
        time.sleep(0.0005)
    poses = {"Quad_A": [0.5 + 0.001 * k, 0, 1, 0, 0, 0, 1], "Quad_B": [k, 0, 0, 0, 0, 0, 2],
             "Other": [9] * 7}
    poses.update(bodies)
    message = {"t": start + at, "b": poses}
    if k == 0:
        message["n"] = ["Other", "Quad_A", "Quad_B"]
    send(message)

send({"ready": True})
frame(0.0, 0)
for k in range(1, 11):
    frame(0.2 + k / 120, k)
print("not json", flush=True)
print("[1, 2]", flush=True)
frame(0.2 + 15 / 120, 15)  # 11-14 never came
frame(0.2 + 16 / 120, 16, Quad_A=[float("nan")] * 7)
time.sleep(0.4)
sys.stderr.write("about to fail\n")
send({"error": "boom"})
sys.exit(2)
"""


@pytest.mark.slow
def test_frame_bookkeeping_with_a_scripted_worker(tmp_path):
    fake = tmp_path / "fake-python"
    fake.write_text(f"#!{sys.executable}\n{SCRIPTED_WORKER}")
    fake.chmod(0o755)

    async def run():
        source = source_for(1, python=str(fake))
        source._probe_and_configure = _no_probe  # type: ignore[method-assign]
        await source.start()
        try:
            assert source.available_bodies == ("Other", "Quad_A", "Quad_B")
            first = await source.next_frame()
            await asyncio.sleep(0.5)  # the station is busy: frames 1-10, 15, 16 queue up
            newest = await source.next_frame()
            counts = source.skipped_frames, source.stream_gaps, source.missed_frames
            lost = await frames_until(source, lambda f: "worker exited" in source.error, 3.0)
            return first, newest, counts, lost, source.error
        finally:
            await source.close()

    first, newest, counts, lost, error = asyncio.run(run())
    assert first.index == 0 and set(first.poses) == {"cf1", "cf2"}  # "Other" is not ours
    assert first.poses["cf1"].position == pytest.approx((0.5, 0, 1))
    # The newest frame, 16: its NaN pose of cf1 dropped, cf2's quaternion normalised.
    assert set(newest.poses) == {"cf2"}
    assert newest.poses["cf2"].position == pytest.approx((16, 0, 0))
    assert newest.poses["cf2"].quaternion_xyzw == pytest.approx((0, 0, 0, 1))
    assert newest.time_s - first.time_s == pytest.approx(0.2 + 16 / 120, abs=1e-4)
    assert newest.index == 40  # 0.2 s + 16 frames at 120 Hz
    # 11 frames skipped while busy; gaps of 24 (0.2 s pause) and 4 (frames 11-14) frames.
    assert counts == (11, 28, 39)
    assert all(not f.poses for f in lost)
    assert error == "optitrack at 127.0.0.1:1: mocap worker exited (status 2): boom"
    times = [f.time_s for f in [newest, *lost]]
    assert all(b > a for a, b in itertools.pairwise(times))
    assert statistics.median(b - a for a, b in itertools.pairwise(times)) == (
        pytest.approx(PERIOD, abs=0.002)
    )


async def _no_probe(deadline: float) -> dict[str, str]:
    return {}


def test_from_the_missions_mocap_section():
    spec = MocapSpec(kind="optitrack", host="10.0.0.5", rate_hz=100, bodies=RENAMED)
    source = MotionCaptureSource.from_spec(spec, connect_timeout_s=2.0)
    assert (source.kind, source.host, source.rate_hz) == ("optitrack", "10.0.0.5", 100)
    assert source.bodies == RENAMED and source.connect_timeout_s == 2.0
    assert source.lost_after_s == pytest.approx(0.05)
    assert MotionCaptureSource("vrpn", "h", RENAMED, 20.0).lost_after_s == pytest.approx(0.15)
    with pytest.raises(ValueError, match="not read by libmotioncapture"):
        MotionCaptureSource.from_spec(MocapSpec())
    with pytest.raises(ValueError, match="unknown mocap kind"):
        MotionCaptureSource("nokov", "h", RENAMED)
    with pytest.raises(ValueError, match="distinct"):
        MotionCaptureSource("vicon", "h", {"cf1": "A", "cf2": "A"})
    assert math.isclose(source.rate_hz_measured, 0.0)
