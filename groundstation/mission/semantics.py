"""Rules that need several mission sections at once: geometry errors and physics warnings.

:func:`check_geometry` raises on what cannot be flown at all (a cable shorter than the gap it
must bridge, a contact above the box, a path through the geofence). :func:`physics_warnings`
lists what can be flown but will not work as written (too little spare thrust to drag or tip,
a box that slides where it should tip, a near-taut span, setpoints the safety layer will clamp).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from groundstation.box import (
    BoxGeometry,
    BoxReference,
    quad_offsets,
    quad_target,
    reference_along,
    tipping_reference,
)
from groundstation.box import pivot_point as box_pivot
from groundstation.constants import GRAVITY_M_S2
from groundstation.formation import sag_profile
from groundstation.mission.plan import (
    PlannedStep,
    box_geometry,
    build_plan,
    initial_vehicle_positions,
    roll_face_starts,
    vehicle_profiles,
)
from groundstation.mission.schema import (
    ContactSpec,
    DragStep,
    Mission,
    MoveStep,
    RollStep,
    TakeoffStep,
)
from groundstation.mission.source import Finding, LoadedMission, Path_
from groundstation.trajectories import TipProfile

_URI_SCHEMES = {
    "sim": ("sim://",),
    "crazyflie": ("radio://", "udp://", "usb://"),
    "mavlink": ("udp:", "udpin:", "udpout:", "tcp:", "tcpin:", "serial:", "/dev/", "COM"),
}
_PATH_START_TOLERANCE_M = 0.05
_SAMPLE_PERIOD_S = 0.05
_MIN_THRUST_MARGIN = 1.3


def check_geometry(loaded: LoadedMission) -> None:
    """Raise the first error that makes the mission impossible to fly.

    Raises:
        MissionError: located at the offending field.
    """
    mission = loaded.mission
    _check_fleet(loaded)
    _check_plan_order(loaded)
    for index, spec in enumerate(mission.plan):
        path: Path_ = ("plan", index)
        match spec:
            case MoveStep():
                if spec.span_m >= mission.cable.length_m:
                    raise loaded.error(
                        (*path, "span_m"),
                        f"span {spec.span_m:g} m is not shorter "
                        f"than the {mission.cable.length_m:g} m cable",
                    )
                if spec.lowest_point_m[2] < 0.0:
                    raise loaded.error((*path, "lowest_point_m"), "lowest point is below the floor")
            case TakeoffStep():
                if spec.height_m >= mission.safety.geofence.max_m[2]:
                    raise loaded.error((*path, "height_m"), "take-off height is above the geofence")
        for name in ("contact", "drag_contact", "roll_contact"):
            contact = getattr(spec, name, None)
            if isinstance(contact, ContactSpec):
                _check_contact(loaded, contact, (*path, name))
    for step in build_plan(mission):
        for what, point in _step_points(mission, step):
            if not mission.safety.geofence.contains(tuple(point)):
                where = ", ".join(f"{v:.2f}" for v in point)
                raise loaded.error(("plan", step.index), f"{what} leaves the geofence at ({where})")


def _check_fleet(loaded: LoadedMission) -> None:
    mission = loaded.mission
    fleet = mission.fleet
    if fleet.vehicles[0].name == fleet.vehicles[1].name:
        message = f"both vehicles are named {fleet.vehicles[1].name}: name them cf1 and cf2"
        raise loaded.error(("fleet", "vehicles", 1, "name"), message)
    for index, vehicle in enumerate(fleet.vehicles):
        path: Path_ = ("fleet", "vehicles", index)
        schemes = _URI_SCHEMES[fleet.driver]
        if vehicle.uri is None and fleet.driver != "sim":
            raise loaded.error(path, f"{vehicle.name} needs a uri for the {fleet.driver} driver")
        if vehicle.uri is not None and not vehicle.uri.startswith(schemes):
            raise loaded.error(
                (*path, "uri"),
                f"'{vehicle.uri}' is not a {fleet.driver} uri (starts with {' or '.join(schemes)})",
            )
        position = vehicle.initial_position_m
        if position is not None and not mission.safety.geofence.contains(position):
            raise loaded.error((*path, "initial_position_m"), "outside the geofence")
    cable_share = mission.cable.linear_density_kg_m * GRAVITY_M_S2 * mission.cable.length_m / 2
    for profile in vehicle_profiles(mission):
        needed = profile.weight_n + cable_share
        if profile.max_thrust_n <= needed:
            message = (
                f"a {profile.name} cannot lift itself and half this cable: needs "
                f"{needed:.2f} N, has {profile.max_thrust_n:.2f} N"
            )
            raise loaded.error(("cable", "linear_density_kg_m"), message)
    cf1, cf2 = initial_vehicle_positions(mission)
    gap = float(np.linalg.norm(cf2 - cf1))
    if gap >= mission.cable.length_m:
        raise loaded.error(
            ("fleet", "vehicles"),
            f"the vehicles start {gap:.2f} m apart but the "
            f"cable is {mission.cable.length_m:g} m long",
        )
    bodies = list(mission.mocap.bodies.values())
    if len(set(bodies)) != len(bodies):
        raise loaded.error(("mocap", "bodies"), "two bodies share one mocap name")


def _check_plan_order(loaded: LoadedMission) -> None:
    airborne = False
    for index, spec in enumerate(loaded.mission.plan):
        if spec.action == "takeoff":
            if airborne:
                raise loaded.error(("plan", index, "action"), "take-off while already flying")
            airborne = True
        elif spec.action == "land":
            airborne = False
        elif not airborne:
            raise loaded.error(("plan", index, "action"), f"'{spec.action}' before any take-off")


def _check_contact(loaded: LoadedMission, contact: ContactSpec, path: Path_) -> None:
    mission = loaded.mission
    box = box_geometry(mission)
    if contact.height_m > box.height_m:
        raise loaded.error(
            (*path, "height_m"),
            f"contact height {contact.height_m:g} m is above the box's {box.height_m:g} m top",
        )
    longest = (mission.cable.length_m - box.width_m) / 2.0
    if contact.leg_length_m is not None and contact.leg_length_m > longest:
        raise loaded.error(
            (*path, "leg_length_m"),
            f"legs of {contact.leg_length_m:g} m need "
            f"more cable than there is (at most {longest:.3f} m each)",
        )


def physics_warnings(loaded: LoadedMission) -> list[Finding]:
    """Everything physics or the safety layer says will not go as the file asks."""
    mission = loaded.mission
    found: list[Finding] = []
    length = mission.cable.length_m
    ratio = mission.safety.max_span_ratio
    floor = mission.safety.min_altitude_m
    for step in build_plan(mission):
        path: Path_ = ("plan", step.index)
        spec = step.spec
        if isinstance(spec, MoveStep):
            if spec.span_m > ratio * length:
                message = f"span {spec.span_m:g} m is near-taut; it will be clamped to {ratio:g} L"
                found.append(loaded.warning((*path, "span_m"), message))
            sag = sag_profile(min(spec.span_m, ratio * length), length).sag_m
            if spec.lowest_point_m[2] + sag < floor:
                message = f"quads would fly below the {floor:g} m minimum altitude"
                found.append(loaded.warning((*path, "lowest_point_m"), message))
        if isinstance(spec, TakeoffStep) and spec.height_m < floor:
            message = f"below the {floor:g} m minimum altitude"
            found.append(loaded.warning((*path, "height_m"), message))
        if step.budget is not None:
            found.extend(loaded.warning(path, message) for message in pull_warnings(step, floor))
        if isinstance(spec, DragStep) and step.box_path is not None:
            start = step.box_path.sample(0.0).position
            offset = math.hypot(start[0] - step.box_start.x_m, start[1] - step.box_start.y_m)
            if offset > _PATH_START_TOLERANCE_M:
                message = f"the path starts {offset:.2f} m from where the box will be"
                found.append(loaded.warning((*path, "path"), message))
        if isinstance(spec, RollStep) and step.roll is not None and step.roll.final_tip_rad:
            message = "not a whole number of faces: the box is left balanced on its edge"
            found.append(loaded.warning((*path, "angle_rad"), message))
    cable_share = mission.cable.linear_density_kg_m * GRAVITY_M_S2 * length / 2
    for profile in vehicle_profiles(mission):
        margin = profile.max_thrust_n / (profile.weight_n + cable_share)
        if margin < _MIN_THRUST_MARGIN:
            message = (
                f"a {profile.name} with half this cable has thrust/weight {margin:.2f}: "
                "too little to control it"
            )
            found.append(loaded.warning(("cable", "linear_density_kg_m"), message))
    if mission.plan[-1].action != "land":
        message = "the plan does not end with land; the station lands after it"
        found.append(loaded.warning(("plan", len(mission.plan) - 1), message))
    return found


def pull_warnings(step: PlannedStep, floor_m: float) -> Iterator[str]:
    """What the pull budget says about a drag or roll step (for the checker and the switch)."""
    budget = step.budget
    assert budget is not None
    mu = f"μ = {step.friction:g}"
    tip, slide, pull = budget.to_tip_n, budget.to_slide_n, budget.available_n
    if step.reason.startswith("neither"):
        yield f"auto: {step.reason}"
    if step.action == "drag" and budget.tips_first:
        yield f"the box tips ({tip:.2f} N) before it slides ({slide:.2f} N) on {mu}: roll it"
    elif step.action == "drag" and pull < slide:
        yield f"the pair can pull {pull:.2f} N but sliding the box on {mu} needs {slide:.2f} N"
    elif step.action == "roll" and not budget.tips_first:
        yield f"the box slides ({slide:.2f} N) before it tips ({tip:.2f} N) on {mu}: drag it"
    elif step.action == "roll" and pull < tip:
        yield f"the pair can pull {pull:.2f} N but tipping the box needs {tip:.2f} N"
    if budget.quad_height_m < floor_m:
        yield (
            f"with this contact the quads fly at {budget.quad_height_m:.3f} m, below the "
            f"{floor_m:g} m minimum altitude; they are held there and the legs steepen"
        )


def _step_points(mission: Mission, step: PlannedStep) -> Iterator[tuple[str, np.ndarray]]:
    """Sampled world positions of the box and both quads during a drag or roll.

    During a roll only the box's sweep and the quads' approach places are checked: how the
    quads follow a tipping box is the controller's business, held above the floor by safety.
    """
    if step.contact is None:
        return
    for reference, box in _box_references(mission, step):
        yield "the box", reference.position
        if box is not None:
            for name, offset in zip(("cf1", "cf2"), quad_offsets(box, step.contact), strict=True):
                yield name, quad_target(reference, offset)[0]


def _box_references(
    mission: Mission, step: PlannedStep
) -> Iterator[tuple[BoxReference, BoxGeometry | None]]:
    """Box references along the step, each with the box geometry where quads are checked."""
    if step.box_path is not None:
        box = box_geometry(mission)
        for t in np.arange(0.0, step.box_path.duration_s + _SAMPLE_PERIOD_S, _SAMPLE_PERIOD_S):
            sample = step.box_path.sample(float(t))
            yield reference_along(sample), box
    if step.roll is not None:
        roll = step.roll
        profile = TipProfile(math.pi / 2, roll.duration_per_face_s)
        faces = roll_face_starts(
            box_geometry(mission), step.box_start, roll.heading_rad, roll.faces
        )
        for box, pose in faces:
            centre = np.array([pose.x_m, pose.y_m, box.height_m / 2.0])
            pivot = box_pivot(box, centre, roll.heading_rad)
            for t in np.arange(0.0, profile.duration_s, _SAMPLE_PERIOD_S):
                tip = profile.sample(float(t))
                reference = tipping_reference(
                    box,
                    pivot,
                    roll.heading_rad,
                    tip.angle_rad,
                    tip.rate_rad_s,
                    tip.acceleration_rad_s2,
                )
                yield reference, box if t == 0.0 else None
