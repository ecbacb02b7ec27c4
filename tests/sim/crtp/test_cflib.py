"""Unmodified cflib 0.1.34 against the emulated quads, with the lab running in real time."""

from __future__ import annotations

import random
import socket
import statistics
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from cflib.crazyflie.log import LogConfig

from sim.crtp.packets import Port, encode
from tests.sim.crtp.conftest import LabHarness, wait_until

pytestmark = pytest.mark.slow


def position(harness: LabHarness, name: str) -> np.ndarray:
    return harness.truth().vehicles[name].position


def test_connect_params_and_log(harness: LabHarness, connect) -> None:
    scf = connect(harness.uri("cf1"))
    cf = scf.cf
    emulator = harness.emulators["cf1"]
    assert cf.platform.get_protocol_version() == 12

    # Both TOCs downloaded in full, and every parameter value read.
    log_names = {f"{g}.{n}" for g, names in cf.log.toc.toc.items() for n in names}
    param_names = {f"{g}.{n}" for g, names in cf.param.toc.toc.items() for n in names}
    assert log_names == {e.full_name for e in emulator.log_toc.entries}
    assert param_names == {e.full_name for e in emulator.param_toc.entries}
    for name in param_names:
        wire = float(cf.param.get_value(name))
        assert wire == pytest.approx(harness.call(emulator.params.value, name), rel=1e-6)
    assert float(cf.param.get_value("ctrlMel.mass")) == pytest.approx(0.13, rel=1e-6)

    # What the ground-station driver sets: written, echoed, stored.
    for name, value in (
        ("stabilizer.controller", 2),
        ("stabilizer.estimator", 2),
        ("commander.enHighLevel", 1),
        ("ctrlMel.mass", 0.0425),
        ("locSrv.extPosStdDev", 1e-3),
    ):
        assert float(cf.param.get_value(name)) != pytest.approx(value)
        cf.param.set_value(name, value)
        assert wait_until(
            lambda n=name, v=value: float(cf.param.get_value(n)) == pytest.approx(v), 2.0
        )
        assert harness.call(emulator.params.value, name) == pytest.approx(value, rel=1e-6)
    with pytest.raises(AttributeError, match="read-only"):
        cf.param.set_value("cpu.flash", 1)

    # A 50 Hz block of battery and height, and the 10 Hz latency pings.
    latencies: list[float] = []
    cf.link_statistics.latency_updated.add_callback(latencies.append)
    samples: list[tuple[float, int, dict]] = []
    config = LogConfig("status", period_in_ms=20)
    config.add_variable("pm.vbat")
    config.add_variable("stateEstimate.z")
    config.data_received_cb.add_callback(
        lambda ts, data, _: samples.append((time.monotonic(), ts, data))
    )
    cf.log.add_config(config)
    config.start()
    time.sleep(2.5)
    truth_z = float(position(harness, "cf1")[2])
    config.stop()
    # The rate on the emulator's (simulated) clock, from the packets' ms timestamps, is exact;
    # on the wall clock it is as good as the host keeps real time.
    ticks = [ts for _, ts, _ in samples]
    assert (len(ticks) - 1) / ((ticks[-1] - ticks[0]) / 1000.0) == pytest.approx(50.0, rel=0.03)
    assert statistics.median(np.diff(ticks)) == pytest.approx(20, abs=9)
    arrivals = [t for t, _, _ in samples]
    window = [t for t in arrivals if t >= arrivals[0] + 0.5]
    assert (len(window) - 1) / (window[-1] - window[0]) == pytest.approx(50.0, rel=0.15)
    assert samples[-1][2]["stateEstimate.z"] == pytest.approx(truth_z, abs=1e-3)
    vbat = [data["pm.vbat"] for _, _, data in samples]
    assert all(3.6 <= v <= 3.9 for v in vbat) and vbat[-1] <= vbat[0]
    assert len(latencies) >= 10 and 0.0 < latencies[-1] < 200.0
    stats = harness.call(lambda: emulator.stats)
    assert stats.ignored == 0 and stats.internal_errors == 0 and stats.echo_replies >= 10


