"""The simulated lab: the API the in-process driver and the tests use.

Build it from a mission, then advance it one mocap frame at a time::

    lab = SimLab(mission, seed=1)
    cf1 = lab.vehicle("cf1")
    cf1.arm()
    cf1.takeoff(0.5, 3.0)
    while lab.time_s < 5.0:
        frame = lab.step_to_next_frame()   # MocapFrame: poses of cf1, cf2, box (some may be absent)
    truth = lab.truth()                    # exact state, cable shape, contacts, pulls if measured

The lab owns its clock: ``step_to_next_frame`` runs the physics (and each quad's onboard
firmware, at the physics rate) up to the next mocap capture time and returns that frame. It
never sleeps; a caller that wants wall-clock pacing waits between frames itself. Commands sent
to a vehicle take effect from the next physics step. Runs are identical for the same mission,
seed and command sequence.

Physics: 500 Hz (the firmware's attitude-loop rate), so each quad's controller runs once per
step, and mocap frames are interpolated to their exact capture times.

At rest: once both quads' motors are off and every body has been still for a while (landed,
or waiting to take off), ``step_to_next_frame`` stops calling the solver and keeps the world as
it is, while the firmware and the mocap go on, until a motor starts. Lying still, the cable's
38 floor contacts cost the solver ~0.4 ms a step for nothing; the lab assumes nothing but its
quads pushes the world (a test that pushes a body itself steps with ``_physics_step``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet

from groundstation.box import tilt_of
from groundstation.mission.plan import initial_vehicle_positions
from groundstation.mission.schema import Mission
from groundstation.vehicles import VehicleProfile, get_profile
from sim.cable_shapes import floor_arc, hanging, resample_polyline
from sim.mocap import BodyPose, EmulatedMocap, MocapFrame
from sim.onboard import Actuation, BodyState, Firmware, FirmwareStatus, FullState
from sim.world import CABLE_RADIUS_M, QUAD_HALF_HEIGHT_M, World, WorldSettings, build_world

VEHICLES = ("cf1", "cf2")
REST_SPEED_M_S = 1e-3
"""Every body slower than this (and :data:`REST_SPIN_RAD_S`) counts as still; bodies lying on
the floor jitter at ~3e-5 m/s and ~1e-3 rad/s in the solver."""
REST_SPIN_RAD_S = 1e-2
REST_STEPS = 25
"""Steps still in a row, motors off, before the world is taken to be at rest (0.05 s at 500 Hz:
a body let go from rest is faster than :data:`REST_SPEED_M_S` after one step)."""


@dataclass(frozen=True, slots=True)
class VehicleTruth:
    """A quad's exact state (world frame, SI).

    Attributes:
        position, velocity: centre of mass (m, m/s).
        quaternion_xyzw: attitude.
        angular_velocity_body: body rates (rad/s).
        thrust_n: collective thrust the motors produce now.
        cable_force_n: force of the cable on the quad at its centre of mass; None unless the
            lab measures it (``WorldSettings(cable_force_sensors=True)``).
    """

    position: np.ndarray
    velocity: np.ndarray
    quaternion_xyzw: np.ndarray
    angular_velocity_body: np.ndarray
    thrust_n: float
    cable_force_n: np.ndarray | None


@dataclass(frozen=True, slots=True)
class BoxTruth:
    """The box's exact state: centre of mass, attitude, velocities, tilt off its face (rad)."""

    position: np.ndarray
    quaternion_xyzw: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    tilt_rad: float


@dataclass(frozen=True, slots=True)
class CableContact:
    """One contact between the cable and the box.

    Attributes:
        segment: cable segment index from cf1's end.
        position: contact point on the box (world, m).
        normal_force_n: contact normal force.
    """

    segment: int
    position: np.ndarray
    normal_force_n: float


@dataclass(frozen=True, slots=True)
class Truth:
    """Everything the simulator knows at one instant."""

    time_s: float
    vehicles: dict[str, VehicleTruth]
    box: BoxTruth
    cable_points: np.ndarray
    contacts: tuple[CableContact, ...]


