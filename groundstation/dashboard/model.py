"""What the dashboard shows, independent of where it comes from (a live station or a log).

:class:`Overview` is fixed for a flight (floor, fence, box size, paths of the plan);
:class:`DashboardFrame` is one instant (poses, cable, state, vehicle status). A live flight
builds frames from the station's tick reports (:func:`frame_of_report`), a replay from the
log's latest message of each topic (:mod:`groundstation.dashboard.replay`), and the same
scene and panels draw both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from groundstation.cable_shape import CableShape, free_cable, pressed_cable
from groundstation.mission.plan import box_geometry, initial_vehicle_positions
from groundstation.types import BOX, VEHICLES

if TYPE_CHECKING:
    from groundstation.mission.plan import PlannedStep
    from groundstation.mission.schema import Mission
    from groundstation.reports import TickReport

PATH_SAMPLE_S = 0.1


@dataclass(frozen=True, slots=True)
class FloorZone:
    """A rectangle of the floor with its own friction (world xy, m)."""

    name: str
    min_m: tuple[float, float]
    max_m: tuple[float, float]
    friction: float


@dataclass(frozen=True, slots=True, eq=False)
class Overview:
    """What does not change during a flight.

    Attributes:
        mission: the mission's name. steps: one label per plan step, e.g. ``2:drag``.
        box_size_m: (length along its x, width, height) — the box's own axes.
        fence_min_m / fence_max_m: the geofence corners (world, m).
        floor_friction: friction outside the zones. zones: the friction zones.
        paths: (N, 3) box paths of the plan's drag steps (world, m).
        cable_length_m / cable_density_kg_m: the cable.
        start_positions: where cf1 and cf2 stand before take-off.
    """

    mission: str
    steps: tuple[str, ...]
    box_size_m: tuple[float, float, float]
    fence_min_m: tuple[float, float, float]
    fence_max_m: tuple[float, float, float]
    floor_friction: float
    zones: tuple[FloorZone, ...]
    paths: tuple[np.ndarray, ...]
    cable_length_m: float
    cable_density_kg_m: float
    start_positions: dict[str, np.ndarray] = field(default_factory=dict)


def overview_of(mission: Mission, plan: tuple[PlannedStep, ...]) -> Overview:
    """The overview of a mission and its resolved plan."""
    width, length, height = mission.box.size_m
    fence = mission.safety.geofence
    zones = tuple(
        FloorZone(
            zone.name or f"zone {number}",
            (float(zone.min_m[0]), float(zone.min_m[1])),
            (float(zone.max_m[0]), float(zone.max_m[1])),
            float(zone.friction),
        )
        for number, zone in enumerate(mission.surface.zones, start=1)
    )
    return Overview(
        mission=mission.name,
        steps=tuple(f"{step.index + 1}:{step.action}" for step in plan),
        box_size_m=(float(length), float(width), float(height)),
        fence_min_m=tuple(float(v) for v in fence.min_m),  # type: ignore[arg-type]
        fence_max_m=tuple(float(v) for v in fence.max_m),  # type: ignore[arg-type]
        floor_friction=float(mission.surface.friction),
        zones=zones,
        paths=tuple(_drag_paths(plan)),
        cable_length_m=float(mission.cable.length_m),
        cable_density_kg_m=float(mission.cable.linear_density_kg_m),
        start_positions=dict(zip(VEHICLES, initial_vehicle_positions(mission), strict=True)),
    )


def _drag_paths(plan: tuple[PlannedStep, ...]) -> list[np.ndarray]:
    paths = []
    for step in plan:
        if step.action != "drag" or step.box_path is None:
            continue
        path = step.box_path
        times = np.append(np.arange(0.0, path.duration_s, PATH_SAMPLE_S), path.duration_s)
        points = np.array([path.sample(float(t)).position for t in times])
        paths.append(points[np.all(np.isfinite(points), axis=1)])
    return paths


@dataclass(frozen=True, slots=True, eq=False)
class QuadView:
    """One quad at one instant.

    Attributes:
        position: m (world), from mocap. quaternion_xyzw: its attitude.
        target: the position it was last commanded (m), None when no setpoint was sent.
        armed, flying, link: as its driver reports them (link is ``connected``/``lost``/
            ``closed``). battery_v, link_quality (0–1), cable_tension_n: nan when unknown.
    """

    position: np.ndarray
    quaternion_xyzw: np.ndarray
    target: np.ndarray | None = None
    armed: bool = False
    flying: bool = False
    link: str = "connected"
    battery_v: float = math.nan
    link_quality: float = math.nan
    cable_tension_n: float = math.nan


@dataclass(frozen=True, slots=True, eq=False)
class DashboardFrame:
    """Everything the dashboard draws at one instant.

    Attributes:
        time_s: the flight clock (s). step: plan step index (0-based); action, state: what
            it does and its state (``waiting`` before the start). held: the operator holds.
        quads: by name, those seen. box_position / box_quaternion_xyzw: the box by mocap.
        box_yaw_rad: estimated (nan unknown). box_tilt_rad: how far the box is tipped (the
            station's tip: a quarter turn a face rolled plus the face being tipped, else its
            tilt at rest; nan unknown). desired: the box reference (position, yaw), None when
            none is tracked. cable: its shape, None when unknown.
        compute_ms: the tick's compute time (nan unknown).
        flight_time_s: time since the flight's start (s), nan on the ground before it.
        faces_rolled: faces the box was rolled over since the flight's start.
    """

    time_s: float
    step: int
    action: str
    state: str
    held: bool
    quads: dict[str, QuadView]
    box_position: np.ndarray | None
    box_quaternion_xyzw: np.ndarray | None
    box_yaw_rad: float
    box_tilt_rad: float
    desired: tuple[np.ndarray, float] | None
    cable: CableShape | None
    compute_ms: float
    flight_time_s: float = math.nan
    faces_rolled: int = 0


def frame_of_report(report: TickReport, mission: Mission) -> DashboardFrame:
    """A live frame from one tick report of the station."""
    poses = report.frame.poses
    quads = {}
    for name in VEHICLES:
        pose = poses.get(name)
        if pose is None:
            continue
        status = report.statuses.get(name)
        setpoint = report.setpoints.get(name)
        quads[name] = QuadView(
            pose.position,
            pose.quaternion_xyzw,
            None if setpoint is None else setpoint.position,
            armed=status is not None and status.armed,
            flying=status is not None and status.flying,
            link="closed" if status is None else status.link.value,
            battery_v=math.nan if status is None else status.battery_v,
            link_quality=math.nan if status is None else status.link_quality,
            cable_tension_n=report.cable_tension_n.get(name, math.nan),
        )
    box_pose = poses.get(BOX)
    box = report.box
    cable = None
    if len(quads) == 2:
        ends = (quads[VEHICLES[0]].position, quads[VEHICLES[1]].position)
        if report.in_contact and report.contact is not None and (box or box_pose):
            centre = box.position if box is not None else box_pose.position  # type: ignore[union-attr]
            yaw = box.yaw_rad if box is not None else box_pose.yaw_rad  # type: ignore[union-attr]
            known = [t for t in report.cable_tension_n.values() if math.isfinite(t)]
            tension = max(known) if known else math.nan
            cable = pressed_cable(
                *ends, box_geometry(mission), centre, yaw, report.contact, tension
            )
        else:
            cable = free_cable(*ends, mission.cable.length_m, mission.cable.linear_density_kg_m)
    return DashboardFrame(
        time_s=report.frame.time_s,
        step=report.step,
        action=report.action,
        state=report.state,
        held=report.held,
        quads=quads,
        box_position=None if box_pose is None else box_pose.position,
        box_quaternion_xyzw=None if box_pose is None else box_pose.quaternion_xyzw,
        box_yaw_rad=math.nan if box is None else box.yaw_rad,
        box_tilt_rad=report.box_tip_rad,
        desired=report.desired_box,
        cable=cable,
        compute_ms=report.compute_ms,
        flight_time_s=math.nan
        if report.flight_start_s is None
        else report.frame.time_s - report.flight_start_s,
        faces_rolled=report.faces_rolled,
    )
