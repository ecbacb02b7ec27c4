"""Unit tests of the Crazyflie driver: pure conversions, the mailbox, and the vehicle and fleet
logic over a fake cflib (no sockets, no sleeps beyond a few milliseconds)."""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest
from cflib.crazyflie.supervisor import Supervisor
from hypothesis import given
from hypothesis import strategies as st

from drivers.base import DriverError
from drivers.crazyflie import CrazyflieFleet
from drivers.crazyflie.setup import POSITION_VARIANCES
from drivers.crazyflie.telemetry import (
    WIRE_LIMIT,
    EstimatorSettling,
    SupervisorInfo,
    clamp_wire,
    newtons_per_thrust_unit,
    thrust_newtons,
    yaw_quaternion,
)
from drivers.crazyflie.vehicle import CrazyflieVehicle, LinkSettings
from drivers.mailbox import COMMAND, URGENT, Mailbox
from drivers.staleness import StalenessWatchdog
from groundstation.mission.schema import VehicleSpec
from groundstation.types import LinkState, MocapFrame, Pose, Setpoint, vector
from groundstation.vehicles import get_profile
from tests.drivers.fake_cflib import PARAMS, STATUS, FakeCrazyflie

PROFILE = get_profile("crazybolt")


class FakeClock:
    """A monotonic clock the test advances by hand."""

    def __init__(self, start_s: float = 100.0) -> None:
        self.now_s = start_s

    def __call__(self) -> float:
        return self.now_s

    def advance(self, dt_s: float) -> None:
        self.now_s += dt_s


def wait_until(predicate: Callable[[], bool], timeout_s: float = 2.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.001)
    return predicate()


# --- pure conversions ----------------------------------------------------------------------


@given(st.floats(-10.0, 10.0))
def test_yaw_quaternion_is_a_unit_level_rotation_with_that_heading(yaw):
    q = yaw_quaternion(yaw)
    pose = Pose(vector((0, 0, 0)), vector(q, 4))
    assert math.isclose(np.linalg.norm(q), 1.0, rel_tol=1e-12)
    rotation = pose.rotation()
    np.testing.assert_allclose(rotation @ [0, 0, 1], [0, 0, 1], atol=1e-12)  # level
    np.testing.assert_allclose(rotation @ [1, 0, 0], [math.cos(yaw), math.sin(yaw), 0], atol=1e-12)
    assert math.isclose(math.remainder(pose.yaw_rad - yaw, math.tau), 0.0, abs_tol=1e-9)


def test_clamp_wire_keeps_values_inside_the_int16_millimetre_range():
    assert clamp_wire((40.0, -50.0, 1.25)) == (WIRE_LIMIT, -WIRE_LIMIT, 1.25)
    assert int(WIRE_LIMIT * 1000) == 32767


def test_supervisor_bits_decode_in_cflibs_order():
    names = ["can_arm", "is_armed", "auto_armed", "can_fly", "is_flying", "is_tumbled"]
    names += ["is_locked", "is_crashed", "hl_active", "hl_trajectory_finished", "hl_disabled"]
    for bit, name in enumerate(names):
        decoded = SupervisorInfo.decode(1 << bit)
        assert getattr(decoded, name), name
        assert sum(vars_of(decoded).values()) == 1
        # cflib's own decoder names the same bit (its list is the firmware's order).
        assert Supervisor.decode_bitfield(Supervisor, 1 << bit) == [Supervisor.STATES[bit]]
    both = SupervisorInfo.decode(0b0101_1010)  # is_armed, can_fly, is_flying, is_locked
    assert (both.is_armed, both.can_fly, both.is_flying, both.is_locked) == (True,) * 4
    assert not (both.can_arm or both.auto_armed or both.is_tumbled or both.is_crashed)
    assert SupervisorInfo.decode(1 << 11).deck_fault
    with pytest.raises(ValueError):
        SupervisorInfo.decode(-1)