def test_flight_high_level_and_full_state(harness: LabHarness, connect) -> None:
    cf = connect(harness.uri("cf1")).cf
    emulator = harness.emulators["cf1"]
    vehicle = harness.lab.vehicle("cf1")

    with pytest.warns(DeprecationWarning):
        cf.platform.send_arming_request(True)
    assert wait_until(lambda: harness.call(lambda: vehicle.status.armed), 1.0)
    assert cf.supervisor.is_armed and cf.supervisor.can_fly

    cf.high_level_commander.takeoff(0.5, 2.0)
    assert wait_until(lambda: abs(position(harness, "cf1")[2] - 0.5) < 0.03, 4.0)
    assert cf.supervisor.is_flying

    # Stream full-state setpoints at 50 Hz: a 2 s ramp to the goal, then 1 s holding it.
    start = position(harness, "cf1").copy()
    goal = start + np.array([0.0, 0.25, 0.15])
    sent = 0
    t0 = time.monotonic()
    while (elapsed := time.monotonic() - t0) < 3.0:
        s = min(1.0, elapsed / 2.0)
        velocity = (goal - start) / 2.0 if s < 1.0 else np.zeros(3)
        cf.commander.send_full_state_setpoint(
            start + s * (goal - start), velocity, [0, 0, 0], [0, 0, 0, 1], 0, 0, 0
        )
        sent += 1
        time.sleep(0.02)
    np.testing.assert_allclose(position(harness, "cf1"), goal, atol=0.03)
    stats = harness.call(lambda: emulator.stats)
    assert stats.setpoints["full_state"] == sent  # loopback UDP: nothing lost
    assert harness.call(lambda: vehicle.status.priority) == "low_level"

    # Mocap poses are accepted and counted.
    for _ in range(20):
        here = position(harness, "cf1")
        cf.loc.send_extpose(here, [0.0, 0.0, 0.0, 1.0])
        time.sleep(0.01)
    assert wait_until(lambda: emulator.stats.localization["extpose"] == 20, 1.0)
    last = harness.call(lambda: emulator.last_external_pose)
    np.testing.assert_allclose(last.position, here, atol=1e-6)

    # Hand back to the high-level commander and land.
    cf.commander.send_notify_setpoint_stop()
    cf.high_level_commander.land(0.0, 2.0)
    assert wait_until(
        lambda: (
            position(harness, "cf1")[2] < 0.05 and harness.truth().vehicles["cf1"].thrust_n == 0
        ),
        4.0,
    )
    stats = harness.call(lambda: emulator.stats)
    assert stats.refused == {} and stats.ignored == 0 and stats.internal_errors == 0
    assert stats.setpoints["notify_setpoint_stop"] == 1 and stats.setpoints["hl_land"] == 1


def test_two_vehicles_and_emergency_stop(harness: LabHarness, connect, tmp_path: Path) -> None:
    # Separate TOC caches, so that each link downloads its vehicle's TOCs.
    one = connect(harness.uri("cf1"), tmp_path / "one").cf
    two = connect(harness.uri("cf2"), tmp_path / "two").cf
    for name in ("cf1", "cf2"):
        requests = harness.call(lambda n=name: dict(harness.emulators[n].stats.toc_requests))
        assert requests["log_item"] == len(harness.emulators[name].log_toc)
        assert requests["param_item"] == len(harness.emulators[name].param_toc)
    two.param.set_value("stabilizer.controller", 2)
    assert wait_until(lambda: two.param.get_value("stabilizer.controller") == "2", 2.0)
    assert one.param.get_value("stabilizer.controller") == "0"
    assert harness.call(harness.emulators["cf1"].params.value, "stabilizer.controller") == 0

    for cf in (one, two):
        cf.supervisor.send_arming_request(True)
    time.sleep(0.1)
    for cf in (one, two):
        cf.high_level_commander.takeoff(0.4, 1.5)
    assert wait_until(
        lambda: all(abs(position(harness, n)[2] - 0.4) < 0.03 for n in ("cf1", "cf2")), 3.0
    )
    with pytest.warns(DeprecationWarning):
        two.loc.send_emergency_stop()
    assert wait_until(lambda: harness.truth().vehicles["cf2"].thrust_n == 0.0, 0.5)
    assert two.supervisor.is_locked and not one.supervisor.is_locked
    time.sleep(1.0)
    truth = harness.truth().vehicles
    assert float(truth["cf2"].position[2]) < 0.05  # dropped to the floor
    assert truth["cf1"].thrust_n > 0 and abs(float(truth["cf1"].position[2]) - 0.4) < 0.05
    one.supervisor.send_emergency_stop()
    assert wait_until(lambda: harness.truth().vehicles["cf1"].thrust_n == 0.0, 0.5)