class SimVehicle:
    """Commands to one simulated quad's firmware, stamped with the lab's clock.

    The methods mirror what a Crazyflie accepts over the radio; each returns what the
    firmware returns (False when it refuses a high-level command).
    """

    def __init__(self, lab: SimLab, firmware: Firmware) -> None:
        self._lab = lab
        self._firmware = firmware

    @property
    def status(self) -> FirmwareStatus:
        """Supervisor state, arming, priority, thrust and setpoint age."""
        return self._firmware.status

    def arm(self, armed: bool = True) -> None:
        """Arm (or disarm) the motors."""
        self._firmware.arm(armed)

    def send_full_state(self, setpoint: FullState) -> None:
        """Low-level full-state setpoint (outranks the high-level commander)."""
        self._firmware.send_full_state(setpoint, self._lab.time_s)

    def send_position(self, x: float, y: float, z: float, yaw_rad: float) -> None:
        """Low-level position setpoint."""
        self._firmware.send_position(x, y, z, yaw_rad, self._lab.time_s)

    def send_stop(self) -> None:
        """Low-level stop setpoint: motors off."""
        self._firmware.send_stop(self._lab.time_s)

    def notify_setpoint_stop(self) -> None:
        """Hand control back to the high-level commander."""
        self._firmware.notify_setpoint_stop(self._lab.time_s)

    def takeoff(self, height_m: float, duration_s: float) -> bool:
        """High-level take-off to an absolute height."""
        return self._firmware.takeoff(height_m, duration_s, self._lab.time_s)

    def land(self, height_m: float, duration_s: float) -> bool:
        """High-level land to a height; the motors stop when it ends."""
        return self._firmware.land(height_m, duration_s, self._lab.time_s)

    def go_to(self, x: float, y: float, z: float, yaw_rad: float, duration_s: float) -> bool:
        """High-level go-to an absolute position and yaw."""
        return self._firmware.go_to(x, y, z, yaw_rad, duration_s, self._lab.time_s)

    def hl_stop(self) -> bool:
        """High-level stop: the commander's plan ends and the motors stop."""
        return self._firmware.hl_stop(self._lab.time_s)

    def emergency_stop(self) -> None:
        """Motors off and locked until reset."""
        self._firmware.emergency_stop(self._lab.time_s)

    def reset(self) -> None:
        """Reboot the firmware (the only way out of LOCKED)."""
        self._firmware.reset()