def vars_of(info: SupervisorInfo) -> dict[str, bool]:
    return {name: getattr(info, name) for name in info.__slots__}


def test_thrust_conversion_uses_mass_thrust_or_the_profiles_maximum():
    per_unit = newtons_per_thrust_unit(132000.0, PROFILE.max_thrust_n)
    assert math.isclose(thrust_newtons(132000.0 * 1.234, per_unit), 1.234)
    fallback = newtons_per_thrust_unit(None, PROFILE.max_thrust_n)
    assert math.isclose(thrust_newtons(65535.0, fallback), PROFILE.max_thrust_n)
    assert math.isclose(thrust_newtons(65535.0 / 2, fallback), PROFILE.max_thrust_n / 2)
    for bad in (0.0, -5.0, math.nan, math.inf):
        assert newtons_per_thrust_unit(bad, PROFILE.max_thrust_n) == fallback
    assert thrust_newtons(-100.0, per_unit) == 0.0
    assert math.isnan(thrust_newtons(math.nan, per_unit))


def test_staleness_watchdog_with_a_fake_clock():
    clock = FakeClock()
    watchdog = StalenessWatchdog(0.3, clock)
    assert not watchdog.stale() and math.isnan(watchdog.age_s())
    watchdog.arm()
    clock.advance(0.29)
    assert not watchdog.stale()
    watchdog.feed()
    clock.advance(0.3)
    assert not watchdog.stale()  # exactly the timeout: still alive
    clock.advance(0.001)
    assert watchdog.stale() and math.isclose(watchdog.age_s(), 0.301)
    watchdog.feed()
    assert not watchdog.stale()
    with pytest.raises(ValueError):
        StalenessWatchdog(0.0, clock)


# --- the mailbox ---------------------------------------------------------------------------


def test_latest_wins_burst_while_the_worker_is_blocked():
    box = Mailbox(("setpoint", "pose"))
    release, busy = threading.Event(), threading.Event()
    delivered: list[object] = []

    def worker() -> None:
        while True:
            mail = box.take(1.0)
            if mail is None:
                return
            if mail.value == "first":
                busy.set()
                release.wait()  # the radio is not taking packets
            delivered.append(mail.value)

    thread = threading.Thread(target=worker)
    thread.start()
    box.put_latest("setpoint", "first")
    assert busy.wait(1.0)
    durations = []
    for i in range(1000):
        start = time.perf_counter()
        box.put_latest("setpoint", i)
        durations.append(time.perf_counter() - start)
    release.set()
    assert wait_until(lambda: len(delivered) == 2)
    box.close()
    thread.join(2.0)
    assert delivered == ["first", 999]
    assert box.overwritten == 999
    assert max(durations) < 5e-3, f"a put took {max(durations) * 1e3:.2f} ms"
    assert sum(durations) < 0.1


def test_urgent_mail_jumps_the_queue_and_discards_it():
    box = Mailbox(("setpoint", "pose"))
    box.put_latest("setpoint", "sp")
    box.put("land")
    box.put_latest("pose", "pose")
    box.put_urgent("estop")
    assert box.take(0) == (URGENT, "estop")
    assert box.take(0) is None


def test_command_discards_the_pending_setpoint_but_not_a_later_one():
    box = Mailbox(("setpoint", "pose"))
    box.put_latest("setpoint", "old")
    box.put_latest("pose", "pose")
    box.put("land", discard=("setpoint",))
    box.put_latest("setpoint", "new")
    assert [box.take(0) for _ in range(3)] == [
        (COMMAND, "land"),
        ("setpoint", "new"),
        ("pose", "pose"),
    ]


def test_slots_are_served_round_robin():
    box = Mailbox(("setpoint", "pose"))
    kinds = []
    for i in range(4):
        box.put_latest("setpoint", i)
        box.put_latest("pose", i)
        kinds.append(box.take(0).kind)  # the worker keeps up with one item per tick
    assert kinds.count("pose") == 2 and kinds.count("setpoint") == 2


