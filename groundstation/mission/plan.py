"""A mission's plan resolved into concrete steps: paths, contacts, expected box poses.

Each step of the file becomes a :class:`PlannedStep` that knows where the box should be when
it starts and ends, the box's path (drag) or tip sequence (roll), the contact geometry and the
pull budget there. ``auto`` steps are resolved to drag or roll here, by the quasi-static test
at the friction under the box. Pure: the station, the checker and the tests all read the same
resolved plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.box import BoxGeometry, ContactGeometry
from groundstation.feasibility import PullBudget, choose_action, leg_length_m, pull_budget
from groundstation.mission.schema import (
    ArcSpec,
    AutoStep,
    BoxPathSpec,
    ContactSpec,
    DragStep,
    HoldStep,
    LandStep,
    LineSpec,
    Mission,
    MoveStep,
    RollStep,
    Step,
    TakeoffStep,
    default_drag_contact,
    default_roll_contact,
)
from groundstation.trajectories import Arc, Line, Trajectory, Waypoints
from groundstation.vehicles import VehicleProfile, get_profile

QUARTER_TURN = math.pi / 2


@dataclass(frozen=True, slots=True)
class BoxPose:
    """Box resting on the floor: centre-of-mass xy (m, world) and yaw (rad)."""

    x_m: float
    y_m: float
    yaw_rad: float

    def distance_to(self, other: BoxPose) -> float:
        """Horizontal distance between two poses (m)."""
        return math.hypot(other.x_m - self.x_m, other.y_m - self.y_m)


@dataclass(frozen=True, slots=True)
class RollSequence:
    """Tip the box ``faces`` times over its front edge along ``heading_rad``.

    Attributes:
        heading_rad: world direction of travel (rad).
        faces: whole quarter turns.
        final_tip_rad: tip left at the end when the angle is not a whole number of faces.
        duration_per_face_s: time for each quarter turn (s).
    """

    heading_rad: float
    faces: int
    final_tip_rad: float
    duration_per_face_s: float


@dataclass(frozen=True, slots=True)
class PlannedStep:
    """One resolved plan step.

    Attributes:
        index: position in the file's plan (0-based).
        action: takeoff, move, drag, roll, hold or land (``auto`` already resolved).
        spec: the step as written.
        duration_s: nominal duration (s) once in the action state.
        box_start / box_end: expected box pose around the step.
        box_path: box centre-of-mass path (drag).
        roll: tip sequence (roll).
        contact: contact geometry (drag, roll).
        budget: pull budget at the start of the step (drag, roll).
        friction: floor friction under the box at the start.
        reason: why an ``auto`` step chose its action (empty otherwise).
    """

    index: int
    action: str
    spec: Step
    duration_s: float
    box_start: BoxPose
    box_end: BoxPose
    box_path: Trajectory | None = None
    roll: RollSequence | None = None
    contact: ContactGeometry | None = None
    budget: PullBudget | None = None
    friction: float = 0.0
    reason: str = ""


def box_geometry(mission: Mission) -> BoxGeometry:
    """The mission's box as a geometry object (size is width, length, height)."""
    width, length, height = mission.box.size_m
    return BoxGeometry(width, length, height, mission.box.mass_kg)


def vehicle_profiles(mission: Mission) -> tuple[VehicleProfile, VehicleProfile]:
    """Profiles of cf1 and cf2."""
    return get_profile(mission.vehicle("cf1").profile), get_profile(mission.vehicle("cf2").profile)


def contact_geometry(mission: Mission, contact: ContactSpec) -> ContactGeometry:
    """A contact spec with its leg length filled in from the cable."""
    box = box_geometry(mission)
    leg = contact.leg_length_m or leg_length_m(box, mission.cable.length_m)
    return ContactGeometry(contact.gamma_rad, contact.alpha_rad, contact.height_m, leg)


def build_plan(mission: Mission) -> tuple[PlannedStep, ...]:
    """Resolve every step, chaining the box's expected pose from one step to the next."""
    pose = BoxPose(*mission.box.initial_position_m, mission.box.initial_yaw_rad)
    steps = []
    for index, spec in enumerate(mission.plan):
        step = _plan_step(mission, index, spec, pose)
        steps.append(step)
        pose = step.box_end
    return tuple(steps)


