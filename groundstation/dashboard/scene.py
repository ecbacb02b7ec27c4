"""The dashboard's 3D scene in viser: floor, fence, planned paths, quads, cable, box, ghost.

:class:`Scene` adds the fixed parts once from an :class:`~.model.Overview` and then moves the
live parts to each :class:`~.model.DashboardFrame` it is given, inside one ``atomic()`` block
so a browser applies a frame at once. Everything that moves is moved by poses only — the
quads, box, ghost and labels are nodes, the cable, contact dots and trails are bones of
skinned meshes (:mod:`~.skinned`) — because a page applies poses in the picture they arrive
for and geometry a picture later. viser wants quaternions as (w, x, y, z); ours are
(x, y, z, w) — converted here and nowhere else.
"""

from __future__ import annotations

import math

import numpy as np
import viser

from groundstation.cable_shape import CABLE_SAMPLES, CableShape, tension_fraction
from groundstation.dashboard.model import DashboardFrame, Overview
from groundstation.dashboard.skinned import (
    PARKED_M,
    SkinnedMesh,
    beads_mesh,
    corner_samples,
    tube_mesh,
    tube_poses,
)
from groundstation.dashboard.trails import BeadTrail
from groundstation.dashboard.viser_guard import pose_bones
from groundstation.types import VEHICLES

CABLE_RADIUS_M = 0.006
CONTACT_RADIUS_M = 0.015
TRAIL_BEAD_RADIUS_M = 0.01
LABEL_ABOVE_M = 0.08
TENSION_STEPS = 4
"""The cable's colour goes from slack blue to taut red in this many steps."""

_SLACK = np.array((50, 130, 255))
_TAUT = np.array((255, 40, 25))
_UNKNOWN = (150, 150, 150)
_SLIPPERY = np.array((150, 205, 240))
_GRIPPY = np.array((140, 90, 50))
_QUAD_COLORS = {"cf1": (230, 90, 40), "cf2": (40, 120, 230)}
_BOX_COLOR = (215, 165, 100)
_GHOST_COLOR = (60, 200, 90)
_PATH_COLOR = (50, 200, 80)
_FENCE_COLOR = (230, 120, 120)
_CONTACT_COLOR = (255, 140, 20)
_TRAIL_COLORS = {**_QUAD_COLORS, "box": _BOX_COLOR}
_HIDDEN = np.zeros((1, 2, 3))


def wxyz(quaternion_xyzw: np.ndarray) -> tuple[float, float, float, float]:
    """viser's (w, x, y, z) of our (x, y, z, w)."""
    x, y, z, w = (float(v) for v in quaternion_xyzw)
    return w, x, y, z


def tension_step(tension_n: float) -> int | None:
    """The cable's colour step for a tension: 0 slack … :data:`TENSION_STEPS` taut, None unknown."""
    if math.isnan(tension_n):
        return None
    return round(tension_fraction(tension_n) * TENSION_STEPS)


def tension_rgb(step: int | None) -> tuple[int, int, int]:
    """The colour of a :func:`tension_step`: blue when slack, red when taut, grey unknown."""
    if step is None:
        return _UNKNOWN
    r, g, b = (_SLACK + step / TENSION_STEPS * (_TAUT - _SLACK)).round().astype(int)
    return int(r), int(g), int(b)


def friction_rgb(friction: float) -> tuple[int, int, int]:
    """Pale blue on a slippery floor to brown on a grippy one (friction 1)."""
    f = min(max(friction, 0.0), 1.0)
    r, g, b = (_SLIPPERY + f * (_GRIPPY - _SLIPPERY)).round().astype(int)
    return int(r), int(g), int(b)


