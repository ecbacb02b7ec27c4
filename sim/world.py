"""The PyBullet scene of the simulated lab, built from a mission.

One articulated body holds the whole catenary robot: cf1 is its floating base, the cable is
a chain of rigid capsules joined by ball (point-to-point) joints, and cf2 is the last link,
ball-jointed to the cable's end. Both cable ends therefore sit exactly at the quads' centres
of mass, and Featherstone's algorithm keeps every joint closed without iterating — no loop
constraints for the solver to fight, whatever the mass ratio of quad to cable segment. The
quads move only by the thrust and torques applied to them.

The floor is tiled with static slabs, one per rectangle of constant friction, so that the
mission's zones are real surfaces. Bullet multiplies the two bodies' friction coefficients;
the box carries 1.0, so box–floor friction is the tile's and cable–box friction the cable's.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import pybullet

from groundstation.mission.schema import Mission
from groundstation.vehicles import VehicleProfile

Quaternion = tuple[float, float, float, float]
"""(x, y, z, w), as PyBullet takes them."""
_IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)

CABLE_RADIUS_M = 0.004
CABLE_ROLLING_FRICTION_M = 0.005
"""Rolling-friction length of the cable segments (≈ friction × radius, so they slide, not roll)."""
QUAD_HALF_HEIGHT_M = 0.015
_TILE_THICKNESS_M = 0.05
_SEGMENT_INERTIA_FACTOR = 100.0
CABLE_JOINT_DAMPING_N_M_S = 1e-4
"""Damping of the cable's ball joints (N·m·s/rad): the cable's internal (bending) friction."""
_FLOOR_MARGIN_M = 1.0
_ROBOT_GROUP = 1 << 2
"""Collision group of the robot's links: Bullet's default groups are 1 (dynamic bodies) and 2
(static ones), and every default mask includes this bit."""


@dataclass(frozen=True, slots=True)
class WorldSettings:
    """Numerical settings of the scene.

    Attributes:
        physics_rate_hz: physics steps per second (the onboard controllers run at this rate).
        cable_segments: rigid segments in the cable chain. Fewer would be cheaper (every
            contact's rows cost a pass over the whole chain: 12 took a third less physics)
            but move where the box slides or tips: with 12, three cells of 16 of the
            friction sweep (docs/sweeps.md) disagreed with the quasi-static limit, with 14
            one, with 16 none. Longer segments only near the quads kept every cell right
            but propped a landing quad on the floor (docs/simulation.md, "Speed").
        solver_iterations: contact solver iterations per step (joints need none). The
            cable's contacts converge in 6–10, but the box's pivot edge needs more when it
            is rolled: with 15 the drag-then-roll slid instead of tipping on 4 of 8 seeds
            (3 of 8 with 30, both before the box steps closed in level), and a residual
            threshold of 1e-4 nearly doubled the drag's yaw error.
        cable_force_sensors: measure the cable's pull on each quad (the reaction in the ball
            joints at the cable's two ends, :attr:`sim.lab.VehicleTruth.cable_force_n`). Off
            by default: Bullet then runs a second articulated-body pass over the whole chain
            every step, about a quarter of a step in free flight (26 against 20 µs). It only
            observes: the motion is bit-identical with or without it.
    """

    physics_rate_hz: float = 500.0
    cable_segments: int = 16
    solver_iterations: int = 30
    cable_force_sensors: bool = False


@dataclass(frozen=True, slots=True)
class World:
    """Handles of a built scene in one PyBullet client.

    Attributes:
        client: PyBullet physics client id.
        robot: the articulated body (base = cf1, links 0..n-1 = cable, link n = cf2).
        box: the box body.
        tiles: static floor slabs.
        segments: number of cable segments n.
        segment_length_m: length of each segment.
    """

    client: int
    robot: int
    box: int
    tiles: tuple[int, ...]
    segments: int
    segment_length_m: float

    @property
    def cf2_link(self) -> int:
        """Link index of cf2 in the robot body."""
        return self.segments


def _quad_shape(client: int, profile: VehicleProfile) -> int:
    half = 0.7 * profile.arm_length_m
    return pybullet.createCollisionShape(
        pybullet.GEOM_BOX, halfExtents=[half, half, QUAD_HALF_HEIGHT_M], physicsClientId=client
    )


def _joint_positions(points: np.ndarray) -> list[Quaternion]:
    """Each ball joint's position, from cf1's to cf2's, that lays the cable along ``points``:
    its segment's orientation in its parent's frame (cf1 and cf2 level)."""
    orientations = _segment_orientations(points)
    parents, children = [_IDENTITY, *orientations], [*orientations, _IDENTITY]
    return [_relative(parent, child) for parent, child in zip(parents, children, strict=True)]


def _segment_orientations(points: np.ndarray) -> list[Quaternion]:
    """World orientation of each segment: its local z axis along the cable."""
    return [_shortest_arc((b - a) / np.linalg.norm(b - a)) for a, b in itertools.pairwise(points)]


def _shortest_arc(direction: np.ndarray) -> Quaternion:
    """The smallest rotation taking +z onto the unit vector ``direction``: about z × d, by the
    angle between them.

    In closed form, not with scipy's ``Rotation.align_vectors``: importing scipy's rotations
    costs every flight 0.3 s or more. The two agree within 1e-13 (tests/sim/test_world.py).
    """
    x, y, z = (float(value) for value in direction)
    sine = math.hypot(x, y)  # |z × d|
    if sine == 0.0:  # along z: no turn, or half a turn about y (the axis scipy picks)
        return _IDENTITY if z > 0.0 else (0.0, 1.0, 0.0, 0.0)
    half = math.atan2(sine, z) / 2.0
    scale = math.sin(half) / sine
    return (-y * scale, x * scale, 0.0, math.cos(half))


def _relative(parent: Quaternion, child: Quaternion) -> Quaternion:
    """``parent⁻¹ ⊗ child`` (Hamilton product) of unit quaternions: the child's orientation in
    its parent's frame, as a joint's position."""
    px, py, pz, pw = -parent[0], -parent[1], -parent[2], parent[3]
    cx, cy, cz, cw = child
    return (
        pw * cx + px * cw + py * cz - pz * cy,
        pw * cy - px * cz + py * cw + pz * cx,
        pw * cz + px * cy - py * cx + pz * cw,
        pw * cw - px * cx - py * cy - pz * cz,
    )


def build_world(
    mission: Mission,
    profiles: tuple[VehicleProfile, VehicleProfile],
    cable_points: np.ndarray,
    settings: WorldSettings,
    box_pose: tuple[float, float, float],
) -> World:
    """Create a DIRECT PyBullet client holding the mission's lab.

    Args:
        mission: the mission (floor, box, cable, safety geofence).
        profiles: cf1's and cf2's vehicle profiles.
        cable_points: segments + 1 points along the cable from cf1 to cf2, equally spaced;
            cf1 stands at the first, the cable hangs along the rest.
        settings: numerical settings.
        box_pose: box centre-of-mass x, y (m) and yaw (rad), resting on the floor.
    """
    client = pybullet.connect(pybullet.DIRECT)
    pybullet.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    pybullet.setTimeStep(1.0 / settings.physics_rate_hz, physicsClientId=client)
    pybullet.setPhysicsEngineParameter(
        numSolverIterations=settings.solver_iterations,
        deterministicOverlappingPairs=1,
        physicsClientId=client,
    )
    tiles = _build_floor(client, mission)
    box = _build_box(client, mission, box_pose)
    robot = _build_robot(client, mission, profiles, cable_points, settings.cable_segments)
    if settings.cable_force_sensors:
        for joint in (0, settings.cable_segments):
            pybullet.enableJointForceTorqueSensor(robot, joint, True, physicsClientId=client)
    length = mission.cable.length_m / settings.cable_segments
    return World(client, robot, box, tiles, settings.cable_segments, length)


def _build_floor(client: int, mission: Mission) -> tuple[int, ...]:
    """Static slabs whose top faces tile the floor, each rectangle with its own friction."""
    surface = mission.surface
    fence = mission.safety.geofence
    xs = {fence.min_m[0] - _FLOOR_MARGIN_M, fence.max_m[0] + _FLOOR_MARGIN_M}
    ys = {fence.min_m[1] - _FLOOR_MARGIN_M, fence.max_m[1] + _FLOOR_MARGIN_M}
    for zone in surface.zones:
        xs.update((zone.min_m[0], zone.max_m[0]))
        ys.update((zone.min_m[1], zone.max_m[1]))
    lo_x, hi_x = min(xs), max(xs)
    lo_y, hi_y = min(ys), max(ys)
    grid_x = sorted(x for x in xs if lo_x <= x <= hi_x)
    grid_y = sorted(y for y in ys if lo_y <= y <= hi_y)
    tiles = []
    for (x0, x1), (y0, y1) in itertools.product(
        itertools.pairwise(grid_x), itertools.pairwise(grid_y)
    ):
        friction = surface.friction_at((x0 + x1) / 2.0, (y0 + y1) / 2.0)
        half = [(x1 - x0) / 2.0, (y1 - y0) / 2.0, _TILE_THICKNESS_M / 2.0]
        shape = pybullet.createCollisionShape(
            pybullet.GEOM_BOX, halfExtents=half, physicsClientId=client
        )
        centre = [(x0 + x1) / 2.0, (y0 + y1) / 2.0, -_TILE_THICKNESS_M / 2.0]
        tile = pybullet.createMultiBody(0.0, shape, basePosition=centre, physicsClientId=client)
        pybullet.changeDynamics(
            tile, -1, lateralFriction=friction, restitution=0.0, physicsClientId=client
        )
        tiles.append(tile)
    return tuple(tiles)


def _build_box(client: int, mission: Mission, pose: tuple[float, float, float]) -> int:
    width, length, height = mission.box.size_m
    shape = pybullet.createCollisionShape(
        pybullet.GEOM_BOX, halfExtents=[length / 2, width / 2, height / 2], physicsClientId=client
    )
    x, y, yaw = pose
    box = pybullet.createMultiBody(
        mission.box.mass_kg,
        shape,
        basePosition=[x, y, height / 2.0],
        baseOrientation=pybullet.getQuaternionFromEuler([0.0, 0.0, yaw]),
        physicsClientId=client,
    )
    pybullet.changeDynamics(
        box,
        -1,
        lateralFriction=1.0,
        spinningFriction=0.0,
        rollingFriction=0.0,
        restitution=0.0,
        linearDamping=0.0,
        angularDamping=0.0,
        physicsClientId=client,
    )
    return box


def _build_robot(
    client: int,
    mission: Mission,
    profiles: tuple[VehicleProfile, VehicleProfile],
    points: np.ndarray,
    segments: int,
) -> int:
    """cf1 (base) — n cable capsules — cf2, joined by ball joints, laid along ``points``."""
    length = mission.cable.length_m / segments
    mass = mission.cable.linear_density_kg_m * length
    capsule = pybullet.createCollisionShape(
        pybullet.GEOM_CAPSULE,
        radius=CABLE_RADIUS_M,
        height=length - 2.0 * CABLE_RADIUS_M,
        collisionFramePosition=[0.0, 0.0, length / 2.0],
        physicsClientId=client,
    )
    cf1, cf2 = profiles
    links = segments + 1
    # Link j's joint sits at its parent's far end: the base's centre for the first segment,
    # [0, 0, length] in each segment's frame after that; cf2's centre of mass is its joint.
    robot = pybullet.createMultiBody(
        baseMass=cf1.mass_kg,
        baseCollisionShapeIndex=_quad_shape(client, cf1),
        basePosition=points[0].tolist(),
        baseOrientation=[0.0, 0.0, 0.0, 1.0],
        linkMasses=[max(mass, 1e-6)] * segments + [cf2.mass_kg],
        linkCollisionShapeIndices=[capsule] * segments + [_quad_shape(client, cf2)],
        linkVisualShapeIndices=[-1] * links,
        linkPositions=[[0.0, 0.0, 0.0]] + [[0.0, 0.0, length]] * segments,
        linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * links,
        linkInertialFramePositions=[[0.0, 0.0, length / 2.0]] * segments + [[0.0, 0.0, 0.0]],
        linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * links,
        linkParentIndices=list(range(links)),
        linkJointTypes=[pybullet.JOINT_SPHERICAL] * links,
        linkJointAxis=[[0.0, 0.0, 1.0]] * links,
        physicsClientId=client,
    )
    for joint, position in enumerate(_joint_positions(points)):
        pybullet.resetJointStateMultiDof(
            robot, joint, targetValue=list(position), physicsClientId=client
        )
    for joint in range(links):
        # Spherical joints come with a motor; give it no force so the joints swing freely.
        pybullet.setJointMotorControlMultiDof(
            robot,
            joint,
            pybullet.POSITION_CONTROL,
            targetPosition=[0.0, 0.0, 0.0, 1.0],
            positionGain=0.0,
            velocityGain=0.0,
            force=[0.0, 0.0, 0.0],
            physicsClientId=client,
        )
    # Rolling friction stands for the cable's torsional stiffness: a chain of free ball joints
    # would otherwise let each capsule spin about its own axis and roll up the box's edge
    # (or into it) with no sliding friction at all.
    # A thin capsule's inertia about its own axis (m r²/2) is ~10⁵ times smaller than across it,
    # and even its transverse inertia (m L²/12) is so small that a contact impulse on a light
    # segment spins it fast enough to pump energy into the chain (a falling cable hitting the
    # floor gained 1000 J). A hundred times the transverse inertia about every axis keeps it
    # stable; the catenary and the cable's pull depend on the segments' mass, not on this.
    spin = _SEGMENT_INERTIA_FACTOR * max(mass, 1e-6) * length**2 / 12.0
    for joint in range(segments):
        pybullet.changeDynamics(
            robot,
            joint,
            lateralFriction=mission.cable.friction,
            rollingFriction=CABLE_ROLLING_FRICTION_M,
            localInertiaDiagonal=[spin, spin, spin],
            physicsClientId=client,
        )
    # A quad dropped onto the floor from 0.65–0.8 m whipped the cable: segments spun at 80 rad/s,
    # cf2 sank into the floor, and the contact's recovery pumped energy in until the chain
    # flew tens of metres (2 of 38 drops from 0.6–1.5 m). A little joint damping (a segment's
    # swing decays in ≈0.2 s) stops it (0 of 38); it does not change the hanging shape.
    for joint in range(links):
        pybullet.changeDynamics(
            robot, joint, jointDamping=CABLE_JOINT_DAMPING_N_M_S, physicsClientId=client
        )
    for link, profile in ((-1, cf1), (segments, cf2)):
        pybullet.changeDynamics(
            robot,
            link,
            localInertiaDiagonal=list(profile.inertia_kg_m2),
            lateralFriction=1.0,
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=client,
        )
    # The robot's links never collide with one another (its self-collision is off), but the
    # broadphase would still pair every two whose boxes overlap, each cable segment with its
    # neighbours, and the narrowphase would turn each pair down every step. A collision group
    # of its own that its mask leaves out keeps those pairs out of the broadphase; the floor
    # (static) and the box still pair with every link, so no contact changes.
    for link in range(-1, links):
        pybullet.setCollisionFilterGroupMask(
            robot, link, _ROBOT_GROUP, ~_ROBOT_GROUP, physicsClientId=client
        )
    return robot


def cable_joint_positions(world: World) -> np.ndarray:
    """World positions of the cable's segment joints, from cf1's end to cf2's, (n + 1, 3)."""
    states = pybullet.getLinkStates(
        world.robot, list(range(world.segments + 1)), physicsClientId=world.client
    )
    return np.array([state[4] for state in states])