def test_closed_mailbox_keeps_urgent_mail_and_refuses_the_rest():
    box = Mailbox(("setpoint",), max_commands=2)
    assert box.put("a") and box.put("b") and not box.put("c")  # bounded
    box.put_urgent("estop")
    box.close()
    assert not box.put_latest("setpoint", 1) and not box.put("d")
    assert box.take(0) == (URGENT, "estop")
    assert box.take(1.0) is None and box.closed
    assert box.dropped == 3


# --- one vehicle over the fake cflib -------------------------------------------------------


def make_vehicle(clock=time.monotonic, name="cf1", **fake_options):
    fakes: list[FakeCrazyflie] = []

    def factory(**kwargs):
        fakes.append(FakeCrazyflie(**kwargs, **fake_options))
        return fakes[-1]

    vehicle = CrazyflieVehicle(
        name, f"udp://127.0.0.1:1985{name[-1]}", PROFILE, LinkSettings(), factory, clock
    )
    return vehicle, fakes


@pytest.fixture
def opened():
    vehicles = []

    def open_vehicle(clock=time.monotonic, **options):
        vehicle, fakes = make_vehicle(clock, **options)
        vehicle.open(clock() + 2.0)
        vehicles.append(vehicle)
        return vehicle, fakes[0]

    yield open_vehicle
    for vehicle in vehicles:
        vehicle.close()


def test_open_sets_the_parameters_and_the_mass(opened):
    vehicle, cf = opened()
    assert dict(cf.param.writes) == {
        "stabilizer.controller": 2,
        "stabilizer.estimator": 2,
        "commander.enHighLevel": 1,
        "ctrlMel.mass": PROFILE.mass_kg,
    }
    assert all(not callbacks for callbacks in cf.param.callbacks.values())  # cleaned up
    assert vehicle.status().link is LinkState.CONNECTED


def test_open_without_a_mass_parameter_skips_it(opened):
    params = {k: v for k, v in PARAMS.items() if k != "ctrlMel.mass"}
    _, cf = opened(params=params)
    assert "ctrlMel.mass" not in dict(cf.param.writes)


@pytest.mark.parametrize(
    "missing", ["stabilizer.controller", "commander.enHighLevel", "kalman.resetEstimation"]
)
def test_a_missing_parameter_is_named(missing):
    vehicle, fakes = make_vehicle(params={k: v for k, v in PARAMS.items() if k != missing})
    with pytest.raises(DriverError, match=rf"cf1 \(udp://127.0.0.1:19851\): parameter {missing}"):
        vehicle.open(time.monotonic() + 2.0)
    assert wait_until(lambda: fakes[0].closed)


def test_a_firmware_without_the_kalman_variances_is_refused():
    log_vars = tuple(name for name in STATUS if name != "kalman.varPY")
    vehicle, _ = make_vehicle(log_vars=log_vars)
    with pytest.raises(DriverError, match=r"log variable kalman\.varPY is not in the firmware"):
        vehicle.open(time.monotonic() + 2.0)


def test_an_unconfirmed_parameter_times_out_naming_it():
    vehicle, _ = make_vehicle(answer="silent")
    start = time.monotonic()
    with pytest.raises(DriverError, match=r"no confirmation of parameter stabilizer\.controller"):
        vehicle.open(start + 0.2)
    assert 0.19 < time.monotonic() - start < 0.6


def test_a_parameter_confirmed_with_another_value_fails():
    vehicle, _ = make_vehicle(answer="other")
    with pytest.raises(DriverError, match=r"stabilizer\.controller: wrote 2, vehicle has 99"):
        vehicle.open(time.monotonic() + 2.0)


