"""CrazyflieFleet over unmodified cflib against the emulated Crazyflies of a real-time lab.

Every check reads the far side: parameters from the emulator's store, motion from the lab's
ground truth, thrust from the physics, link loss by closing an emulator's socket.
"""

from __future__ import annotations

import asyncio
import math
import socket
import statistics
import sys
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest

from drivers.base import DriverError
from drivers.crazyflie import CrazyflieFleet
from groundstation.mission.schema import VehicleSpec
from groundstation.types import VEHICLES, LinkState, MocapFrame, Pose, Setpoint, vector
from groundstation.vehicles import get_profile
from tests.drivers.conftest import BOOT_MASS_KG, EmulatedLab

pytestmark = pytest.mark.slow

TICK_S = 1.0 / 120.0
GIL_SLACK_MS = 1.0 + 2e3 * sys.getswitchinterval()
"""The worst case allowed for a single call: it never waits on a link, but on this 2-vCPU
machine the real-time lab, cflib's threads and the workers can keep it off the CPU or the GIL
for a moment. Beside a CPU hog the longest calls came to 4.8–5.8 ms with the 5 ms switch
interval, so two intervals; a blocking send would take 10–2000 ms."""


def assert_calls_never_block(calls_ms: np.ndarray) -> None:
    """The driver's calls return at once: typically in tens of µs (the median), and none
    waits longer than :data:`GIL_SLACK_MS` for the GIL.

    Not a high percentile: the emulated lab runs in this process, and beside a CPU hog its
    threads are preempted holding the GIL, so one call in twenty or more waits a millisecond
    or so for it (p95 1.5–2.7 ms, p50 0.04 ms in one such CI run). A driver that waited on
    its radio would show in every call, and the stalled link's in seconds.
    """
    assert np.median(calls_ms) < 0.25
    assert calls_ms.max() < GIL_SLACK_MS


def wait_until(predicate: Callable[[], bool], timeout_s: float, interval_s: float = 0.005) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return predicate()
        time.sleep(interval_s)
    return True


def fleet_for(lab: EmulatedLab, tmp_path, **options) -> CrazyflieFleet:
    specs = tuple(
        VehicleSpec(name=v.name, uri=lab.uri(v.name), profile=v.profile)
        for v in lab.mission.fleet.vehicles
    )
    options.setdefault("toc_cache_dir", tmp_path / "toc")
    return CrazyflieFleet(specs, **options)


@pytest.fixture
def connected(emulated_lab, tmp_path):
    """A fleet connected to the emulated lab; closed after the test."""
    before = set(threading.enumerate())
    fleet = fleet_for(emulated_lab, tmp_path)
    start = time.monotonic()
    asyncio.run(fleet.connect())
    fleet.connect_s = time.monotonic() - start
    yield emulated_lab, fleet
    asyncio.run(fleet.close())
    assert wait_until(lambda: not driver_threads(before), 2.0), driver_threads(before)


def driver_threads(before: set[threading.Thread]) -> list[str]:
    """Threads of the driver or of cflib started since ``before`` and still running.

    (Only those: a cflib client of an earlier test may still be closing its own.)
    """
    names = ("cf-", "ping_thread", "IncomingPacketHandlerThread", "ParamUpdaterThread")
    return [t.name for t in threading.enumerate() if t.name.startswith(names) and t not in before]


def z_of(lab: EmulatedLab) -> dict[str, float]:
    vehicles = lab.truth().vehicles
    return {name: float(vehicles[name].position[2]) for name in VEHICLES}


def mocap_frame(lab: EmulatedLab, index: int) -> MocapFrame:
    truth = lab.truth()
    poses = {
        name: Pose(
            vector(truth.vehicles[name].position), vector(truth.vehicles[name].quaternion_xyzw, 4)
        )
        for name in VEHICLES
    }
    return MocapFrame(index, lab.lab.time_s, poses, lab.lab.time_s)


