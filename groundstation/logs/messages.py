"""Flight telemetry as log messages: tick reports and transitions → (topic, log time, JSON).

:class:`TelemetryEncoder` runs in the log's own process, on the reports the station packs
(:mod:`~.sink`), about seven messages per 120 Hz tick; it only copies numbers into dicts (and
solves one catenary per scene update): 15–25 µs a tick. It never raises on odd input and never
emits NaN or infinity: a message or field it cannot fill with finite numbers is left out.

One clock: every message of a tick is logged at the tick's mocap frame time, and its
``timestamp`` is that same time. Topics, schemas and the frames used are listed in
:mod:`groundstation.logs.schemas`; frames are ``world`` (the mocap's) and, on ``/tf``, ``cf1``,
``cf2``, ``box`` and ``box_desired``.

What the 3D panel shows on ``/scene`` (every 4th tick, 30 Hz at 120 Hz mocap):

- ``box``: a cube of the mission's box size at the mocap pose;
- ``cable``: a line strip along the cable — the catenary between the quads while it hangs free
  (coloured from blue to red by the tension its own weight puts on it, red when taut), or
  straight legs from cf1 to the two contact points on the box's rear edges to cf2 while it
  presses on the box (orange: the tension there is not known from the geometry);
- ``floor`` and ``desired_path``, sent with the first scene update and again every 5 s for
  viewers that open the file late: the floor's friction zones (flat cubes, pale blue for
  slippery to brown for grippy) and the box path of every drag step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from groundstation.cable_shape import free_cable, pressed_cable, tension_fraction
from groundstation.types import BOX, VEHICLES

if TYPE_CHECKING:
    from groundstation.box import ContactGeometry
    from groundstation.mission.plan import PlannedStep
    from groundstation.mission.schema import Mission
    from groundstation.reports import TickReport, Transition
    from groundstation.types import BoxState, Pose, Setpoint, VehicleStatus

Message = tuple[str, int, dict[str, Any]]
"""(topic, log time in ns, JSON-ready message)."""

WORLD = "world"
SCENE_EVERY_TICKS = 4
STATUS_EVERY_TICKS = 12
STATIC_EVERY_NS = 5_000_000_000
PATH_SAMPLE_S = 0.1

LOG_INFO = 2
LOG_WARNING = 3
LINE_STRIP = 0

_NS_PER_S = 1_000_000_000
_DYNAMIC_LIFETIME = {"sec": 0, "nsec": 500_000_000}
_FOREVER = {"sec": 0, "nsec": 0}
_ZERO = np.zeros(3)
_IDENTITY_POSE = {
    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
}
_BOX_COLOR = {"r": 0.85, "g": 0.65, "b": 0.4, "a": 0.9}
_PATH_COLOR = {"r": 0.2, "g": 0.85, "b": 0.3, "a": 0.9}
_CONTACT_COLOR = {"r": 1.0, "g": 0.55, "b": 0.1, "a": 1.0}
_SLACK_RGB = (0.2, 0.5, 1.0)
_TAUT_RGB = (1.0, 0.15, 0.1)
_SLIPPERY_RGB = (0.6, 0.8, 0.95)
_GRIPPY_RGB = (0.55, 0.35, 0.2)
_GRIPPY_FRICTION = 1.0
_FLOOR_THICKNESS_M = 0.002
_CABLE_THICKNESS_M = 0.01
_PATH_THICKNESS_M = 0.008


def log_time_ns(time_s: float) -> int:
    """The log time (ns) of an instant on the station's clock (s)."""
    return round(time_s * 1e9)


def foxglove_time(time_ns: int) -> dict[str, int]:
    """A Foxglove time ``{sec, nsec}`` from nanoseconds (not negative)."""
    sec, nsec = divmod(time_ns, _NS_PER_S)
    return {"sec": sec, "nsec": nsec}


def _finite(record: dict[str, Any]) -> bool:
    """Whether every number of a flat record (floats and lists of floats) is finite.

    Checked on Python floats (``ndarray.tolist``): far cheaper than numpy on 3-vectors.
    """
    for value in record.values():
        if isinstance(value, list):
            if not all(map(math.isfinite, value)):
                return False
        elif isinstance(value, float) and not math.isfinite(value):
            return False
    return True


def _xyz(vector: np.ndarray | Sequence[float]) -> dict[str, float]:
    return {"x": float(vector[0]), "y": float(vector[1]), "z": float(vector[2])}