def test_failed_and_silent_links_raise_one_line_naming_the_uri():
    vehicle, fakes = make_vehicle(connect="fail")
    with pytest.raises(DriverError) as failed:
        vehicle.open(time.monotonic() + 2.0)
    message = str(failed.value)
    assert "udp://127.0.0.1:19851" in message and "Connection refused" in message
    assert "\n" not in message and wait_until(lambda: fakes[0].closed)
    vehicle, fakes = make_vehicle(connect="silent")
    start = time.monotonic()
    with pytest.raises(DriverError, match=r"udp://127.0.0.1:19851\): no answer"):
        vehicle.open(start + 0.15)
    assert time.monotonic() - start < 0.5 and wait_until(lambda: fakes[0].closed)


def test_no_telemetry_fails_the_connect():
    vehicle, _ = make_vehicle(emit_on_start=False)
    with pytest.raises(DriverError, match="no telemetry"):
        vehicle.open(time.monotonic() + 0.1)


def test_takeoff_and_land_relax_the_priority_first_and_keep_yaw(opened):
    vehicle, cf = opened()
    vehicle.arm()
    vehicle.takeoff(0.6, 3.0)
    vehicle.land(2.5)
    assert wait_until(lambda: len(cf.sent) == 5)
    assert cf.calls() == [
        ("supervisor", "send_arming_request"),
        ("commander", "send_notify_setpoint_stop"),
        ("high_level_commander", "takeoff"),
        ("commander", "send_notify_setpoint_stop"),
        ("high_level_commander", "land"),
    ]
    assert cf.sent[0][2] == (True,)
    assert cf.sent[2][2:] == ((0.6, 3.0), {"yaw": None})
    assert cf.sent[4][2:] == ((0.0, 2.5), {"yaw": None})


def test_disarm_asks_the_supervisor(opened):
    vehicle, cf = opened()
    vehicle.arm()
    vehicle.disarm()
    assert wait_until(lambda: len(cf.sent) == 2)
    assert cf.calls() == [("supervisor", "send_arming_request")] * 2
    assert [sent[2] for sent in cf.sent] == [(True,), (False,)]


def test_setpoint_and_pose_reach_cflib_in_its_units(opened):
    vehicle, cf = opened()
    vehicle.send_setpoint(
        Setpoint(
            vector((0.1, -40.0, 0.5)),
            vector((0.3, 0.0, 0.0)),
            vector((0.0, 0.0, 0.1)),
            yaw_rad=math.pi / 2,
            yaw_rate_rad_s=-0.2,
        )
    )
    assert wait_until(lambda: len(cf.sent) == 1)
    vehicle.send_pose(Pose(vector((1.0, 2.0, 0.3)), vector((0.0, 0.0, 0.6, 0.8), 4)))
    assert wait_until(lambda: len(cf.sent) == 2)
    (_, method, args, _), (_, pose_method, pose_args, _) = cf.sent
    assert method == "send_full_state_setpoint"
    pos, vel, acc, quat, roll_rate, pitch_rate, yaw_rate = args
    assert pos == (0.1, -WIRE_LIMIT, 0.5) and vel == (0.3, 0.0, 0.0) and acc == (0.0, 0.0, 0.1)
    np.testing.assert_allclose(quat, (0, 0, math.sqrt(0.5), math.sqrt(0.5)))
    assert (roll_rate, pitch_rate, yaw_rate) == (0.0, 0.0, -0.2)  # rad/s (firmware: mrad/s)
    assert pose_method == "send_extpose" and pose_args == (1.0, 2.0, 0.3, 0.0, 0.0, 0.6, 0.8)


def test_a_non_finite_setpoint_is_dropped_and_counted(opened):
    vehicle, cf = opened()
    vehicle.send_setpoint(Setpoint(vector((0.0, math.nan, 1.0))))
    assert wait_until(lambda: vehicle.status().extra["send_errors"] == 1.0)
    assert cf.sent == []