class Streamer:
    """The station's tick in miniature: setpoints and mocap at 120 Hz, call times recorded."""

    def __init__(self, lab: EmulatedLab, fleet: CrazyflieFleet) -> None:
        self.lab, self.fleet = lab, fleet
        self.call_s: list[float] = []
        self.frames = 0

    def run(self, duration_s: float, setpoints: Callable[[float], dict[str, Setpoint]]) -> None:
        start = time.monotonic()
        while (now := time.monotonic() - start) < duration_s:
            frame = mocap_frame(self.lab, self.frames)
            self.frames += 1
            commands = setpoints(now)
            begin = time.perf_counter()
            self.fleet.send_setpoints(commands)
            self.fleet.forward_mocap(frame)
            self.call_s.append(time.perf_counter() - begin)
            self.fleet.status()
            time.sleep(max(0.0, start + self.frames * TICK_S - time.monotonic()))


def take_off(lab: EmulatedLab, fleet: CrazyflieFleet, height_m: float = 0.5) -> None:
    fleet.arm()
    assert wait_until(lambda: all(s.armed for s in fleet.status().values()), 2.0)
    fleet.takeoff(height_m, 2.0)
    assert wait_until(lambda: min(z_of(lab).values()) > height_m - 0.05, 5.0), z_of(lab)


def test_connect_sets_the_parameters_and_caches_the_tocs(connected, tmp_path):
    lab, fleet = connected
    assert fleet.connect_s < 5.0
    for spec in lab.mission.fleet.vehicles:
        params = lab.call(lambda name=spec.name: lab.emulators[name].params)
        assert lab.call(params.value, "stabilizer.controller") == 2
        assert lab.call(params.value, "stabilizer.estimator") == 2
        assert lab.call(params.value, "commander.enHighLevel") == 1
        mass = lab.call(params.value, "ctrlMel.mass")
        assert mass != pytest.approx(BOOT_MASS_KG)
        assert mass == pytest.approx(get_profile(spec.profile).mass_kg, rel=1e-6)
    assert sorted(p.name for p in (tmp_path / "toc").glob("*.json"))  # TOCs were cached
    items = lab.call(lambda: dict(lab.emulators["cf1"].stats.toc_requests))
    asyncio.run(fleet.close())
    again = fleet_for(lab, tmp_path)
    start = time.monotonic()
    asyncio.run(again.connect())
    reconnect_s = time.monotonic() - start
    after = lab.call(lambda: dict(lab.emulators["cf1"].stats.toc_requests))
    asyncio.run(again.close())
    assert after["log_item"] == items["log_item"] and after["param_item"] == items["param_item"]
    assert after["log_info"] == items["log_info"] + 1
    print(
        f"connect {fleet.connect_s * 1e3:.0f} ms, "
        f"reconnect with cached TOCs {reconnect_s * 1e3:.0f} ms"
    )


def test_estimators_settle_on_forwarded_mocap_and_a_reset_unsettles_them(connected):
    lab, fleet = connected

    def ready() -> set[bool]:
        return {s.estimator_ready for s in fleet.status().values()}

    def variance(name: str) -> float:
        return lab.call(lambda: lab.emulators[name].telemetry()["kalman.varPX"])

    assert ready() == {False}  # booted without mocap
    Streamer(lab, fleet).run(1.0, lambda _t: {})
    assert ready() == {True}
    fleet.reset_estimators()
    assert ready() == {False}
    time.sleep(0.5)  # no mocap: the filters stay at their reset uncertainty
    assert ready() == {False}
    assert min(variance(name) for name in VEHICLES) >= 1.0
    Streamer(lab, fleet).run(1.0, lambda _t: {})
    assert ready() == {True}


def test_status_on_the_ground(connected):
    lab, fleet = connected
    statuses = fleet.status()
    battery = lab.call(lambda: lab.emulators["cf1"].telemetry()["pm.vbat"])
    for status in statuses.values():
        assert status.link is LinkState.CONNECTED and status.link_quality == 1.0
        assert not status.armed and not status.flying and not status.locked  # crazybolt: arm
        assert status.battery_v == pytest.approx(battery, abs=0.01)
        assert status.thrust_n == 0.0
        assert status.extra["telemetry_age_s"] < 0.3