class SimLab:
    """Two simulated quads, their cable, the box, the floor and the mocap of one mission.

    Args:
        mission: the mission to build (vehicles, cable, box, floor, mocap settings).
        seed: seeds the mocap noise and dropouts.
        settings: physics settings.
        start_positions: cf1 and cf2 start positions (m); default the mission's (on the floor).
        cable_points: a polyline from cf1 to cf2 the cable starts along (its length is the
            cable's); default: hanging as a catenary when both quads start in the air, else
            lying on the floor in an arc bowed away from the box.
        box_pose: box x, y (m) and yaw (rad); default the mission's.
    """

    def __init__(
        self,
        mission: Mission,
        *,
        seed: int = 0,
        settings: WorldSettings | None = None,
        start_positions: tuple[np.ndarray, np.ndarray] | None = None,
        cable_points: np.ndarray | None = None,
        box_pose: tuple[float, float, float] | None = None,
    ) -> None:
        self.mission = mission
        self.settings = settings = settings or WorldSettings()
        self.profiles: tuple[VehicleProfile, VehicleProfile] = (
            get_profile(mission.vehicle("cf1").profile),
            get_profile(mission.vehicle("cf2").profile),
        )
        if box_pose is None:
            box_pose = (*mission.box.initial_position_m, mission.box.initial_yaw_rad)
        starts = start_positions or initial_vehicle_positions(mission)
        starts = tuple(np.array(p, dtype=float) for p in starts)
        points = self._initial_cable(starts, cable_points, box_pose)
        self.world: World = build_world(mission, self.profiles, points, settings, box_pose)
        self._dt = 1.0 / settings.physics_rate_hz
        self._steps = 0
        self._still_steps = 0
        self.rest_steps = 0
        """Physics steps skipped because the world was at rest (see the module's docstring)."""
        self._firmware = tuple(
            Firmware(
                profile, requires_arming=profile.requires_arming, rate_hz=settings.physics_rate_hz
            )
            for profile in self.profiles
        )
        self._vehicles = {
            name: SimVehicle(self, firmware)
            for name, firmware in zip(VEHICLES, self._firmware, strict=True)
        }
        # Let each firmware see where it stands, so it can plan a take-off before any step.
        self._states = self._read_states()
        self._actuation: list[Actuation | None] = [
            firmware.step(state, 0.0)
            for firmware, state in zip(self._firmware, self._states, strict=True)
        ]
        spec = mission.mocap
        self.mocap = EmulatedMocap(
            spec.rate_hz,
            noise_std_m=spec.noise_std_m,
            latency_s=spec.latency_s,
            dropout_rate=spec.dropout_rate,
            seed=seed,
        )
        self.mocap.record(0.0, self._poses())

    # --- set-up -------------------------------------------------------------------------

    def _initial_cable(
        self,
        starts: tuple[np.ndarray, ...],
        cable_points: np.ndarray | None,
        box_pose: tuple[float, float, float],
    ) -> np.ndarray:
        length = self.mission.cable.length_m
        count = self.settings.cable_segments + 1
        if cable_points is not None:
            return resample_polyline(np.asarray(cable_points, dtype=float), count)
        floor = QUAD_HALF_HEIGHT_M + 0.01
        if min(starts[0][2], starts[1][2]) > floor:
            dense = hanging(starts[0], starts[1], length)
            if dense[:, 2].min() > CABLE_RADIUS_M:
                return resample_polyline(dense, count)
        a, b = (np.array([p[0], p[1], QUAD_HALF_HEIGHT_M]) for p in starts)
        middle = (a + b) / 2.0
        away = middle - np.array([box_pose[0], box_pose[1], middle[2]])
        if np.linalg.norm(away[:2]) < 1e-6:
            away = np.array([-(b - a)[1], (b - a)[0], 0.0])
        dense = floor_arc(a, b, length, CABLE_RADIUS_M, away)
        dense[0], dense[-1] = a, b
        return resample_polyline(dense, count)

    # --- the API ------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        """Simulated time since the lab was built (s)."""
        return self._steps * self._dt

    def vehicle(self, name: str) -> SimVehicle:
        """Commands to ``cf1`` or ``cf2``."""
        try:
            return self._vehicles[name]
        except KeyError:
            raise KeyError(f"no vehicle '{name}' (vehicles: cf1, cf2)") from None

    def step_to_next_frame(self) -> MocapFrame:
        """Run physics and firmware to the next mocap capture time; return that frame."""
        due_s, dt = self.mocap.next_due_s, self._dt
        while self._steps * dt < due_s:
            self._physics_step(may_rest=True)
        return self.mocap.capture()

    def run_for(self, duration_s: float) -> MocapFrame:
        """Advance frame by frame for ``duration_s``; return the last frame."""
        end = self.time_s + duration_s
        frame = self.step_to_next_frame()
        while self.time_s < end - 1e-9:
            frame = self.step_to_next_frame()
        return frame

    def truth(self) -> Truth:
        """The exact state of everything, now."""
        client, robot, n = self.world.client, self.world.robot, self.world.segments
        vehicles = {}
        for index, name in enumerate(VEHICLES):
            state = self._states[index]
            actuation = self._actuation[index]
            vehicles[name] = VehicleTruth(
                position=np.array(state.position),
                velocity=np.array(state.velocity),
                quaternion_xyzw=np.array(state.quaternion_xyzw),
                angular_velocity_body=np.array(state.angular_velocity_body),
                thrust_n=actuation.thrust_n if actuation else 0.0,
                cable_force_n=(
                    self._cable_force(index) if self.settings.cable_force_sensors else None
                ),
            )
        position, orientation = pybullet.getBasePositionAndOrientation(
            self.world.box, physicsClientId=client
        )
        velocity, spin = pybullet.getBaseVelocity(self.world.box, physicsClientId=client)
        box = BoxTruth(
            np.array(position),
            np.array(orientation),
            np.array(velocity),
            np.array(spin),
            tilt_of(orientation),
        )
        contacts = tuple(
            CableContact(point[3], np.array(point[6]), point[9])
            for point in pybullet.getContactPoints(robot, self.world.box, physicsClientId=client)
            if 0 <= point[3] < n
        )
        states = pybullet.getLinkStates(robot, list(range(n + 1)), physicsClientId=client)
        cable = np.array([state[4] for state in states])
        return Truth(self.time_s, vehicles, box, cable, contacts)

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if pybullet.isConnected(self.world.client):
            pybullet.disconnect(self.world.client)

    # --- the loop -----------------------------------------------------------------------

    def _read_states(self) -> tuple[BodyState, BodyState]:
        """cf1 and cf2 as their onboard estimators see them (the exact state: mocap-grade)."""
        client, robot = self.world.client, self.world.robot
        position, q = pybullet.getBasePositionAndOrientation(robot, client)
        velocity, omega = pybullet.getBaseVelocity(robot, client)
        cf1 = BodyState(position, velocity, q, rotate_into_body(q, omega))
        link = pybullet.getLinkState(robot, self.world.cf2_link, 1, 0, client)
        cf2 = BodyState(link[0], link[6], link[1], rotate_into_body(link[1], link[7]))
        return cf1, cf2

    def _physics_step(self, *, may_rest: bool = False) -> None:
        """One physics step: each quad's firmware, its thrust and torques, then the solver.

        This is the simulator's inner loop (500 times per simulated second): plain floats,
        no numpy, each body's state read once per step. With ``may_rest``, a world at rest
        with the motors off is left as it is (the solver is not called).
        """
        client, robot = self.world.client, self.world.robot
        now = self.time_s
        world_frame = pybullet.WORLD_FRAME
        links = (-1, self.world.cf2_link)
        motors_on = False
        for index in (0, 1):
            state = self._states[index]
            actuation = self._firmware[index].step(state, now)
            self._actuation[index] = actuation
            if not actuation.motors_on:
                continue
            motors_on = True
            x, y, z, w = q = state.quaternion_xyzw
            thrust = actuation.thrust_n
            force = (2.0 * (x * z + w * y) * thrust, 2.0 * (y * z - w * x) * thrust,
                     (1.0 - 2.0 * (x * x + y * y)) * thrust)  # fmt: skip
            torque = rotate_into_world(q, actuation.torque_body_nm)
            link = links[index]
            pybullet.applyExternalForce(robot, link, force, state.position, world_frame, client)
            pybullet.applyExternalTorque(robot, link, torque, world_frame, client)
        if motors_on:
            self._still_steps = 0
        elif may_rest and self._still_steps >= REST_STEPS:
            self.rest_steps += 1
            self._advance()
            return
        pybullet.stepSimulation(client)
        self._states = self._read_states()
        if not motors_on:
            self._still_steps = self._still_steps + 1 if self._all_still() else 0
        self._advance()

    def _advance(self) -> None:
        """The clock one step on; mocap interpolates between the two steps around each
        frame's pose time, so the poses are recorded only there."""
        self._steps = steps = self._steps + 1
        if self.mocap.wants_poses_after(steps, self._dt):
            self.mocap.record(steps * self._dt, self._poses())

    def _all_still(self) -> bool:
        """Whether every body (both quads, each cable segment, the box) moves slower than
        :data:`REST_SPEED_M_S` and turns slower than :data:`REST_SPIN_RAD_S`."""
        client, robot, n = self.world.client, self.world.robot, self.world.segments
        motions = [
            pybullet.getBaseVelocity(robot, client),
            pybullet.getBaseVelocity(self.world.box, client),
        ]
        links = pybullet.getLinkStates(robot, list(range(n + 1)), 1, 0, client)
        motions.extend((link[6], link[7]) for link in links)
        return all(
            math.hypot(*velocity) < REST_SPEED_M_S and math.hypot(*spin) < REST_SPIN_RAD_S
            for velocity, spin in motions
        )

    def _poses(self) -> dict[str, BodyPose]:
        cf1, cf2 = self._states
        box = pybullet.getBasePositionAndOrientation(self.world.box, self.world.client)
        return {
            "cf1": BodyPose(cf1.position, cf1.quaternion_xyzw),
            "cf2": BodyPose(cf2.position, cf2.quaternion_xyzw),
            "box": BodyPose(*box),
        }

    def _cable_force(self, index: int) -> np.ndarray:
        """Force of the cable on a quad, from the reaction in the joint at that end (world, N)."""
        client, robot, n = self.world.client, self.world.robot, self.world.segments
        joint = 0 if index == 0 else n
        reaction = pybullet.getJointStateMultiDof(robot, joint, physicsClientId=client)[2][:3]
        # The reaction is the force on the joint's child link, in that link's frame: at cf2's
        # joint the child is cf2 itself; at cf1's joint it is the first segment, pulled by cf1.
        orientation = pybullet.getLinkState(robot, joint, physicsClientId=client)[1]
        force = np.array(rotate_into_world(orientation, reaction))
        return force if index == 1 else -force


def rotate_into_world(q: tuple[float, ...], v: tuple[float, ...]) -> tuple[float, float, float]:
    """R(q) v for a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    vx, vy, vz = v
    # v + 2 w (u × v) + 2 u × (u × v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (
        vx + 2.0 * (w * cx + y * cz - z * cy),
        vy + 2.0 * (w * cy + z * cx - x * cz),
        vz + 2.0 * (w * cz + x * cy - y * cx),
    )


def rotate_into_body(q: tuple[float, ...], v: tuple[float, ...]) -> tuple[float, float, float]:
    """R(q)ᵀ v for a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return rotate_into_world((-x, -y, -z, w), v)