def test_while_the_link_is_stalled_sends_never_block_and_land_supersedes(opened):
    vehicle, cf = opened()
    cf.gate.clear()  # the radio stops taking packets
    vehicle.send_pose(Pose(vector((0, 0, 0)), vector((0, 0, 0, 1), 4)))
    assert cf.entered.wait(1.0)  # the worker is stuck in that send
    durations = []
    for i in range(1000):
        sp = Setpoint(vector((0.0, 0.0, i / 1000)))
        start = time.perf_counter()
        vehicle.send_setpoint(sp)
        durations.append(time.perf_counter() - start)
    vehicle.land(2.0)  # supersedes the pending setpoint: none may follow the land
    cf.gate.set()
    assert wait_until(lambda: len(cf.sent) == 3)
    time.sleep(0.05)
    assert cf.calls() == [
        ("extpos", "send_extpose"),
        ("commander", "send_notify_setpoint_stop"),
        ("high_level_commander", "land"),
    ]
    assert np.percentile(durations, 99) < 1e-3
    assert max(durations) < 6e-3, f"slowest send_setpoint {max(durations) * 1e3:.3f} ms"


def test_emergency_stop_jumps_queued_commands_and_silences_the_vehicle(opened):
    vehicle, cf = opened()
    cf.gate.clear()
    vehicle.send_setpoint(Setpoint(vector((0.0, 0.0, 0.5))))
    assert cf.entered.wait(1.0)
    vehicle.takeoff(1.0, 2.0)
    vehicle.send_setpoint(Setpoint(vector((0.0, 0.0, 0.6))))
    vehicle.emergency_stop()
    vehicle.send_setpoint(Setpoint(vector((0.0, 0.0, 0.7))))
    vehicle.land(1.0)
    cf.gate.set()
    assert wait_until(lambda: len(cf.sent) == 2)
    time.sleep(0.02)
    assert cf.calls() == [
        ("commander", "send_full_state_setpoint"),  # already in flight when the stop came
        ("supervisor", "send_emergency_stop"),
    ]


def test_status_reports_telemetry_in_si_units(opened):
    vehicle, cf = opened()
    armed_flying = 0b0001_1010  # is_armed, can_fly, is_flying
    cf.emit(**{"pm.vbat": 3.71, "supervisor.info": armed_flying, "controller.cmd_thrust": 30000})
    status = vehicle.status()
    assert status.armed and status.flying and not status.locked
    assert math.isclose(status.battery_v, 3.71)
    # The fake has no ctrlMel.massThrust: linear up to the profile's maximum thrust.
    assert math.isclose(status.thrust_n, 30000 / 65535 * PROFILE.max_thrust_n)
    assert status.link_quality == 1.0  # UDP reports no quality: 1 while packets arrive
    cf.link_statistics.link_quality_updated.call(70.0)
    cf.emit(**{"supervisor.info": 1 << 6})
    status = vehicle.status()
    assert status.link_quality == pytest.approx(0.7) and status.locked and not status.armed


def test_thrust_uses_the_vehicles_mass_thrust_parameter(opened):
    vehicle, cf = opened(params={**PARAMS, "ctrlMel.massThrust": 20000.0})
    cf.emit(**{"controller.cmd_thrust": 26000.0})
    assert math.isclose(vehicle.status().thrust_n, 1.3)


def test_missing_log_variables_read_as_unknown(opened):
    vehicle, cf = opened(log_vars=("supervisor.info", *POSITION_VARIANCES))
    cf.emit(**{"supervisor.info": 0b10})
    status = vehicle.status()
    assert status.armed and math.isnan(status.battery_v) and math.isnan(status.thrust_n)


