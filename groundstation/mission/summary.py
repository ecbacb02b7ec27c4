"""A mission in words: what `catenary check` prints about what will fly."""

from __future__ import annotations

import math

from groundstation.mission.plan import PlannedStep, build_plan, initial_vehicle_positions
from groundstation.mission.schema import (
    ArcSpec,
    LineSpec,
    Mission,
    MoveStep,
    TakeoffStep,
)
from groundstation.vehicles import get_profile


def _xy(x: float, y: float) -> str:
    return f"({x:.2f}, {y:.2f})"


def _deg(angle_rad: float) -> str:
    return f"{math.degrees(angle_rad):.0f}°"


def describe_mission(mission: Mission) -> list[str]:
    """Readable lines: the set-up, then one line per plan step."""
    starts = initial_vehicle_positions(mission)
    lines = [
        f"{mission.name}: {mission.description.strip()}" if mission.description else mission.name
    ]
    vehicles = []
    for vehicle, start in zip(mission.fleet.vehicles, starts, strict=True):
        profile = get_profile(vehicle.profile)
        where = vehicle.uri or "in-process"
        vehicles.append(
            f"{vehicle.name} {profile.name} ({profile.mass_kg * 1000:.0f} g, "
            f"T/W {profile.thrust_to_weight:.1f}) {where} from ({start[0]:.2f}, {start[1]:.2f}, "
            f"{start[2]:.2f})"
        )
    lines.append(f"  fleet    {mission.fleet.driver}: " + "; ".join(vehicles))
    mocap = mission.mocap
    source = "simulated" if mocap.kind == "sim" else f"{mocap.kind} at {mocap.host}"
    lines.append(f"  mocap    {source}, {mocap.rate_hz:g} Hz")
    cable = mission.cable
    lines.append(f"  cable    {cable.length_m:g} m, {cable.linear_density_kg_m * 1000:g} g/m")
    box = mission.box
    size = " × ".join(f"{v:g}" for v in box.size_m)
    lines.append(
        f"  box      {size} m, {box.mass_kg * 1000:g} g at {_xy(*box.initial_position_m)}, "
        f"yaw {_deg(box.initial_yaw_rad)}"
    )
    zones = "".join(
        f"; {zone.name or 'zone'} μ = {zone.friction:g} over {_xy(*zone.min_m)}–{_xy(*zone.max_m)}"
        for zone in mission.surface.zones
    )
    lines.append(f"  surface  μ = {mission.surface.friction:g}{zones}")
    safety = mission.safety
    fence = safety.geofence
    lines.append(
        f"  safety   min altitude {safety.min_altitude_m:g} m; geofence "
        f"{tuple(fence.min_m)}–{tuple(fence.max_m)} m; mocap stale: hold after "
        f"{safety.mocap_timeout_s:g} s, land after {safety.land_after_s:g} s"
    )
    plan = build_plan(mission)
    total = sum(step.duration_s for step in plan)
    lines.append(f"plan: {len(plan)} steps, {total:.1f} s in action")
    lines.extend(f"  {step.index + 1}. {describe_step(step)}" for step in plan)
    return lines


def describe_step(step: PlannedStep) -> str:
    """One step in a line: action, what it does, and for box actions the forces at stake."""
    spec = step.spec
    head = f"{step.action:<8}"
    if isinstance(spec, TakeoffStep):
        return f"{head} climb to {spec.height_m:g} m in {spec.duration_s:g} s"
    if isinstance(spec, MoveStep):
        c = spec.lowest_point_m
        return (
            f"{head} lowest point to ({c[0]:g}, {c[1]:g}, {c[2]:g}), cable yaw "
            f"{_deg(spec.yaw_rad)}, span {spec.span_m:g} m in {spec.duration_s:g} s"
        )
    if step.action in ("hold", "land"):
        return f"{head} {step.duration_s:g} s"
    moves = f"box {_xy(step.box_start.x_m, step.box_start.y_m)} → "
    moves += _xy(step.box_end.x_m, step.box_end.y_m)
    if step.roll is not None:
        faces = step.roll.faces
        what = f"{faces} face{'' if faces == 1 else 's'} along {_deg(step.roll.heading_rad)}"
    else:
        path = getattr(spec, "path", None)
        if isinstance(path, ArcSpec):
            what = f"arc r = {path.radius_m:g} m, sweep {_deg(path.sweep_rad)}"
        elif isinstance(path, LineSpec) or path is None:
            what = "line"
        else:
            what = f"{len(path.points_m)} waypoints"
    contact = step.contact
    budget = step.budget
    assert contact is not None and budget is not None
    forces = (
        f"μ {step.friction:g}: slide {budget.to_slide_n:.2f} N, tip {budget.to_tip_n:.2f} N, "
        f"pull up to {budget.available_n:.2f} N"
    )
    auto = f" [auto: {step.reason}]" if step.reason else ""
    return (
        f"{head} {what} in {step.duration_s:.1f} s, {moves}; contact {contact.height_m:g} m, "
        f"γ {_deg(contact.gamma_rad)}, α {_deg(contact.alpha_rad)}; {forces}{auto}"
    )
