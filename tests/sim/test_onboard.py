"""Onboard firmware emulation: controller, mixer, planner and supervisor, in closed loop.

The loop is closed by a tiny rigid body written here (point mass plus attitude, thrust along
body z, semi-implicit Euler at the firmware's 500 Hz, a floor at z = 0), so these tests check
the firmware's behaviour without PyBullet.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from groundstation.constants import GRAVITY_M_S2
from groundstation.vehicles import VehicleProfile, get_profile
from sim.onboard import (
    Actuation,
    BodyState,
    Firmware,
    FullState,
    HighLevelCommander,
    MellingerController,
    MellingerGains,
    Mixer,
    SupervisorState,
)
from sim.onboard.controller import yaw_of

DT = 1.0 / 500.0
BOLT = get_profile("crazybolt")
CF21 = get_profile("crazyflie21")
Vec3 = tuple[float, float, float]


class RigidQuad:
    """A quadrotor body: thrust along body z, body torques, gravity and an external force."""

    def __init__(self, profile: VehicleProfile, position: Vec3, yaw_rad: float = 0.0) -> None:
        self.mass = profile.mass_kg
        self.inertia = profile.inertia_kg_m2
        self.p = list(position)
        self.v = [0.0, 0.0, 0.0]
        self.q = [0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2)]
        self.w = [0.0, 0.0, 0.0]

    def state(self) -> BodyState:
        return BodyState(tuple(self.p), tuple(self.v), tuple(self.q), tuple(self.w))

    def body_z(self) -> Vec3:
        x, y, z, w = self.q
        return (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))

    def tilt_rad(self) -> float:
        return math.acos(max(-1.0, min(1.0, self.body_z()[2])))

    def yaw_rad(self) -> float:
        return yaw_of(tuple(self.q))

    def advance(self, actuation: Actuation, force_n: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """One semi-implicit Euler step of DT: velocities first, then poses with them."""
        m, (jx, jy, jz) = self.mass, self.inertia
        thrust = actuation.thrust_n
        bz = self.body_z()
        for i in range(3):
            self.v[i] += (bz[i] * thrust + force_n[i]) / m * DT
        self.v[2] -= GRAVITY_M_S2 * DT
        tx, ty, tz = actuation.torque_body_nm
        wx, wy, wz = self.w
        self.w = [
            wx + (tx - (jz - jy) * wy * wz) / jx * DT,
            wy + (ty - (jx - jz) * wz * wx) / jy * DT,
            wz + (tz - (jy - jx) * wx * wy) / jz * DT,
        ]
        for i in range(3):
            self.p[i] += self.v[i] * DT
        if self.p[2] < 0.0:  # the floor
            self.p[2], self.v = 0.0, [0.0, 0.0, max(self.v[2], 0.0)]
        x, y, z, w = self.q
        a, b, c = self.w
        dq = (
            w * a + y * c - z * b,
            w * b + z * a - x * c,
            w * c + x * b - y * a,
            -x * a - y * b - z * c,
        )
        q = [qi + 0.5 * dqi * DT for qi, dqi in zip(self.q, dq, strict=True)]
        n = math.sqrt(sum(qi * qi for qi in q))
        self.q = [qi / n for qi in q]


class Lab:
    """A firmware flying a rigid quad on a shared clock."""

    def __init__(self, firmware: Firmware, quad: RigidQuad) -> None:
        self.fw, self.quad, self.t = firmware, quad, 0.0
        self.actuation = self.fw.step(quad.state(), self.t)

    def fly(
        self,
        duration_s: float,
        each: Callable[[float], object] | None = None,
        force_n: Vec3 = (0.0, 0.0, 0.0),
        record: list[tuple[float, Vec3]] | None = None,
    ) -> None:
        """Advance ``duration_s``; ``each(t)`` runs before every firmware step."""
        for _ in range(round(duration_s / DT)):
            self.quad.advance(self.actuation, force_n)
            self.t += DT
            if each is not None:
                each(self.t)
            self.actuation = self.fw.step(self.quad.state(), self.t)
            if record is not None:
                record.append((self.t, tuple(self.quad.p)))

    def stream(self, setpoint: Callable[[float], FullState]) -> Callable[[float], object]:
        """An ``each`` that sends ``setpoint(t)`` as a low-level setpoint every step."""
        return lambda t: self.fw.send_full_state(setpoint(t), t)


def hovering_lab(profile: VehicleProfile = BOLT, at: Vec3 = (0.0, 0.0, 1.0)) -> Lab:
    """A lab whose quad starts at rest at ``at`` under a firmware that needs no arming."""
    return Lab(Firmware(profile, requires_arming=False), RigidQuad(profile, at))


def hold(x: float, y: float, z: float, yaw: float = 0.0) -> Callable[[float], FullState]:
    return lambda _t: FullState(position=(x, y, z), yaw_rad=yaw)


# ------------------------------------------------------------------ controller, closed loop


@pytest.mark.parametrize("profile", [BOLT, CF21], ids=lambda p: p.name)
def test_hover_converges_with_thrust_equal_to_weight(profile: VehicleProfile) -> None:
    lab = Lab(Firmware(profile, requires_arming=False), RigidQuad(profile, (0.15, -0.1, 0.8), 0.3))
    lab.fly(10.0, lab.stream(hold(0.0, 0.0, 1.0)))
    assert math.dist(tuple(lab.quad.p), (0.0, 0.0, 1.0)) < 0.01
    assert lab.actuation.thrust_n == pytest.approx(profile.weight_n, rel=0.01)
    assert lab.fw.status.state is SupervisorState.FLYING


@pytest.mark.parametrize(
    ("axis", "overshoot"),
    [(0, 0.05), (2, 0.05)],
    ids=["x", "z"],
)
def test_position_step_settles_without_large_overshoot(axis: int, overshoot: float) -> None:
    step = 0.5
    lab = hovering_lab()
    goal = [0.0, 0.0, 1.0]
    goal[axis] += step
    trace: list[tuple[float, Vec3]] = []
    lab.fly(5.0, lab.stream(hold(*goal)), record=trace)
    start = 1.0 if axis == 2 else 0.0
    assert max(p[axis] - start for _, p in trace) < step * (1.0 + overshoot)
    assert all(abs(p[axis] - goal[axis]) < 0.05 * step for t, p in trace if t > 3.0)


def test_integral_rejects_a_constant_cable_load() -> None:
    load = 0.05
    lab = hovering_lab()
    lab.fly(3.0, lab.stream(hold(0.0, 0.0, 1.0)), force_n=(0.0, 0.0, -load))
    sag_early = 1.0 - lab.quad.p[2]
    lab.fly(27.0, lab.stream(hold(0.0, 0.0, 1.0)), force_n=(0.0, 0.0, -load))
    assert sag_early > 0.01  # the proportional term alone leaves centimetres
    assert abs(1.0 - lab.quad.p[2]) < 0.01
    assert lab.actuation.thrust_n == pytest.approx(BOLT.weight_n + load, rel=0.02)


@pytest.mark.parametrize("profile", [BOLT, CF21], ids=lambda p: p.name)
def test_yaw_tracks_a_quarter_turn(profile: VehicleProfile) -> None:
    lab = hovering_lab(profile)
    lab.fly(4.0, lab.stream(hold(0.0, 0.0, 1.0, math.pi / 2)))
    assert lab.quad.yaw_rad() == pytest.approx(math.pi / 2, abs=0.02)
    assert math.dist(tuple(lab.quad.p), (0.0, 0.0, 1.0)) < 0.02


def test_acceleration_feed_forward_improves_circle_tracking() -> None:
    radius, omega = 0.5, 2.0  # 1 m/s, 2 m/s² centripetal

    def circle(with_acceleration: bool) -> Callable[[float], FullState]:
        def setpoint(t: float) -> FullState:
            c, s = math.cos(omega * t), math.sin(omega * t)
            a = radius * omega * omega if with_acceleration else 0.0
            return FullState(
                position=(radius * c, radius * s, 1.0),
                velocity=(-radius * omega * s, radius * omega * c, 0.0),
                acceleration=(-a * c, -a * s, 0.0),
            )

        return setpoint

    def rms_error(with_acceleration: bool) -> float:
        lab = hovering_lab(at=(radius, 0.0, 1.0))
        reference = circle(with_acceleration)
        trace: list[tuple[float, Vec3]] = []
        lab.fly(6.0, lab.stream(reference), record=trace)
        errors = [math.dist(p, reference(t).position) ** 2 for t, p in trace if t > 3.0]
        return math.sqrt(sum(errors) / len(errors))

    with_ff, without_ff = rms_error(True), rms_error(False)
    assert with_ff < 0.3 * without_ff
    assert with_ff < 0.03


def test_zero_thrust_gives_zero_torque() -> None:
    controller = MellingerController(BOLT)
    tilted = BodyState(
        (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.2, 0.0, 0.0, math.sqrt(0.96)), (1.0, 0.0, 0.0)
    )
    falling = FullState(position=(0.0, 0.0, 1.0), acceleration=(0.0, 0.0, -3 * GRAVITY_M_S2))
    assert controller.update(tilted, falling) == (0.0, (0.0, 0.0, 0.0))


def test_gains_scale_with_mass_and_keep_attitude_bandwidth() -> None:
    bolt, cf = MellingerGains.for_profile(BOLT), MellingerGains.for_profile(CF21)
    assert bolt.kp_xy == pytest.approx(1.5) and bolt.ki_z == pytest.approx(0.15)
    assert cf.kp_z / bolt.kp_z == pytest.approx(CF21.mass_kg / BOLT.mass_kg)
    for gains, profile in ((bolt, BOLT), (cf, CF21)):
        omegas = [math.sqrt(k / j) for k, j in zip(gains.kr, profile.inertia_kg_m2, strict=True)]
        assert omegas == pytest.approx([25.0, 25.0, 10.0])


# ------------------------------------------------------------------ mixer


def test_mixer_round_trips_unsaturated_commands() -> None:
    mixer = Mixer(BOLT)
    thrust, torque = mixer.wrench(mixer.motor_thrusts(1.3, (0.004, -0.003, 0.001)))
    assert thrust == pytest.approx(1.3)
    assert torque == pytest.approx((0.004, -0.003, 0.001))


def test_mixer_gives_at_most_max_thrust() -> None:
    mixer = Mixer(BOLT)
    thrust, torque = mixer.saturate(2 * BOLT.max_thrust_n, (0.0, 0.0, 0.0))
    assert thrust == pytest.approx(BOLT.max_thrust_n)
    assert torque == pytest.approx((0.0, 0.0, 0.0))


def test_mixer_clips_each_motor_and_keeps_torque_before_thrust() -> None:
    mixer = Mixer(BOLT)
    top = BOLT.max_thrust_n / 4
    motors = mixer.motor_thrusts(BOLT.weight_n, (0.2, 0.0, 0.0))  # far beyond roll authority
    assert all(0.0 <= f <= top for f in motors)
    assert min(motors) == 0.0 and max(motors) == pytest.approx(top)
    thrust, torque = mixer.saturate(BOLT.weight_n, (0.2, 0.0, 0.0))
    assert 0.0 < torque[0] < 0.2
    # At full thrust a modest torque is kept whole and the collective thrust gives way.
    thrust, torque = mixer.saturate(BOLT.max_thrust_n, (0.01, 0.0, 0.0))
    assert torque == pytest.approx((0.01, 0.0, 0.0))
    assert thrust < BOLT.max_thrust_n


# ------------------------------------------------------------------ high-level commander


def test_planner_is_rest_to_rest_and_turns_the_short_way() -> None:
    planner = HighLevelCommander()
    assert planner.setpoint(0.0) is None
    planner.go_to((1.0, 2.0, 3.0), -3.0, 2.0, 10.0, ((0.0, 0.0, 1.0), 3.0))
    start, middle, end = planner.setpoint(10.0), planner.setpoint(11.0), planner.setpoint(12.5)
    assert start.position == (0.0, 0.0, 1.0) and start.velocity == (0.0, 0.0, 0.0)
    assert middle.position == pytest.approx((0.5, 1.0, 2.0))
    assert middle.yaw_rad == pytest.approx(math.pi)  # 3.0 → −3.0 through π, not through 0
    assert end.position == (1.0, 2.0, 3.0) and end.velocity == (0.0, 0.0, 0.0)
    assert end.yaw_rad == pytest.approx(2 * math.pi - 3.0)
    planner.go_to((0.0, 0.0, -1.0), 0.5, 1.0, 13.0, ((9.0, 9.0, 9.0), 0.0), relative=True)
    assert planner.setpoint(14.0).position == (1.0, 2.0, 2.0)
    with pytest.raises(ValueError, match="duration_s"):
        planner.takeoff(1.0, 0.0, 15.0, ((0.0, 0.0, 0.0), 0.0))


def test_takeoff_reaches_height_in_its_duration_and_landing_stops_the_motors() -> None:
    lab = Lab(Firmware(BOLT), RigidQuad(BOLT, (0.3, -0.2, 0.0), 0.4))
    assert lab.fw.arm(True)
    assert lab.fw.takeoff(1.0, 2.0, lab.t)
    lab.fly(2.0)
    assert lab.quad.p[2] == pytest.approx(1.0, abs=0.05)
    assert lab.quad.p[:2] == pytest.approx([0.3, -0.2], abs=0.01)
    assert lab.quad.yaw_rad() == pytest.approx(0.4, abs=0.01)
    assert lab.fw.status.state is SupervisorState.FLYING
    assert lab.fw.status.priority == "high_level"
    assert lab.fw.land(0.0, 2.0, lab.t)
    lab.fly(2.5)
    assert not lab.actuation.motors_on and lab.actuation.thrust_n == 0.0
    assert lab.fw.status.state is SupervisorState.READY_TO_FLY
    assert lab.quad.p[2] < 0.02


def test_a_second_takeoff_is_refused_until_the_planner_is_idle() -> None:
    lab = Lab(Firmware(BOLT), RigidQuad(BOLT, (0.0, 0.0, 0.0)))
    assert lab.fw.arm(True)
    assert lab.fw.takeoff(1.0, 2.0, lab.t)
    lab.fly(1.0)
    assert not lab.fw.takeoff(0.3, 1.0, lab.t)  # climbing: refused, the climb goes on
    lab.fly(1.5)
    assert lab.quad.p[2] == pytest.approx(1.0, abs=0.05)
    assert not lab.fw.takeoff(0.3, 1.0, lab.t)  # hovering at the goal: refused too
    lab.fly(1.0)
    assert lab.quad.p[2] == pytest.approx(1.0, abs=0.05)
    assert lab.fw.land(0.0, 2.0, lab.t)
    lab.fly(2.5)
    assert lab.fw.takeoff(0.5, 2.0, lab.t)  # landed and idle: a take-off again
    lab.fly(2.5)
    assert lab.quad.p[2] == pytest.approx(0.5, abs=0.05)


def test_low_level_preempts_high_level_until_notify_setpoint_stop() -> None:
    lab = Lab(Firmware(BOLT, requires_arming=False), RigidQuad(BOLT, (0.0, 0.0, 0.0)))
    assert lab.fw.takeoff(1.0, 2.0, lab.t)
    lab.fly(1.0)
    assert lab.fw.send_position(0.5, 0.0, 1.0, 0.0, lab.t)
    assert lab.fw.status.priority == "low_level"
    refused = [
        lab.fw.go_to(0.0, 0.0, 2.0, 0.0, 1.0, lab.t),
        lab.fw.takeoff(2.0, 1.0, lab.t),
        lab.fw.land(0.0, 1.0, lab.t),
        lab.fw.hl_stop(lab.t),
    ]
    assert refused == [False] * 4
    lab.fly(4.0, lambda t: lab.fw.send_position(0.5, 0.0, 1.0, 0.0, t))
    assert math.dist(tuple(lab.quad.p), (0.5, 0.0, 1.0)) < 0.02  # the planner did not resume
    assert lab.fw.notify_setpoint_stop(lab.t)
    assert lab.fw.status.priority == "high_level"
    there = tuple(lab.quad.p)
    lab.fly(0.5)  # the planner holds where the quad was
    assert math.dist(tuple(lab.quad.p), there) < 0.02
    assert lab.fw.go_to(-0.5, 0.0, 1.5, 0.0, 2.0, lab.t)
    lab.fly(3.0)
    assert math.dist(tuple(lab.quad.p), (-0.5, 0.0, 1.5)) < 0.02


def test_stop_setpoint_cuts_the_motors_and_keeps_low_level_priority() -> None:
    lab = hovering_lab()
    lab.fly(0.5, lab.stream(hold(0.0, 0.0, 1.0)))
    assert lab.fw.send_stop(lab.t)
    lab.fly(0.02)
    assert not lab.actuation.motors_on and lab.actuation.thrust_n == 0.0
    assert lab.fw.status.state is SupervisorState.READY_TO_FLY
    assert lab.fw.status.priority == "low_level"
    assert not lab.fw.takeoff(1.0, 2.0, lab.t)
    lab.fly(1.0)  # no watchdog on a quad that is not flying
    assert lab.fw.notify_setpoint_stop(lab.t)  # not flying: the planner stays idle
    lab.fly(0.1)
    assert not lab.actuation.motors_on
    assert lab.fw.status.state is SupervisorState.READY_TO_FLY


def test_high_level_stop_turns_the_motors_off() -> None:
    lab = Lab(Firmware(BOLT, requires_arming=False), RigidQuad(BOLT, (0.0, 0.0, 0.0)))
    assert lab.fw.takeoff(1.0, 2.0, lab.t)
    lab.fly(1.0)
    assert lab.actuation.motors_on
    assert lab.fw.hl_stop(lab.t)
    lab.fly(0.02)
    assert not lab.actuation.motors_on and lab.fw.status.priority == "high_level"


# ------------------------------------------------------------------ supervisor


def test_watchdog_levels_out_holding_height_then_resumes() -> None:
    lab = hovering_lab()
    lab.fly(2.0, lab.stream(hold(0.0, 0.0, 1.0)))
    lab.fly(0.3, lab.stream(hold(0.6, 0.0, 1.0)))  # tilted and moving when the stream stops
    assert lab.quad.tilt_rad() > math.radians(5)
    last_sent = lab.t
    heights: list[float] = []
    lab.fly(0.6, lambda _t: heights.append(lab.quad.p[2]))
    assert lab.fw.status.state is SupervisorState.WARNING_LEVEL_OUT
    assert lab.fw.status.setpoint_age_s == pytest.approx(0.6)
    lab.fly(1.3, lambda _t: heights.append(lab.quad.p[2]))
    assert lab.t - last_sent < 2.0
    assert max(abs(z - 1.0) for z in heights) < 0.03
    assert lab.quad.tilt_rad() < math.radians(0.5)
    assert abs(lab.quad.w[2]) < 0.01
    lab.fly(0.02, lab.stream(hold(0.0, 0.0, 1.0)))
    assert lab.fw.status.state is SupervisorState.FLYING


def test_watchdog_locks_after_two_seconds_until_reset() -> None:
    lab = Lab(Firmware(BOLT), RigidQuad(BOLT, (0.0, 0.0, 1.0)))
    lab.fw.arm(True)
    lab.fly(1.0, lab.stream(hold(0.0, 0.0, 1.0)))
    lab.fly(2.1)
    assert lab.fw.status.locked and lab.fw.status.state is SupervisorState.LOCKED
    assert lab.actuation == Actuation(0.0, (0.0, 0.0, 0.0), False)
    assert not lab.fw.send_position(0.0, 0.0, 1.0, 0.0, lab.t)
    assert not lab.fw.takeoff(1.0, 1.0, lab.t)
    assert not lab.fw.arm(True)
    lab.fly(0.5, lab.stream(hold(0.0, 0.0, 1.0)))
    assert lab.fw.status.locked and lab.actuation.thrust_n == 0.0
    lab.fw.reset()
    assert lab.fw.status.state is SupervisorState.PRE_FLIGHT
    assert lab.fw.arm(True) and lab.fw.status.state is SupervisorState.READY_TO_FLY


def test_emergency_stop_locks_with_zero_thrust() -> None:
    lab = hovering_lab()
    lab.fly(0.5, lab.stream(hold(0.0, 0.0, 1.0)))
    lab.fw.emergency_stop(lab.t)
    lab.fly(0.2, lab.stream(hold(0.0, 0.0, 1.0)))
    status = lab.fw.status
    assert status.locked and not status.armed and status.priority == "none"
    assert lab.actuation.thrust_n == 0.0 and not lab.actuation.motors_on


def test_disarmed_firmware_refuses_setpoints_and_keeps_motors_off() -> None:
    lab = Lab(Firmware(BOLT), RigidQuad(BOLT, (0.0, 0.0, 0.0)))
    assert lab.fw.status.state is SupervisorState.PRE_FLIGHT and not lab.fw.status.armed
    assert not lab.fw.takeoff(1.0, 2.0, lab.t)
    lab.fly(0.5, lab.stream(hold(0.0, 0.0, 1.0)))
    assert lab.actuation.thrust_n == 0.0 and lab.quad.p[2] == 0.0
    assert lab.fw.status.priority == "none"
    lab.fw.arm(True)
    lab.fly(1.0, lab.stream(hold(0.0, 0.0, 1.0)))
    assert lab.fw.status.state is SupervisorState.FLYING
    lab.fw.arm(False)
    lab.fly(0.1, lab.stream(hold(0.0, 0.0, 1.0)))
    assert lab.actuation.thrust_n == 0.0 and lab.fw.status.state is SupervisorState.PRE_FLIGHT


def test_status_reports_setpoint_age_and_thrust() -> None:
    lab = hovering_lab()
    assert lab.fw.status.setpoint_age_s is None and lab.fw.status.priority == "none"
    lab.fw.send_position(0.0, 0.0, 1.0, 0.0, lab.t)
    lab.fly(0.2)
    status = lab.fw.status
    assert status.setpoint_age_s == pytest.approx(0.2)
    assert status.flying and status.armed and not status.locked
    assert status.thrust_n == lab.actuation.thrust_n > 0.0