def _plan_step(mission: Mission, index: int, spec: Step, pose: BoxPose) -> PlannedStep:
    friction = mission.surface.friction_at(pose.x_m, pose.y_m)
    match spec:
        case TakeoffStep() | MoveStep() | HoldStep() | LandStep():
            return PlannedStep(
                index, spec.action, spec, spec.duration_s, pose, pose, friction=friction
            )
        case DragStep():
            return _drag(mission, index, spec, pose, spec.path, spec.contact, friction, "")
        case RollStep():
            heading = pose.yaw_rad if spec.heading_rad is None else spec.heading_rad
            return _roll(
                mission,
                index,
                spec,
                pose,
                heading,
                spec.total_angle_rad,
                spec.duration_per_face_s,
                spec.contact,
                "",
            )
        case AutoStep():
            return _auto(mission, index, spec, pose, friction)
    raise AssertionError(f"unhandled step {spec!r}")


def _budget(mission: Mission, contact: ContactGeometry, friction: float) -> PullBudget:
    return pull_budget(
        box_geometry(mission),
        friction,
        contact,
        vehicle_profiles(mission),
        mission.cable.length_m,
        mission.cable.linear_density_kg_m,
    )


def _drag(
    mission: Mission,
    index: int,
    spec: Step,
    pose: BoxPose,
    path_spec: BoxPathSpec,
    contact_spec: ContactSpec,
    friction: float,
    reason: str,
) -> PlannedStep:
    height = mission.box.size_m[2] / 2.0
    path = box_path(path_spec, pose, height)
    end = path.sample(path.duration_s)
    contact = contact_geometry(mission, contact_spec)
    return PlannedStep(
        index,
        "drag",
        spec,
        path.duration_s,
        pose,
        BoxPose(float(end.position[0]), float(end.position[1]), end.yaw_rad),
        box_path=path,
        contact=contact,
        budget=_budget(mission, contact, friction),
        friction=friction,
        reason=reason,
    )


def _roll(
    mission: Mission,
    index: int,
    spec: Step,
    pose: BoxPose,
    heading: float,
    angle: float,
    duration_per_face: float,
    contact_spec: ContactSpec,
    reason: str,
) -> PlannedStep:
    faces = math.floor(angle / QUARTER_TURN + 1e-9)
    leftover = max(angle - faces * QUARTER_TURN, 0.0)
    if leftover > math.pi / 4:  # past the balance point the box falls onto the next face
        faces, leftover = faces + 1, 0.0
    end = roll_face_starts(box_geometry(mission), pose, heading, faces + 1)[-1][1]
    friction = pivot_friction(mission, pose, heading)
    contact = contact_geometry(mission, contact_spec)
    sequence = RollSequence(heading, faces, leftover, duration_per_face)
    duration = duration_per_face * (faces + (1 if leftover else 0))
    return PlannedStep(
        index,
        "roll",
        spec,
        duration,
        pose,
        end,
        roll=sequence,
        contact=contact,
        budget=_budget(mission, contact, friction),
        friction=friction,
        reason=reason,
    )


def _auto(
    mission: Mission, index: int, spec: AutoStep, pose: BoxPose, friction: float
) -> PlannedStep:
    heading = math.atan2(spec.target_m[1] - pose.y_m, spec.target_m[0] - pose.x_m)
    drag_budget = _budget(mission, contact_geometry(mission, spec.drag_contact), friction)
    roll_friction = pivot_friction(mission, pose, heading)
    roll_budget = _budget(mission, contact_geometry(mission, spec.roll_contact), roll_friction)
    action, reason = choose_action(drag_budget, roll_budget)
    target = BoxPose(*spec.target_m, 0.0)
    contact = spec.drag_contact if action == "drag" else spec.roll_contact
    return _toward(mission, index, spec, pose, target, action, contact, spec.duration_s, reason)


def _toward(
    mission: Mission,
    index: int,
    spec: Step,
    pose: BoxPose,
    target: BoxPose,
    action: str,
    contact: ContactSpec,
    duration_s: float,
    reason: str,
) -> PlannedStep:
    """A drag along the straight line to ``target``, or as many rolls as cover the distance."""
    if action == "drag":
        line = LineSpec(
            type="line",
            start_m=(pose.x_m, pose.y_m),
            end_m=(target.x_m, target.y_m),
            duration_s=duration_s,
        )
        friction = mission.surface.friction_at(pose.x_m, pose.y_m)
        return _drag(mission, index, spec, pose, line, contact, friction, reason)
    heading = math.atan2(target.y_m - pose.y_m, target.x_m - pose.x_m)
    _, length, height = mission.box.size_m
    faces = max(1, round(pose.distance_to(target) / ((length + height) / 2.0)))
    return _roll(
        mission,
        index,
        spec,
        pose,
        heading,
        faces * QUARTER_TURN,
        duration_s / faces,
        contact,
        reason,
    )


