"""Rules that need several mission sections at once: geometry errors and physics warnings.

:func:`check_geometry` raises on what cannot be flown at all (a cable shorter than the gap it
must bridge, a contact above the box, a path through the geofence). :func:`physics_warnings`
lists what can be flown but will not work as written (too little spare thrust to drag or tip,
a box that slides where it should tip, a near-taut span, setpoints the safety layer will clamp).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator

import numpy as np

from groundstation.box import (
    BoxGeometry,
    BoxReference,
    quad_offsets,
    quad_positions,
    reference_along,
    tipping_reference,
)
from groundstation.box import pivot_point as box_pivot
from groundstation.constants import GRAVITY_M_S2
from groundstation.formation import sag_profile
from groundstation.mission.links import BAUD_RATES, parse_mavlink_address
from groundstation.mission.plan import (
    PlannedStep,
    box_geometry,
    build_plan,
    initial_vehicle_positions,
    roll_face_starts,
    vehicle_profiles,
)
from groundstation.mission.plausibility import heavy_cable_field, plausibility_warnings
from groundstation.mission.schema import (
    MAX_FACES,
    MAX_PLAN_S,
    AutoStep,
    ContactSpec,
    DragStep,
    Mission,
    MoveStep,
    RollStep,
    Step,
    TakeoffStep,
    VehicleSpec,
    WaypointsSpec,
)
from groundstation.mission.source import Finding, LoadedMission, Path_
from groundstation.trajectories import TipProfile
from groundstation.vehicles import VehicleProfile

_URI_SCHEMES = {
    "sim": ("sim://",),
    "crazyflie": ("radio://", "udp://", "usb://"),
    "mavlink": ("udp:", "udpin:", "udpout:", "tcp:", "tcpin:", "serial:", "/dev/", "COM"),
}
_PATH_START_TOLERANCE_M = 0.05
_SAMPLE_PERIOD_S = 0.05  # geofence samples along a box step...
_MAX_SAMPLES = 1000  # ...stretched so that the plan's box steps have at most this many
_MIN_THRUST_MARGIN = 1.3


def check_geometry(loaded: LoadedMission) -> None:
    """Raise the first error that makes the mission impossible to fly.

    The checks that bound the work of resolving the plan (durations of at least a mocap
    frame, ``auto`` targets inside the geofence) come before it is resolved, and the plan's
    length and face counts before its paths are sampled against the geofence.

    Raises:
        MissionError: located at the offending field.
    """
    mission = loaded.mission
    _check_fleet(loaded)
    _check_plan_order(loaded)
    _check_box(loaded)
    for index, spec in enumerate(mission.plan):
        path: Path_ = ("plan", index)
        _check_durations(loaded, spec, path)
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
            case AutoStep():
                centre = (*spec.target_m, mission.box.size_m[2] / 2.0)
                if not mission.safety.geofence.contains(centre):
                    raise loaded.error((*path, "target_m"), "the target is outside the geofence")
        for name in ("contact", "drag_contact", "roll_contact"):
            contact = getattr(spec, name, None)
            if isinstance(contact, ContactSpec):
                _check_contact(loaded, contact, (*path, name))
    plan = build_plan(mission)
    _check_plan_length(loaded, plan)
    box_time = sum(step.duration_s for step in plan if step.contact is not None)
    period = max(_SAMPLE_PERIOD_S, box_time / _MAX_SAMPLES)
    for step in plan:
        for what, point in _step_points(mission, step, period):
            if not mission.safety.geofence.contains(tuple(point)):
                where = ", ".join(f"{v:.2f}" for v in point)
                raise loaded.error(("plan", step.index), f"{what} leaves the geofence at ({where})")


def _check_durations(loaded: LoadedMission, spec: Step, path: Path_) -> None:
    """Every duration of a step lasts at least one mocap frame: the station's tick."""
    durations: list[tuple[Path_, float]] = []
    if isinstance(spec, DragStep) and isinstance(spec.path, WaypointsSpec):
        times = spec.path.times_s
        durations = [
            ((*path, "path", "times_s", k), later - earlier)
            for k, (earlier, later) in enumerate(itertools.pairwise(times), start=1)
        ]
    elif isinstance(spec, DragStep):
        durations = [((*path, "path", "duration_s"), spec.path.duration_s)]
    elif isinstance(spec, RollStep):
        durations = [((*path, "duration_per_face_s"), spec.duration_per_face_s)]
    else:
        durations = [((*path, "duration_s"), spec.duration_s)]
    rate = loaded.mission.mocap.rate_hz
    for where, duration in durations:
        if duration * rate < 1.0:
            after = " after the time before it" if where[-1] != "duration_s" else ""
            raise loaded.error(
                where,
                f"{duration:.3g} s{after} is shorter than one mocap frame "
                f"({1000.0 / rate:.3g} ms at {rate:g} Hz)",
            )


