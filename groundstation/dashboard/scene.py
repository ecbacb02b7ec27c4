"""The dashboard's 3D scene in viser: floor, fence, planned paths, quads, cable, box, ghost.

:class:`Scene` adds the fixed parts once from an :class:`~.model.Overview` and then moves the
live parts to each :class:`~.model.DashboardFrame` it is given, inside one ``atomic()`` block
so a browser applies a frame at once. viser wants quaternions as (w, x, y, z); ours are
(x, y, z, w) — converted here and nowhere else.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import viser

from groundstation.dashboard.model import DashboardFrame, Overview
from groundstation.types import VEHICLES

TRAIL_S = 3.0
TENSION_SCALE_N = 0.1
"""Tension at which the cable's colour is halfway from slack blue to taut red."""

_SLACK = np.array((50, 130, 255))
_TAUT = np.array((255, 40, 25))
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


def tension_rgb(tension_n: float) -> tuple[int, int, int]:
    """Blue when slack, red as the tension grows (red when unbounded, grey when unknown)."""
    if math.isnan(tension_n):
        return (150, 150, 150)
    f = tension_n / (tension_n + TENSION_SCALE_N) if math.isfinite(tension_n) else 1.0
    r, g, b = (_SLACK + f * (_TAUT - _SLACK)).round().astype(int)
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


def _colors(rgb: tuple[int, int, int], shape: tuple[int, ...]) -> np.ndarray:
    """One colour for every segment end (viser wants them per end)."""
    return np.broadcast_to(np.array(rgb, dtype=np.uint8), shape).copy()


class Scene:
    """The 3D view of one flight.

    Args:
        server: the viser server to draw on.
        overview: the flight's fixed parts.
    """

    def __init__(self, server: viser.ViserServer, overview: Overview) -> None:
        self._server = server
        self._overview = overview
        self._trails: dict[str, deque[tuple[float, np.ndarray]]] = {
            name: deque() for name in (*VEHICLES, "box")
        }
        self._visibility: dict[str, bool] = {}
        self._cable_look: tuple[int, tuple[int, int, int]] | None = None
        scene = server.scene
        # Shadow maps cost a software-WebGL browser more than half its frame rate (0.2 → 0.5
        # pictures a second measured with tools/dashboard_lag.py on a loaded 2-core machine).
        scene.configure_default_lights(cast_shadow=False)
        self._add_floor(scene, overview)
        self._add_camera(server, overview)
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
            self.labels[name] = scene.add_label(
                f"/{name}/label", name, position=(0.0, 0.0, 0.08), anchor="bottom-center"
            )
            self.quads[name] = frame
        self.cable = scene.add_line_segments(
            "/cable", _HIDDEN, (150, 150, 150), thickness=0.012, visible=False
        )
        self.contacts = scene.add_point_cloud(
            "/contacts",
            np.zeros((2, 3)),
            _CONTACT_COLOR,
            point_size=0.03,
            point_shape="circle",
            visible=False,
        )
        self.trails = {
            name: scene.add_line_segments(
                f"/trails/{name}",
                _HIDDEN,
                _TRAIL_COLORS[name],
                thickness=3.0,
                thickness_units="screen",
                visible=False,
            )
            for name in self._trails
        }

    @staticmethod
    def _add_camera(server: viser.ViserServer, overview: Overview) -> None:
        """Looking at the middle of the paths (or the start) from behind and above."""
        points = [*overview.paths, np.array(list(overview.start_positions.values()))]
        centre = np.mean(np.concatenate([p for p in points if len(p)]), axis=0)
        centre[2] = 0.2
        server.initial_camera.look_at = tuple(centre)
        server.initial_camera.position = tuple(centre + np.array([-1.1, -1.7, 1.3]))
        server.initial_camera.up = (0.0, 0.0, 1.0)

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

    def clear_trails(self) -> None:
        """Forget the trails and stop drawing them (after a jump in time: a replay seek)."""
        for name, trail in self._trails.items():
            trail.clear()
            self._visible(self.trails[name], False)

    def show(self, frame: DashboardFrame) -> None:
        """Move everything to one frame.

        Every property set is a message to each browser, so only what changed is set. The
        trails are redrawn with everything else: drawn less often, their ends trailed the
        quads by up to that many frames (seconds, once frames are paced by a slow browser).
        """
        with self._server.atomic():
            for name in VEHICLES:
                quad = frame.quads.get(name)
                handle = self.quads[name]
                self._visible(handle, quad is not None)
                if quad is not None:
                    handle.position = tuple(quad.position)
                    handle.wxyz = wxyz(quad.quaternion_xyzw)
                    self._trail(name, frame.time_s, quad.position)
            box_seen = frame.box_position is not None and frame.box_quaternion_xyzw is not None
            self._visible(self.box, box_seen)
            if box_seen:
                self.box.position = tuple(frame.box_position)  # type: ignore[arg-type]
                self.box.wxyz = wxyz(frame.box_quaternion_xyzw)  # type: ignore[arg-type]
                self._trail("box", frame.time_s, frame.box_position)  # type: ignore[arg-type]
            self._visible(self.ghost, frame.desired is not None)
            if frame.desired is not None:
                position, yaw = frame.desired
                self.ghost.position = tuple(position)
                self.ghost.wxyz = (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))
            cable = frame.cable
            self._visible(self.cable, cable is not None)
            if cable is not None:
                segments = polyline_segments(cable.points)
                rgb = tension_rgb(cable.tension_n)
                if (len(segments), rgb) != self._cable_look:
                    self._cable_look = (len(segments), rgb)
                    self.cable.colors = _colors(rgb, segments.shape)
                self.cable.points = segments.astype(np.float32)
            touching = cable is not None and len(cable.contacts) > 0
            self._visible(self.contacts, touching)
            if touching:
                self.contacts.points = cable.contacts.astype(np.float32)  # type: ignore[union-attr]
            for name, trail in self._trails.items():
                handle = self.trails[name]
                self._visible(handle, len(trail) >= 2)
                if len(trail) >= 2:
                    points = polyline_segments(np.array([p for _, p in trail]))
                    handle.colors = _colors(_TRAIL_COLORS[name], points.shape)
                    handle.points = points.astype(np.float32)

    def _visible(self, handle: viser.SceneNodeHandle, visible: bool) -> None:
        if self._visibility.get(handle.name) != visible:
            self._visibility[handle.name] = visible
            handle.visible = visible

    def _trail(self, name: str, time_s: float, position: np.ndarray) -> None:
        trail = self._trails[name]
        if trail and time_s < trail[-1][0]:
            trail.clear()
        if not trail or float(np.linalg.norm(position - trail[-1][1])) > 0.005:
            trail.append((time_s, np.array(position, dtype=float)))
        while trail and trail[0][0] < time_s - TRAIL_S:
            trail.popleft()