def switch_action(mission: Mission, step: PlannedStep, box: BoxPose) -> PlannedStep:
    """The same box step done the other way: a drag becomes rolls, a roll a drag.

    The box goes from where it is now (``box``) to where the step was to leave it, by the
    other action with that action's default contact (an ``auto`` step's own contacts), in
    the step's nominal time. For the operator's "switch" control.

    Raises:
        ValueError: the step is not a drag or a roll.
    """
    if step.action not in ("drag", "roll"):
        raise ValueError(f"step {step.index + 1} is a {step.action}, not a drag or a roll")
    action = "roll" if step.action == "drag" else "drag"
    spec = step.spec
    if isinstance(spec, AutoStep):
        contact = spec.roll_contact if action == "roll" else spec.drag_contact
    else:
        contact = default_roll_contact() if action == "roll" else default_drag_contact()
    reason = f"switched from {step.action} by the operator"
    duration = max(step.duration_s, 1.0)
    return _toward(mission, step.index, spec, box, step.box_end, action, contact, duration, reason)


def roll_face_starts(
    box: BoxGeometry, start: BoxPose, heading_rad: float, faces: int
) -> list[tuple[BoxGeometry, BoxPose]]:
    """The box (as it stands) and its pose at the start of each of ``faces`` quarter turns.

    Each turn about the front-bottom edge swaps the box's extents along the heading and up,
    and moves its centre of mass by half their sum.
    """
    result = []
    pose = start
    for _ in range(faces):
        result.append((box, pose))
        travel = (box.length_m + box.height_m) / 2.0
        pose = BoxPose(
            pose.x_m + travel * math.cos(heading_rad),
            pose.y_m + travel * math.sin(heading_rad),
            pose.yaw_rad,
        )
        box = BoxGeometry(box.width_m, box.height_m, box.length_m, box.mass_kg)
    return result


def pivot_friction(mission: Mission, pose: BoxPose, heading_rad: float) -> float:
    """Friction under the edge a box resting at ``pose`` tips over when rolled along a heading.

    While the box tips, only that edge touches the floor, so its friction is what resists.
    """
    reach = mission.box.size_m[1] / 2.0
    x = pose.x_m + reach * math.cos(heading_rad)
    y = pose.y_m + reach * math.sin(heading_rad)
    return mission.surface.friction_at(x, y)


def initial_vehicle_positions(mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """Where cf1 and cf2 stand before take-off (world, m).

    Positions given in the file win; otherwise the vehicles stand on the floor 0.6 m apart,
    0.8 m behind the box (against its x axis), cf1 on the box's right (-y) side.
    """
    box = mission.box
    yaw = box.initial_yaw_rad
    forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    behind = np.array([*box.initial_position_m, 0.0]) - 0.8 * forward
    defaults = (behind - 0.3 * left, behind + 0.3 * left)
    given = (mission.vehicle("cf1").initial_position_m, mission.vehicle("cf2").initial_position_m)
    return tuple(  # type: ignore[return-value]
        default if position is None else np.array(position, dtype=float)
        for default, position in zip(defaults, given, strict=True)
    )


def box_path(spec: BoxPathSpec, start: BoxPose, height_m: float) -> Trajectory:
    """The box's centre-of-mass path for a path spec; lines without a start begin at the box."""
    match spec:
        case LineSpec():
            begin = spec.start_m or (start.x_m, start.y_m)
            return Line(
                np.array([*begin, height_m]),
                np.array([*spec.end_m, height_m]),
                spec.duration_s,
                spec.timing,
                spec.yaw_rad,
            )
        case ArcSpec():
            return Arc(
                np.array([*spec.center_m, height_m]),
                spec.radius_m,
                spec.start_angle_rad,
                spec.sweep_rad,
                spec.duration_s,
                spec.timing,
                spec.yaw_rad,
            )
    points = np.array([[x, y, height_m] for x, y in spec.points_m])
    return Waypoints(points, np.array(spec.times_s), spec.yaw_rad)