def test_estimator_reset_is_written_and_ready_only_after_settled_samples(opened):
    clock = FakeClock()
    vehicle, cf = opened(clock=clock)
    settled = {name: 2e-5 for name in POSITION_VARIANCES}
    vehicle.reset_estimator()
    assert not vehicle.status().estimator_ready  # at once, before the worker sends it
    assert wait_until(lambda: ("kalman.resetEstimation", 1) in cf.param.writes)
    for _ in range(10):
        cf.emit(**settled)  # within the ignore window: may predate the reset
    assert not vehicle.status().estimator_ready
    clock.advance(0.2)
    for _ in range(4):
        cf.emit(**settled)
    assert not vehicle.status().estimator_ready
    cf.emit(**settled)
    assert vehicle.status().estimator_ready


def test_estimator_settling_needs_consecutive_low_samples():
    clock = FakeClock()
    settling = EstimatorSettling(clock, threshold_m2=1e-3, samples=3, ignore_s=0.1)
    settling.reset()
    clock.advance(0.11)
    for worst in (1e-4, 1e-4, 5e-3, 1e-4, 1e-4):
        settling.feed((1e-6, worst, 1e-6))
        assert not settling.settled  # the 5e-3 sample starts the count again
    settling.feed((1e-4, 1e-4, 9.9e-4))
    assert settling.settled
    settling.feed((1e-4, math.nan, 1e-4))  # not a number is not evidence
    assert not settling.settled
    settling.reset()
    assert not settling.settled


def test_staleness_marks_the_link_lost_after_the_timeout(opened):
    clock = FakeClock()
    vehicle, cf = opened(clock=clock)
    settings = LinkSettings()
    for _ in range(5):
        clock.advance(settings.log_period_s)
        cf.emit()
        assert vehicle.status().link is LinkState.CONNECTED
    clock.advance(settings.stale_after_s - 1e-6)  # (a hair under: float sums of the advances)
    assert vehicle.status().link is LinkState.CONNECTED
    clock.advance(0.002)
    status = vehicle.status()
    assert status.link is LinkState.LOST and status.link_quality == 0.0
    assert math.isnan(status.thrust_n)
    assert "no telemetry" in vehicle.lost_reason
    cf.emit()  # packets coming back do not undo it: LOST is latched
    assert vehicle.status().link is LinkState.LOST
    vehicle.send_setpoint(Setpoint(vector((0.0, 0.0, 1.0))))
    vehicle.land(1.0)
    time.sleep(0.1)
    assert cf.sent == []  # its worker has stopped


def test_cflibs_connection_lost_marks_the_link_lost_at_once(opened):
    vehicle, cf = opened()
    cf.connection_lost.call(cf.uri, "Too many packets lost")
    assert vehicle.status().link is LinkState.LOST
    assert vehicle.lost_reason == "link lost: Too many packets lost"


def test_close_is_idempotent_and_reports_closed(opened):
    vehicle, cf = opened()
    vehicle.close()
    vehicle.close()
    assert cf.closed and vehicle.status().link is LinkState.CLOSED
    assert "cf-cf1" not in [thread.name for thread in threading.enumerate()]


# --- the fleet over the fake cflib ---------------------------------------------------------


def specs(port1="19850", port2="19851"):
    return (
        VehicleSpec(name="cf1", uri=f"udp://127.0.0.1:{port1}", profile="crazybolt"),
        VehicleSpec(name="cf2", uri=f"udp://127.0.0.1:{port2}", profile="crazyflie21"),
    )


def fake_factory(modes: dict[str, str], made: list[FakeCrazyflie]):
    """A factory whose n-th Crazyflie connects per the URI it opens (modes by port)."""

    class Routed(FakeCrazyflie):
        def open_link(self, uri: str) -> None:
            self.connect_mode = modes.get(uri.rsplit(":", 1)[1], "ok")
            super().open_link(uri)

    def factory(**kwargs):
        made.append(Routed(**kwargs))
        return made[-1]

    return factory