def _xyzw(quaternion: np.ndarray | Sequence[float]) -> dict[str, float]:
    x, y, z, w = quaternion
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def _yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0)


def _blend(
    low: tuple[float, float, float], high: tuple[float, float, float], f: float, alpha: float
) -> dict[str, float]:
    """The colour a fraction ``f`` of the way from ``low`` to ``high``."""
    r, g, b = (lo + f * (hi - lo) for lo, hi in zip(low, high, strict=True))
    return {"r": r, "g": g, "b": b, "a": alpha}


def _tension_color(tension_n: float) -> dict[str, float]:
    """Blue when slack, red as the tension grows (red when unbounded)."""
    return _blend(_SLACK_RGB, _TAUT_RGB, tension_fraction(tension_n), 1.0)


def _friction_color(friction: float) -> dict[str, float]:
    """Pale blue on a slippery floor to brown on a grippy one."""
    return _blend(_SLIPPERY_RGB, _GRIPPY_RGB, min(friction / _GRIPPY_FRICTION, 1.0), 0.6)


def _metadata(pairs: dict[str, str]) -> list[dict[str, str]]:
    return [{"key": key, "value": value} for key, value in pairs.items()]


def _entity(
    entity_id: str,
    lifetime: dict[str, int],
    *,
    cubes: Sequence[dict[str, Any]] = (),
    lines: Sequence[dict[str, Any]] = (),
    metadata: Sequence[dict[str, str]] = (),
) -> dict[str, Any]:
    """A scene entity in the world frame, without its timestamp (added when sent)."""
    return {
        "frame_id": WORLD,
        "id": entity_id,
        "lifetime": lifetime,
        "frame_locked": False,
        "metadata": list(metadata),
        "arrows": [],
        "cubes": list(cubes),
        "spheres": [],
        "cylinders": [],
        "lines": list(lines),
        "triangles": [],
        "texts": [],
        "models": [],
    }


def _cube(
    position: Sequence[float],
    size: dict[str, float],
    color: dict[str, float],
    orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
) -> dict[str, Any]:
    return {
        "pose": {"position": _xyz(position), "orientation": _xyzw(orientation)},
        "size": size,
        "color": color,
    }


def _line_strip(
    points: Sequence[Sequence[float]], thickness_m: float, color: dict[str, float]
) -> dict[str, Any]:
    return {
        "type": LINE_STRIP,
        "pose": _IDENTITY_POSE,
        "thickness": thickness_m,
        "scale_invariant": False,
        "points": [
            {"x": x, "y": y, "z": z} for x, y, z in np.asarray(points, dtype=float).tolist()
        ],
        "color": color,
        "colors": [],
        "indices": [],
    }


def _floor_entity(mission: Mission) -> dict[str, Any]:
    """The floor inside the geofence at the default friction, and each friction zone."""
    surface, fence = mission.surface, mission.safety.geofence
    low, high = np.array(fence.min_m[:2]), np.array(fence.max_m[:2])
    cubes = [
        _cube(
            (*((low + high) / 2.0), -_FLOOR_THICKNESS_M / 2.0),
            {"x": float(high[0] - low[0]), "y": float(high[1] - low[1]), "z": _FLOOR_THICKNESS_M},
            _friction_color(surface.friction),
        )
    ]
    pairs = {"friction": f"{surface.friction:g}"}
    for number, zone in enumerate(surface.zones, start=1):
        zone_low, zone_high = np.array(zone.min_m), np.array(zone.max_m)
        size = zone_high - zone_low
        cubes.append(
            _cube(
                (*((zone_low + zone_high) / 2.0), _FLOOR_THICKNESS_M / 4.0),
                {"x": float(size[0]), "y": float(size[1]), "z": _FLOOR_THICKNESS_M / 2.0},
                _friction_color(zone.friction),
            )
        )
        pairs[zone.name or f"zone {number}"] = f"friction {zone.friction:g}"
    return _entity("floor", _FOREVER, cubes=cubes, metadata=_metadata(pairs))


def _path_entity(plan: Sequence[PlannedStep]) -> dict[str, Any] | None:
    """The box path of every drag step, sampled every 0.1 s (None without drag steps)."""
    lines, pairs = [], {}
    for step in plan:
        if step.action != "drag" or step.box_path is None:
            continue
        path = step.box_path
        times = np.append(np.arange(0.0, path.duration_s, PATH_SAMPLE_S), path.duration_s)
        points = np.array([path.sample(float(t)).position for t in times])
        points = points[np.all(np.isfinite(points), axis=1)]
        if len(points) >= 2:
            lines.append(_line_strip(points, _PATH_THICKNESS_M, _PATH_COLOR))
            pairs[f"step {step.index + 1}"] = f"{step.action}, {path.duration_s:g} s"
    if not lines:
        return None
    return _entity("desired_path", _FOREVER, lines=lines, metadata=_metadata(pairs))