def test_second_connection_uses_toc_cache(harness: LabHarness, connect, tmp_path: Path) -> None:
    emulator = harness.emulators["cf2"]
    cache = tmp_path / "cache"
    first = connect(harness.uri("cf2"), cache)
    names = sorted(path.name for path in cache.glob("*.json"))
    assert names == sorted(
        f"{crc:08X}.json" for crc in (emulator.log_toc.crc, emulator.param_toc.crc)
    )
    first.close_link()
    before = harness.call(lambda: dict(emulator.stats.toc_requests))
    second = connect(harness.uri("cf2"), cache)
    after = harness.call(lambda: dict(emulator.stats.toc_requests))
    assert after["log_item"] == before["log_item"] and after["param_item"] == before["param_item"]
    assert after["log_info"] == before["log_info"] + 1
    assert after["param_info"] == before["param_info"] + 1
    cf = second.cf
    assert float(cf.param.get_value("ctrlMel.mass")) == pytest.approx(0.13, rel=1e-6)
    assert cf.log.toc.get_element_by_complete_name("pm.vbat").ctype == "float"
    cf.param.set_value("stabilizer.estimator", 2)
    assert wait_until(lambda: cf.param.get_value("stabilizer.estimator") == "2", 2.0)


def test_garbage_datagrams_are_counted_and_the_link_survives(harness: LabHarness, connect) -> None:
    cf = connect(harness.uri("cf1")).cf
    emulator = harness.emulators["cf1"]
    received: list[float] = []
    config = LogConfig("height", period_in_ms=100)
    config.add_variable("stateEstimate.z")
    config.data_received_cb.add_callback(lambda ts, data, _: received.append(time.monotonic()))
    cf.log.add_config(config)
    config.start()

    generator = random.Random(5)
    garbage = [b"", bytes(64), encode(Port.GENERIC_SETPOINT, 0, b"\x06\x01\x02")]
    for _ in range(300):  # random payloads on ports nothing listens to, and cut-off commands
        port = generator.choice((1, 10, 11, 12, 14))
        size = generator.randrange(0, 31)
        garbage.append(encode(port, generator.randrange(4), generator.randbytes(size)))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(1.0)
        sock.connect(("127.0.0.1", harness.ports["cf1"]))
        for index, datagram in enumerate(garbage):
            sock.send(datagram)
            if index % 20 == 19:  # paced: a burst beyond the socket buffer would be dropped
                time.sleep(0.01)
        sock.send(b"\xff")  # the scan probe is answered
        assert sock.recv(64) == b"\xff"
    assert wait_until(lambda: emulator.stats.ignored == len(garbage), 2.0)
    assert emulator.stats.internal_errors == 0

    cf.param.set_value("commander.enHighLevel", 1)
    assert wait_until(lambda: cf.param.get_value("commander.enHighLevel") == "1", 2.0)
    count = len(received)
    assert wait_until(lambda: len(received) >= count + 5, 1.5)  # still 10 Hz


def test_close_is_link_loss(harness: LabHarness, connect, cflib_log) -> None:
    scf = connect(harness.uri("cf1"))
    lost = threading.Event()
    messages: list[str] = []

    def on_lost(uri: str, message: str) -> None:
        messages.append(message)
        lost.set()

    scf.cf.connection_lost.add_callback(on_lost)
    cflib_log.allowed.append("Got link error callback")
    closed_at = time.monotonic()
    harness.call(harness.emulators["cf1"].close)
    assert lost.wait(2.0), "cflib never noticed the vehicle was gone"
    elapsed = time.monotonic() - closed_at
    assert elapsed < 1.0
    assert "Connection refused" in messages[0]
    assert not scf.is_link_open()
    # cf2 is unaffected.
    assert harness.call(lambda: harness.emulators["cf2"].is_open)