def _check_plan_length(loaded: LoadedMission, plan: tuple[PlannedStep, ...]) -> None:
    """At most an hour of plan, ``MAX_FACES`` per roll, each face at least a mocap frame, and
    a roll's contact on the box as it stands at every face."""
    rate = loaded.mission.mocap.rate_hz
    total = 0.0
    for step in plan:
        path: Path_ = ("plan", step.index)
        if step.roll is not None and step.roll.faces > MAX_FACES:
            message = f"rolls {step.roll.faces} faces to get there; a roll does at most {MAX_FACES}"
            raise loaded.error(path, message)
        if step.roll is not None and step.roll.duration_per_face_s * rate < 1.0:
            message = (
                f"{step.roll.duration_per_face_s:.3g} s a face is shorter than one mocap frame "
                f"({1000.0 / rate:.3g} ms at {rate:g} Hz)"
            )
            raise loaded.error(path, message)
        if step.roll is not None and step.contact is not None:
            _check_roll_contact(loaded, step)
        total += step.duration_s
        if total > MAX_PLAN_S:
            message = (
                f"the plan lasts {total:.0f} s by the end of this step: "
                f"more than {MAX_PLAN_S / 60:g} minutes, longer than any battery"
            )
            raise loaded.error(path, message)


def _check_roll_contact(loaded: LoadedMission, step: PlannedStep) -> None:
    """Each quarter turn stands the box on another face: the contact must fit every height."""
    assert step.roll is not None and step.contact is not None
    name = "roll_contact" if isinstance(step.spec, AutoStep) else "contact"
    faces = roll_face_starts(
        box_geometry(loaded.mission), step.box_start, step.roll.heading_rad, step.roll.faces
    )
    for turns, (box, _) in enumerate(faces):
        if step.contact.height_m > box.height_m:
            raise loaded.error(
                ("plan", step.index, name, "height_m"),
                f"contact height {step.contact.height_m:g} m is above the box's "
                f"{box.height_m:g} m top after {turns} quarter turns",
            )


def _check_box(loaded: LoadedMission) -> None:
    """The cable can reach around the box, and no vehicle stands inside it."""
    mission = loaded.mission
    box = box_geometry(mission)
    works_box = any(isinstance(spec, DragStep | RollStep | AutoStep) for spec in mission.plan)
    if works_box and box.width_m >= mission.cable.length_m:
        raise loaded.error(
            ("box", "size_m"),
            f"the box is {box.width_m:g} m wide: the {mission.cable.length_m:g} m cable "
            "cannot run across its rear face to both quads",
        )
    yaw = mission.box.initial_yaw_rad
    x, y = mission.box.initial_position_m
    for index, position in enumerate(initial_vehicle_positions(mission)):
        dx, dy = position[0] - x, position[1] - y
        along = dx * math.cos(yaw) + dy * math.sin(yaw)
        across = -dx * math.sin(yaw) + dy * math.cos(yaw)
        inside = (
            abs(along) < box.length_m / 2.0
            and abs(across) < box.width_m / 2.0
            and position[2] < box.height_m
        )
        if inside:
            vehicle = mission.fleet.vehicles[index]
            where: Path_ = ("fleet", "vehicles", index)
            given = vehicle.initial_position_m is not None
            raise loaded.error(
                (*where, "initial_position_m") if given else where,
                f"{vehicle.name} would start inside the box"
                + ("" if given else " (0.8 m behind its centre by default)"),
            )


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
        _check_mavlink_keys(loaded, index, vehicle)
        position = vehicle.initial_position_m
        if position is not None and not mission.safety.geofence.contains(position):
            raise loaded.error((*path, "initial_position_m"), "outside the geofence")
    for profile in vehicle_profiles(mission):
        needed = profile.weight_n + _cable_share_n(mission, mission.cable.linear_density_kg_m)
        if profile.max_thrust_n <= needed:
            message = (
                f"a {profile.name} cannot lift itself and half this "
                f"{mission.cable.length_m:g} m cable: needs "
                f"{needed:.2f} N, has {profile.max_thrust_n:.2f} N"
            )

            def too_heavy(density: float, profile: VehicleProfile = profile) -> bool:
                return profile.max_thrust_n <= profile.weight_n + _cable_share_n(mission, density)

            raise loaded.error(heavy_cable_field(mission, too_heavy), message)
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
    _check_mavlink_fleet(loaded)