class TelemetryEncoder:
    """Turns one flight's tick reports and transitions into log messages.

    Stateful (tick counts for the slower topics, the last frame index, the last state per
    step), so one encoder serves one flight, from one thread.

    Args:
        mission: the mission flown (box size, cable, floor, geofence).
        plan: its resolved plan (the drag steps' box paths are drawn).
    """

    def __init__(self, mission: Mission, plan: Sequence[PlannedStep]) -> None:
        # Here, not at the top: the encoder is built in the station's process and unpickled
        # in the log's, which then never imports the mission's schema (pydantic, ~0.1 s).
        from groundstation.mission.plan import box_geometry

        width, length, height = mission.box.size_m
        self._box = box_geometry(mission)
        self._box_size = {"x": float(length), "y": float(width), "z": float(height)}
        self._cable_length_m = mission.cable.length_m
        self._cable_density = mission.cable.linear_density_kg_m
        path = _path_entity(plan)
        self._static = [_floor_entity(mission)] + ([] if path is None else [path])
        self._ticks = 0
        self._static_sent_ns: int | None = None
        self._last_state: tuple[int, str] | None = None

    # --- ticks ---------------------------------------------------------------------------

    def tick(
        self,
        report: TickReport,
        box_state: BoxState | None,
        runner_contact: ContactGeometry | None,
        in_contact: bool,
    ) -> list[Message]:
        """The messages of one tick.

        Args:
            report: what the tick did.
            box_state: the box's estimated state this tick, if known.
            runner_contact: the contact geometry of the current step, if it has one.
            in_contact: the cable is pressed on the box (initial contact or action).

        Returns:
            ``(topic, log_time_ns, message)`` for ``/tf``, ``/box/state``, ``/box/desired``,
            ``/cfN/state``, ``/cfN/setpoint``, ``/station/tick`` as available, ``/cfN/status``
            every 12th tick and ``/scene`` every 4th.
        """
        time_ns = log_time_ns(report.frame.time_s)
        stamp = foxglove_time(time_ns)
        # Each finite pose as (position, orientation xyzw) lists, made once for every message.
        seen: dict[str, tuple[list[float], list[float]]] = {}
        poses: dict[str, Pose] = {}
        for name, pose in report.frame.poses.items():
            position, orientation = pose.position.tolist(), pose.quaternion_xyzw.tolist()
            if all(map(math.isfinite, position)) and all(map(math.isfinite, orientation)):
                seen[name] = position, orientation
                poses[name] = pose
        box = desired = None
        if box_state is not None:
            box = _box_record(
                stamp, box_state.position, box_state.velocity, box_state.yaw_rad, box_state.tilt_rad
            )
            if not _finite(box):
                box = box_state = None
            else:
                _add_tip(box, report.box_tip_rad)
                box["faces"] = int(report.faces_rolled)
        if report.desired_box is not None:
            desired = _box_record(stamp, report.desired_box[0], _ZERO, report.desired_box[1], 0.0)
            if not _finite(desired):
                desired = None
            else:
                _add_tip(desired, report.desired_tip_rad)

        messages: list[Message] = []
        transforms = self._transforms(stamp, seen, desired)
        if transforms:
            messages.append(("/tf", time_ns, {"transforms": transforms}))
        if box is not None:
            messages.append(("/box/state", time_ns, box))
        if desired is not None:
            messages.append(("/box/desired", time_ns, desired))
        for name in VEHICLES:
            messages.extend(self._vehicle(stamp, time_ns, name, report, seen.get(name)))
        tick = self._tick_message(stamp, report)
        if tick is not None:
            messages.append(("/station/tick", time_ns, tick))
        if self._ticks % SCENE_EVERY_TICKS == 0:
            scene = self._scene(
                time_ns,
                stamp,
                poses,
                box_state,
                runner_contact,
                in_contact,
                report.cable_tension_n,
            )
            if scene is not None:
                messages.append(("/scene", time_ns, scene))
        self._ticks += 1
        return messages

    def _transforms(
        self,
        stamp: dict[str, int],
        poses: dict[str, tuple[list[float], list[float]]],
        desired: dict[str, Any] | None,
    ) -> list[dict[str, Any]]:
        frames = [(name, *poses[name]) for name in (*VEHICLES, BOX) if name in poses]
        if desired is not None:
            frames.append(("box_desired", desired["position"], _yaw_quaternion(desired["yaw"])))
        return [
            {
                "timestamp": stamp,
                "parent_frame_id": WORLD,
                "child_frame_id": child,
                "translation": _xyz(position),
                "rotation": _xyzw(rotation),
            }
            for child, position, rotation in frames
        ]

    def _vehicle(
        self,
        stamp: dict[str, int],
        time_ns: int,
        name: str,
        report: TickReport,
        pose: tuple[list[float], list[float]] | None,
    ) -> list[Message]:
        """A quad's state (when seen: position and orientation lists), setpoint (when sent)
        and status (every 12th tick)."""
        messages: list[Message] = []
        setpoint = report.setpoints.get(name)
        commanded = None if setpoint is None else _setpoint(stamp, setpoint)
        if commanded is not None and not _finite(commanded):
            commanded = None
        if pose is not None:
            velocity = [0.0, 0.0, 0.0] if commanded is None else commanded["velocity"]
            state = {
                "timestamp": stamp,
                "position": pose[0],
                "velocity": velocity,
                "orientation": pose[1],
            }
            tension = report.cable_tension_n.get(name, math.nan)
            if math.isfinite(tension):
                state["cable_tension"] = float(tension)
            messages.append((f"/{name}/state", time_ns, state))
        if commanded is not None:
            messages.append((f"/{name}/setpoint", time_ns, commanded))
        status = report.statuses.get(name)
        if status is not None and self._ticks % STATUS_EVERY_TICKS == 0:
            messages.append((f"/{name}/status", time_ns, _status(stamp, status)))
        return messages

    def _tick_message(self, stamp: dict[str, int], report: TickReport) -> dict[str, Any] | None:
        frame = report.frame
        tick = {
            "timestamp": stamp,
            "compute_ms": float(report.compute_ms),
            "frame_age_ms": float(frame.received_s - frame.time_s) * 1e3,
            "missed": int(report.missed_frames),
            "in_flight": report.flight_start_s is not None,
        }
        return tick if _finite(tick) else None

    # --- the 3D scene --------------------------------------------------------------------

    def _scene(
        self,
        time_ns: int,
        stamp: dict[str, int],
        poses: dict[str, Pose],
        box_state: BoxState | None,
        contact: ContactGeometry | None,
        in_contact: bool,
        tensions: dict[str, float],
    ) -> dict[str, Any] | None:
        entities = []
        box_pose = poses.get(BOX)
        if box_pose is not None:
            cube = _cube(box_pose.position, self._box_size, _BOX_COLOR, box_pose.quaternion_xyzw)
            entities.append(_entity("box", _DYNAMIC_LIFETIME, cubes=[cube]))
        if VEHICLES[0] in poses and VEHICLES[1] in poses:
            ends = (poses[VEHICLES[0]].position, poses[VEHICLES[1]].position)
            if in_contact:
                tension = _pressed_tension(tensions)
                cable = self._pressed_cable(ends, box_pose, box_state, contact, tension)
            else:
                cable = self._free_cable(ends)
            if cable is not None:
                entities.append(cable)
        if self._static_sent_ns is None or time_ns - self._static_sent_ns >= STATIC_EVERY_NS:
            self._static_sent_ns = time_ns
            entities.extend(self._static)
        if not entities:
            return None
        return {
            "deletions": [],
            "entities": [{"timestamp": stamp, **entity} for entity in entities],
        }

    def _free_cable(self, ends: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
        """The hanging catenary, or a straight taut cable when the quads are a cable apart."""
        shape = free_cable(*ends, self._cable_length_m, self._cable_density)
        pairs = {"shape": shape.kind}
        if math.isfinite(shape.tension_n):
            pairs["tension_n"] = f"{shape.tension_n:.3f}"
        line = _line_strip(shape.points, _CABLE_THICKNESS_M, _tension_color(shape.tension_n))
        return _entity("cable", _DYNAMIC_LIFETIME, lines=[line], metadata=_metadata(pairs))

    def _pressed_cable(
        self,
        ends: tuple[np.ndarray, np.ndarray],
        box_pose: Pose | None,
        box_state: BoxState | None,
        contact: ContactGeometry | None,
        tension_n: float,
    ) -> dict[str, Any] | None:
        """Straight legs cf1 → contact 1 → contact 2 → cf2 (None without a box or contact).

        The contact points sit on the box's rear edges, turned by its estimated yaw (the
        heading the contact is placed by), or by its mocap yaw without an estimate. The
        estimated tension goes in the metadata when known.
        """
        if contact is None or (box_pose is None and box_state is None):
            return None
        centre = box_state.position if box_pose is None else box_pose.position
        yaw = box_pose.yaw_rad if box_state is None else box_state.yaw_rad
        shape = pressed_cable(*ends, self._box, centre, yaw, contact, tension_n)
        if shape is None:
            return None
        pairs = {"shape": shape.kind}
        if math.isfinite(shape.tension_n):
            pairs["tension_n"] = f"{shape.tension_n:.3f}"
        line = _line_strip(shape.points, _CABLE_THICKNESS_M, _CONTACT_COLOR)
        return _entity("cable", _DYNAMIC_LIFETIME, lines=[line], metadata=_metadata(pairs))

    # --- transitions ---------------------------------------------------------------------

    def transition(self, transition: Transition) -> list[Message]:
        """A ``/station/phase`` record and a ``/log`` line for a change of state.

        The line reads ``step 2 drag: free → initial_contact: <reason>`` (``start →`` for a
        step's first state, the state alone when it does not change); it is a warning when
        the transition is marked as one (a retry, an abort, stale mocap), information
        otherwise.
        """
        time_ns = log_time_ns(transition.time_s)
        stamp = foxglove_time(time_ns)
        state = transition.state.value
        previous = None
        if self._last_state is not None and self._last_state[0] == transition.step:
            previous = self._last_state[1]
        self._last_state = (transition.step, state)
        if previous is None:
            change = f"start → {state}"
        elif previous == state:
            change = state
        else:
            change = f"{previous} → {state}"
        phase = {
            "timestamp": stamp,
            "step": transition.step,
            "name": f"{transition.step + 1}:{transition.action}",
            "action": transition.action,
            "state": state,
            "reason": transition.reason,
        }
        warning = transition.warning
        log = {
            "timestamp": stamp,
            "level": LOG_WARNING if warning else LOG_INFO,
            "message": f"step {transition.step + 1} {transition.action}: {change}: "
            f"{transition.reason}",
            "name": "station",
            "file": "",
            "line": 0,
        }
        return [("/station/phase", time_ns, phase), ("/log", time_ns, log)]


def _pressed_tension(tensions: dict[str, float]) -> float:
    """The larger estimated tension of the two legs (N), nan when neither is known."""
    known = [value for value in tensions.values() if math.isfinite(value)]
    return max(known) if known else math.nan


def _box_record(
    stamp: dict[str, int],
    position: np.ndarray,
    velocity: np.ndarray,
    yaw_rad: float,
    tilt_rad: float,
) -> dict[str, Any]:
    return {
        "timestamp": stamp,
        "position": np.asarray(position, dtype=float).tolist(),
        "velocity": np.asarray(velocity, dtype=float).tolist(),
        "yaw": float(yaw_rad),
        "tilt": float(tilt_rad),
    }


def _add_tip(record: dict[str, Any], tip_rad: float) -> None:
    """Put the tip angle into a box record when it is known."""
    if math.isfinite(tip_rad):
        record["tip"] = float(tip_rad)


def _setpoint(stamp: dict[str, int], setpoint: Setpoint) -> dict[str, Any]:
    return {
        "timestamp": stamp,
        "position": setpoint.position.tolist(),
        "velocity": setpoint.velocity.tolist(),
        "acceleration": setpoint.acceleration.tolist(),
        "yaw": float(setpoint.yaw_rad),
        "yaw_rate": float(setpoint.yaw_rate_rad_s),
    }


def _status(stamp: dict[str, int], status: VehicleStatus) -> dict[str, Any]:
    """A status record; battery, link quality and thrust only when known (finite)."""
    message: dict[str, Any] = {
        "timestamp": stamp,
        "armed": bool(status.armed),
        "flying": bool(status.flying),
        "locked": bool(status.locked),
        "link": status.link.value,
    }
    for key, value in (
        ("battery_v", status.battery_v),
        ("link_quality", status.link_quality),
        ("thrust_n", status.thrust_n),
    ):
        if math.isfinite(value):
            message[key] = float(value)
    return message