def test_takeoff_stream_and_land(connected):
    lab, fleet = connected
    take_off(lab, fleet, 0.5)
    statuses = fleet.status()
    assert all(s.armed and s.flying for s in statuses.values())
    hover = {"cf1": np.array([-0.3, 0.0, 0.5]), "cf2": np.array([0.3, 0.0, 0.5])}
    goal = {"cf1": np.array([-0.35, 0.1, 0.8]), "cf2": np.array([0.35, 0.1, 0.8])}

    def setpoints(t: float) -> dict[str, Setpoint]:
        s = min(t / 2.0, 1.0)
        return {
            name: Setpoint(vector(hover[name] + s * (goal[name] - hover[name])))
            for name in VEHICLES
        }

    streamer = Streamer(lab, fleet)
    streamer.run(3.5, setpoints)
    truth = lab.truth()
    for name in VEHICLES:
        error = np.linalg.norm(truth.vehicles[name].position - goal[name])
        assert error < 0.05, f"{name} is {error:.3f} m from its goal"
    # Thrust in newtons, as the physics has it.
    samples = {name: [] for name in VEHICLES}
    for _ in range(20):
        statuses, truth = fleet.status(), lab.truth()
        for name in VEHICLES:
            samples[name].append(statuses[name].thrust_n / truth.vehicles[name].thrust_n - 1.0)
        time.sleep(0.05)
    for name in VEHICLES:
        assert abs(statistics.median(samples[name])) < 0.03, samples[name]
    # The mocap reached the onboard side.
    pose = lab.call(lambda: lab.emulators["cf1"].last_external_pose)
    assert pose is not None
    assert np.linalg.norm(np.array(pose.position) - truth.vehicles["cf1"].position) < 0.05
    fleet.land(2.0)
    assert wait_until(lambda: max(z_of(lab).values()) < 0.05, 5.0), z_of(lab)
    assert wait_until(lambda: not any(s.flying for s in fleet.status().values()), 3.0)
    calls = np.array(streamer.call_s) * 1e3
    print(
        f"send_setpoints+forward_mocap: p50 {np.percentile(calls, 50):.3f} ms, "
        f"p99 {np.percentile(calls, 99):.3f} ms, max {calls.max():.3f} ms over {calls.size}"
    )
    assert_calls_never_block(calls)


def test_emergency_stop_stops_the_motors(connected):
    lab, fleet = connected
    take_off(lab, fleet, 0.5)
    fleet.emergency_stop()
    assert wait_until(lambda: all(s.locked for s in fleet.status().values()), 1.0)
    truth = lab.truth()
    assert all(truth.vehicles[name].thrust_n == 0.0 for name in VEHICLES)
    assert wait_until(lambda: max(z_of(lab).values()) < 0.1, 2.0)
    takeoffs = lab.call(lambda: lab.emulators["cf1"].stats.setpoints["hl_takeoff"])
    fleet.takeoff(0.5, 2.0)  # dropped by the driver: nothing follows an emergency stop
    time.sleep(0.3)
    assert lab.call(lambda: lab.emulators["cf1"].stats.setpoints["hl_takeoff"]) == takeoffs
    assert max(z_of(lab).values()) < 0.1


def test_closing_one_emulator_loses_that_vehicle_only(connected):
    lab, fleet = connected
    take_off(lab, fleet, 0.5)
    assert fleet.status()["cf1"].link is LinkState.CONNECTED
    closed_at = lab.call(lambda: (lab.emulators["cf1"].close(), time.monotonic())[1])
    assert wait_until(lambda: fleet.status()["cf1"].link is LinkState.LOST, 2.0, 0.001)
    latency_s = time.monotonic() - closed_at
    print(f"LOST after {latency_s * 1e3:.0f} ms ({fleet.vehicle('cf1').lost_reason})")
    assert latency_s < 0.5
    time.sleep(0.5)
    statuses = fleet.status()
    assert statuses["cf1"].link is LinkState.LOST
    assert statuses["cf2"].link is LinkState.CONNECTED and statuses["cf2"].flying
    fleet.land(2.0)  # what the station does: cf2 still obeys
    assert wait_until(lambda: z_of(lab)["cf2"] < 0.05, 5.0), z_of(lab)


def test_a_silent_vehicle_is_lost_by_the_telemetry_watchdog(connected):
    lab, fleet = connected
    last_packet_s = lab.silence("cf2")
    assert wait_until(lambda: fleet.status()["cf2"].link is LinkState.LOST, 2.0, 0.001)
    latency_s = time.monotonic() - last_packet_s
    print(f"silent cf2 LOST after {latency_s * 1e3:.0f} ms ({fleet.vehicle('cf2').lost_reason})")
    assert 0.4 <= latency_s < 0.5  # 0.4 s of silence, then the next check of the watchdog
    assert "no telemetry" in fleet.vehicle("cf2").lost_reason
    assert fleet.status()["cf1"].link is LinkState.CONNECTED