def _check_mavlink_keys(loaded: LoadedMission, index: int, vehicle: VehicleSpec) -> None:
    """A MAVLink vehicle's connection string and baud; its keys only with the mavlink driver."""
    path: Path_ = ("fleet", "vehicles", index)
    if loaded.mission.fleet.driver != "mavlink":
        for key in ("system_id", "baud"):
            if getattr(vehicle, key) is not None:
                raise loaded.error((*path, key), f"{key} is for the mavlink driver only")
        return
    if vehicle.uri is None:
        return
    try:
        address = parse_mavlink_address(vehicle.uri)
    except ValueError as exc:
        raise loaded.error((*path, "uri"), str(exc)) from None
    if address.is_serial and vehicle.baud is None:
        raise loaded.error(path, f"{vehicle.name} on {address.device} needs a baud")
    if not address.is_serial and vehicle.baud is not None:
        raise loaded.error((*path, "baud"), f"a baud is for a serial link, not {vehicle.uri}")
    if vehicle.baud is not None and vehicle.baud not in BAUD_RATES:
        rates = ", ".join(str(rate) for rate in BAUD_RATES)
        raise loaded.error((*path, "baud"), f"{vehicle.baud} is not a serial rate ({rates})")


def _check_mavlink_fleet(loaded: LoadedMission) -> None:
    """Two MAVLink vehicles need two system ids; poses cannot go faster than mocap gives them."""
    mission = loaded.mission
    fleet = mission.fleet
    ids = mavlink_system_ids(fleet.vehicles)
    if (
        fleet.driver == "mavlink"
        and ids[0] == ids[1]
        and fleet.vehicles[0].uri == (fleet.vehicles[1].uri)
    ):
        raise loaded.error(
            ("fleet", "vehicles", 1, "system_id"),
            f"both vehicles are system {ids[0]} on {fleet.vehicles[1].uri}: give each its own",
        )
    rate = fleet.mavlink.mocap_rate_hz
    if rate is not None and rate > mission.mocap.rate_hz:
        raise loaded.error(
            ("fleet", "mavlink", "mocap_rate_hz"),
            f"{rate:g} Hz is faster than the mocap's {mission.mocap.rate_hz:g} Hz",
        )


def mavlink_system_ids(vehicles: tuple[VehicleSpec, ...]) -> tuple[int, ...]:
    """Each vehicle's MAVLink system id: as given, else its place in the fleet (1, 2)."""
    return tuple(
        index + 1 if vehicle.system_id is None else vehicle.system_id
        for index, vehicle in enumerate(vehicles)
    )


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
    plan = build_plan(mission)
    for step in plan:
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
    for profile in {profile.name: profile for profile in vehicle_profiles(mission)}.values():
        margin = _thrust_margin(mission, profile, mission.cable.linear_density_kg_m)
        if margin < _MIN_THRUST_MARGIN:
            message = (
                f"a {profile.name} with half this cable has thrust/weight {margin:.2f}: "
                "too little to control it"
            )

            def too_heavy(density: float, profile: VehicleProfile = profile) -> bool:
                return _thrust_margin(mission, profile, density) < _MIN_THRUST_MARGIN

            found.append(loaded.warning(heavy_cable_field(mission, too_heavy), message))
    found.extend(plausibility_warnings(loaded, plan))
    if mission.plan[-1].action != "land":
        message = "the plan does not end with land; the station lands after it"
        found.append(loaded.warning(("plan", len(mission.plan) - 1), message))
    return found


def _cable_share_n(mission: Mission, density_kg_m: float) -> float:
    """Weight of half the mission's cable at a linear density (N): what each quad carries."""
    return density_kg_m * GRAVITY_M_S2 * mission.cable.length_m / 2.0


def _thrust_margin(mission: Mission, profile: VehicleProfile, density_kg_m: float) -> float:
    """Thrust over the weight a quad carries: itself and half the cable."""
    return profile.max_thrust_n / (profile.weight_n + _cable_share_n(mission, density_kg_m))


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


def _step_points(
    mission: Mission, step: PlannedStep, period_s: float
) -> Iterator[tuple[str, np.ndarray]]:
    """World positions of the box and both quads during a drag or roll, every ``period_s``.

    During a roll only the box's sweep and the quads' approach places are checked: how the
    quads follow a tipping box is the controller's business, held above the floor by safety.
    """
    if step.contact is None:
        return
    offsets: dict[BoxGeometry, np.ndarray] = {}  # the quads' offsets on each face, made once
    for reference, box in _box_references(mission, step, period_s):
        yield "the box", reference.position
        if box is not None:
            if box not in offsets:
                offsets[box] = np.array(quad_offsets(box, step.contact))
            for name, offset in zip(("cf1", "cf2"), offsets[box], strict=True):
                yield name, quad_positions(reference, offset[None, :])[0]


def _box_references(
    mission: Mission, step: PlannedStep, period_s: float
) -> Iterator[tuple[BoxReference, BoxGeometry | None]]:
    """Box references along the step, each with the box geometry where quads are checked."""
    if step.box_path is not None:
        box = box_geometry(mission)
        for t in np.arange(0.0, step.box_path.duration_s + period_s, period_s):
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
            for t in np.arange(0.0, profile.duration_s, period_s):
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