def test_fleet_connects_both_and_reports_each(tmp_path):
    made: list[FakeCrazyflie] = []
    fleet = CrazyflieFleet(specs(), factory=fake_factory({}, made), toc_cache_dir=tmp_path / "toc")

    async def scenario():
        before = fleet.status()
        await fleet.connect()
        during = fleet.status()
        fleet.send_setpoints(
            {"cf1": Setpoint(vector((0, 0, 1))), "cf2": Setpoint(vector((1, 0, 1)))}
        )
        poses = {"cf1": Pose(vector((0, 0, 1)), vector((0, 0, 0, 1), 4))}
        fleet.forward_mocap(MocapFrame(0, 0.0, poses, 0.0))
        assert wait_until(lambda: sum(len(cf.sent) for cf in made) == 3)
        await fleet.close()
        await fleet.close()
        return before, during, fleet.status()

    before, during, after = asyncio.run(scenario())
    assert {s.link for s in before.values()} == {LinkState.CLOSED}
    assert {s.link for s in during.values()} == {LinkState.CONNECTED}
    assert {s.link for s in after.values()} == {LinkState.CLOSED}
    assert all(cf.closed for cf in made) and (tmp_path / "toc").is_dir()
    assert {cf.rw_cache for cf in made} == {str(tmp_path / "toc")}
    masses = {cf.uri: dict(cf.param.writes)["ctrlMel.mass"] for cf in made}
    assert masses == {"udp://127.0.0.1:19850": 0.130, "udp://127.0.0.1:19851": 0.029}


def test_fleet_connect_failure_names_the_vehicle_and_closes_the_other():
    made: list[FakeCrazyflie] = []
    fleet = CrazyflieFleet(
        specs(), factory=fake_factory({"19851": "silent"}, made), connect_timeout_s=0.3
    )
    start = time.monotonic()
    with pytest.raises(DriverError) as failed:
        asyncio.run(fleet.connect())
    assert time.monotonic() - start < 0.8
    assert str(failed.value).startswith("cf2 (udp://127.0.0.1:19851): no answer")
    assert "cf1" not in str(failed.value) and wait_until(lambda: all(cf.closed for cf in made))


def test_one_lost_vehicle_leaves_the_other_working():
    made: list[FakeCrazyflie] = []
    fleet = CrazyflieFleet(specs(), factory=fake_factory({}, made), toc_cache=False)

    async def scenario():
        await fleet.connect()
        cf1 = next(cf for cf in made if cf.uri.endswith("19850"))
        cf2 = next(cf for cf in made if cf.uri.endswith("19851"))
        cf1.connection_lost.call(cf1.uri, "gone")
        statuses = fleet.status()
        fleet.land(2.0)
        assert wait_until(lambda: len(cf2.sent) == 2)
        time.sleep(0.02)
        await fleet.close()
        return statuses, cf1, cf2

    statuses, cf1, cf2 = asyncio.run(scenario())
    assert statuses["cf1"].link is LinkState.LOST and statuses["cf2"].link is LinkState.CONNECTED
    assert cf1.sent == [] and cf2.calls()[-1] == ("high_level_commander", "land")
    assert {cf.rw_cache for cf in made} == {None}


@pytest.mark.parametrize(
    ("uri", "words"),
    [(None, "uri None"), ("sim://cf1", "not a Crazyflie link"), ("tcp://x", "radio://")],
)
def test_fleet_refuses_vehicles_it_cannot_open(uri, words):
    bad = (VehicleSpec(name="cf1", uri=uri), specs()[1])
    with pytest.raises(DriverError, match=words):
        CrazyflieFleet(bad)
    with pytest.raises(DriverError, match="needs vehicles cf1, cf2"):
        CrazyflieFleet(specs()[:1])


def test_status_samples_are_cheap(opened):
    vehicle, cf = opened()
    cf.emit(**STATUS)
    start = time.perf_counter()
    for _ in range(1000):
        vehicle.status()
    assert (time.perf_counter() - start) / 1000 < 1e-4