def polyline_segments(points: np.ndarray) -> np.ndarray:
    """(N, 3) points as (N-1, 2, 3) segments for ``add_line_segments``."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return _HIDDEN
    return np.stack((points[:-1], points[1:]), axis=1)


def aim_camera(server: viser.ViserServer, overview: Overview) -> None:
    """Where a page's camera starts: looking at the middle of the paths (or the start) from
    behind and above."""
    points = [*overview.paths, np.array(list(overview.start_positions.values()))]
    centre = np.mean(np.concatenate([p for p in points if len(p)]), axis=0)
    centre[2] = 0.2
    server.initial_camera.look_at = tuple(centre)
    server.initial_camera.position = tuple(centre + np.array([-1.1, -1.7, 1.3]))
    server.initial_camera.up = (0.0, 0.0, 1.0)


class Scene:
    """The 3D view of one flight.

    Args:
        target: where to draw: a viser server (every page) or one page (a replay's tab).
        overview: the flight's fixed parts.
    """

    def __init__(self, target: viser.ViserServer | viser.ClientHandle, overview: Overview) -> None:
        self._target = target
        self._overview = overview
        self._trails = {name: BeadTrail() for name in (*VEHICLES, "box")}
        self._visibility: dict[str, bool] = {}
        scene = target.scene
        # Shadow maps cost a software-WebGL browser more than half its frame rate (0.2 → 0.5
        # pictures a second measured with tools/dashboard_lag.py on a loaded 2-core machine).
        scene.configure_default_lights(cast_shadow=False)
        self._add_floor(scene, overview)
        length, width, height = overview.box_size_m
        self.box = scene.add_box(
            "/box", color=_BOX_COLOR, dimensions=(length, width, height), visible=False
        )
        self.ghost = scene.add_box(
            "/box_desired",
            color=_GHOST_COLOR,
            dimensions=(length, width, height),
            opacity=0.3,
            cast_shadow=False,
            receive_shadow=False,
            visible=False,
        )
        self.quads = {}
        self.labels = {}
        for name in VEHICLES:
            frame = scene.add_frame(f"/{name}", axes_length=0.12, axes_radius=0.006, visible=False)
            scene.add_box(f"/{name}/body", color=_QUAD_COLORS[name], dimensions=(0.12, 0.12, 0.03))
            self.quads[name] = frame
            # Not a child of the quad: the page places a label from its parent's transform
            # of the previous picture, its own position of this one.
            self.labels[name] = scene.add_label(
                f"/labels/{name}", name, anchor="bottom-center", visible=False
            )
        # One tube a colour step (its tension), the others folded away: a colour change
        # would reach the page a picture after the shape, a switch of tubes is poses.
        tube = tube_mesh(CABLE_SAMPLES, CABLE_RADIUS_M)
        steps: list[int | None] = [None, *range(TENSION_STEPS + 1)]
        self._cables = {
            step: self._add_skinned(f"/cable/{i}", tube, tension_rgb(step))
            for i, step in enumerate(steps)
        }
        self._cable_step: int | None = None
        self._cable_points: np.ndarray | None = None
        self._contacts = self._add_skinned(
            "/contacts", beads_mesh(2, CONTACT_RADIUS_M), _CONTACT_COLOR
        )
        self._contact_points = np.zeros((0, 3))
        beads = beads_mesh(BeadTrail.slots, TRAIL_BEAD_RADIUS_M)
        self._trail_meshes = {
            name: self._add_skinned(f"/trails/{name}", beads, _TRAIL_COLORS[name])
            for name in self._trails
        }

    def _add_skinned(
        self, name: str, mesh: SkinnedMesh, rgb: tuple[int, int, int]
    ) -> viser.MeshSkinnedHandle:
        """A skinned mesh with every bone parked (its bind pose is only where it is built)."""
        handle = self._target.scene.add_mesh_skinned(
            name,
            mesh.vertices,
            mesh.faces,
            bone_wxyzs=np.tile((1.0, 0.0, 0.0, 0.0), (mesh.bones, 1)),
            bone_positions=mesh.bind_positions,
            skin_weights=mesh.skin_weights,
            color=rgb,
            cast_shadow=False,
            receive_shadow=False,
        )
        self._park(name, range(mesh.bones))
        return handle

    def _park(self, name: str, bones: range | list[int]) -> None:
        pose_bones(self._target.scene, name, {bone: (PARKED_M, None) for bone in bones})

    @staticmethod
    def _add_floor(scene: viser.SceneApi, overview: Overview) -> None:
        low, high = np.array(overview.fence_min_m), np.array(overview.fence_max_m)
        size = high - low
        centre = (low + high) / 2.0
        scene.add_box(
            "/floor",
            color=friction_rgb(overview.floor_friction),
            dimensions=(float(size[0]), float(size[1]), 0.002),
            position=(float(centre[0]), float(centre[1]), -0.001),
            cast_shadow=False,
        )
        for number, zone in enumerate(overview.zones):
            zlow, zhigh = np.array(zone.min_m), np.array(zone.max_m)
            zsize, zcentre = zhigh - zlow, (zlow + zhigh) / 2.0
            scene.add_box(
                f"/zones/{number}",
                color=friction_rgb(zone.friction),
                dimensions=(float(zsize[0]), float(zsize[1]), 0.002),
                position=(float(zcentre[0]), float(zcentre[1]), 0.0005),
                cast_shadow=False,
            )
            scene.add_label(
                f"/zones/{number}/label",
                f"{zone.name}: μ {zone.friction:g}",
                position=(float(zcentre[0]), float(zcentre[1]), 0.01),
            )
        scene.add_grid(
            "/grid",
            width=float(size[0]),
            height=float(size[1]),
            position=(float(centre[0]), float(centre[1]), 0.001),
            cell_size=0.25,
            section_size=1.0,
        )
        corners = np.array(
            [[low[0], low[1]], [high[0], low[1]], [high[0], high[1]], [low[0], high[1]]]
        )
        ring = np.vstack([corners, corners[:1]])
        fence = [np.column_stack([ring, np.full(5, z)]) for z in (low[2], high[2])]
        posts = [np.array([[x, y, low[2]], [x, y, high[2]]]) for x, y in corners]
        segments = np.concatenate([polyline_segments(p) for p in (*fence, *posts)])
        scene.add_line_segments(
            "/geofence", segments, _FENCE_COLOR, thickness=1.5, thickness_units="screen"
        )
        for number, path in enumerate(overview.paths):
            scene.add_line_segments(
                f"/paths/{number}",
                polyline_segments(path),
                _PATH_COLOR,
                thickness=4.0,
                thickness_units="screen",
            )

    @property
    def cable(self) -> viser.MeshSkinnedHandle:
        """The tube drawing the cable now (the slack one while no cable is drawn)."""
        return self._cables[self._cable_step if self._cable_points is not None else 0]

    @property
    def cable_points(self) -> np.ndarray | None:
        """(N, 3) where the cable's tube runs now (m, one point a bone), None if not drawn."""
        return None if self._cable_points is None else self._cable_points.copy()

    @property
    def cable_step(self) -> int | None:
        """The drawn cable's :func:`tension_step`."""
        return self._cable_step

    @property
    def contact_points(self) -> np.ndarray:
        """(K, 3) contact dots drawn now (m)."""
        return self._contact_points.copy()

    def trail_beads(self, name: str) -> np.ndarray:
        """(N, 3) beads of ``name``'s trail drawn now (m), oldest first."""
        return self._trails[name].beads()

    def clear_trails(self) -> None:
        """Forget the trails (after a jump in time: a replay seek)."""
        with self._target.atomic():
            for name, trail in self._trails.items():
                self._park(f"/trails/{name}", list(trail.clear()))

    def show(self, frame: DashboardFrame) -> None:
        """Move everything to one frame.

        Every property set is a message to each browser, so only what changed is set.
        """
        with self._target.atomic():
            for name in VEHICLES:
                quad = frame.quads.get(name)
                handle, label = self.quads[name], self.labels[name]
                self._visible(handle, quad is not None)
                self._visible(label, quad is not None)
                if quad is not None:
                    handle.position = tuple(quad.position)
                    handle.wxyz = wxyz(quad.quaternion_xyzw)
                    label.position = tuple(np.add(quad.position, (0.0, 0.0, LABEL_ABOVE_M)))
                self._trail(name, frame.time_s, None if quad is None else quad.position)
            box_seen = frame.box_position is not None and frame.box_quaternion_xyzw is not None
            self._visible(self.box, box_seen)
            if box_seen:
                self.box.position = tuple(frame.box_position)  # type: ignore[arg-type]
                self.box.wxyz = wxyz(frame.box_quaternion_xyzw)  # type: ignore[arg-type]
            self._trail("box", frame.time_s, frame.box_position if box_seen else None)
            self._visible(self.ghost, frame.desired is not None)
            if frame.desired is not None:
                position, yaw = frame.desired
                self.ghost.position = tuple(position)
                self.ghost.wxyz = (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))
            self._show_cable(frame.cable)

    def _show_cable(self, cable: CableShape | None) -> None:
        step = None if cable is None else tension_step(cable.tension_n)
        drawn = self._cable_points is not None
        if drawn and (cable is None or step != self._cable_step):
            self._park(self.cable.name, range(CABLE_SAMPLES))
        if cable is None:
            self._cable_points = None
        else:
            points = corner_samples(cable.points, CABLE_SAMPLES)
            positions, orientations = tube_poses(points)
            pose_bones(
                self._target.scene,
                self._cables[step].name,
                {
                    bone: (position, tuple(orientation))
                    for bone, (position, orientation) in enumerate(
                        zip(positions, orientations, strict=True)
                    )
                },
            )
            self._cable_step, self._cable_points = step, positions
        contacts = np.zeros((0, 3)) if cable is None else cable.contacts
        if len(contacts) or len(self._contact_points):
            pose_bones(
                self._target.scene,
                self._contacts.name,
                {
                    bone: (contacts[bone] if bone < len(contacts) else PARKED_M, None)
                    for bone in range(2)
                },
            )
            self._contact_points = np.array(contacts, dtype=float)

    def _visible(self, handle: viser.SceneNodeHandle, visible: bool) -> None:
        if self._visibility.get(handle.name) != visible:
            self._visibility[handle.name] = visible
            handle.visible = visible

    def _trail(self, name: str, time_s: float, position: np.ndarray | None) -> None:
        changed = self._trails[name].update(time_s, position)
        if changed:
            pose_bones(
                self._target.scene,
                f"/trails/{name}",
                {slot: (PARKED_M if at is None else at, None) for slot, at in changed.items()},
            )