def free_udp_port(bound: list[socket.socket] | None = None) -> int:
    """A UDP port nobody listens on; with ``bound``, one held open but never answering."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    if bound is None:
        sock.close()
    else:
        bound.append(sock)
    return port


@pytest.mark.parametrize("silent", [False, True], ids=["refused", "silent"])
def test_connect_to_a_dead_port_fails_within_the_timeout(tmp_path, silent):
    bound: list[socket.socket] = []
    port = free_udp_port(bound if silent else None)
    specs = (
        VehicleSpec(name="cf1", uri=f"udp://127.0.0.1:{port}"),
        VehicleSpec(name="cf2", uri=f"udp://127.0.0.1:{free_udp_port(bound if silent else None)}"),
    )
    fleet = CrazyflieFleet(specs, connect_timeout_s=2.0, toc_cache_dir=tmp_path)
    start = time.monotonic()
    try:
        with pytest.raises(DriverError) as failed:
            asyncio.run(fleet.connect())
    finally:
        for sock in bound:
            sock.close()
    elapsed = time.monotonic() - start
    message = str(failed.value)
    print(f"{'silent' if silent else 'refused'}: {elapsed:.2f} s: {message}")
    assert elapsed < 2.5
    assert "\n" not in message and f"cf1 (udp://127.0.0.1:{port})" in message
    assert ("no answer" if silent else "Connection refused") in message
    assert {s.link for s in fleet.status().values()} == {LinkState.CLOSED}


def test_one_silent_vehicle_fails_the_connect_and_the_other_is_closed(emulated_lab, tmp_path):
    bound: list[socket.socket] = []
    dead = f"udp://127.0.0.1:{free_udp_port(bound)}"
    specs = (
        VehicleSpec(name="cf1", uri=emulated_lab.uri("cf1"), profile="crazybolt"),
        VehicleSpec(name="cf2", uri=dead, profile="crazybolt"),
    )
    before = set(threading.enumerate())
    # Long enough for the live vehicle's TOC download on a loaded machine: the point is the
    # silent one, named alone, at the deadline.
    timeout_s = 4.0
    fleet = CrazyflieFleet(specs, connect_timeout_s=timeout_s, toc_cache_dir=tmp_path)
    start = time.monotonic()
    try:
        with pytest.raises(DriverError) as failed:
            asyncio.run(fleet.connect())
        elapsed = time.monotonic() - start
    finally:
        for sock in bound:
            sock.close()
    assert timeout_s <= elapsed < timeout_s + 0.3
    assert str(failed.value) == f"cf2 ({dead}): no answer (connection timed out)"
    assert wait_until(lambda: not driver_threads(before), 3.0), driver_threads(before)


def test_setpoint_calls_stay_fast_while_a_link_is_stalled(connected):
    lab, fleet = connected
    link = fleet.vehicle("cf1")._cf.link
    release = threading.Event()
    original = link.send_packet

    def blocking_send(packet):  # a radio whose queue is full: cflib's send waits
        release.wait(3.0)
        original(packet)

    before = lab.call(lambda: lab.emulators["cf2"].stats.setpoints["full_state"])
    link.send_packet = blocking_send
    try:
        streamer = Streamer(lab, fleet)
        streamer.run(1.0, lambda t: {name: Setpoint(vector((0.0, 0.0, 0.0))) for name in VEHICLES})
    finally:
        release.set()
        link.send_packet = original
    after = lab.call(lambda: lab.emulators["cf2"].stats.setpoints["full_state"])
    calls = np.array(streamer.call_s) * 1e3
    print(f"stalled cf1: call p50 {np.median(calls):.3f} ms, max {calls.max():.3f} ms")
    assert_calls_never_block(calls)
    assert after - before > 0.8 * streamer.frames  # cf2's link kept streaming
    assert fleet.status()["cf1"].extra["setpoints_overwritten"] > 50
    assert not math.isnan(fleet.status()["cf2"].battery_v)
