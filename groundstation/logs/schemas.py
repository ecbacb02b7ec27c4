"""JSON Schemas of the flight log's messages, and which topic carries which.

A flight log is an MCAP file of JSON messages (message encoding ``json``), each channel with a
JSON Schema (schema encoding ``jsonschema``) named by the schema's title. Three schemas are
Foxglove's own, written out here field for field as in ``@foxglove/schemas`` 2.1.0, so that
Foxglove's 3D and Log panels recognise them by name: ``foxglove.FrameTransforms`` (``/tf``),
``foxglove.SceneUpdate`` (``/scene``) and ``foxglove.Log`` (``/log``). The others are the
station's own flat records (``catenary.*``).

Every message has a ``timestamp``, a Foxglove time ``{sec, nsec}`` equal to its MCAP log time.
World frame: right-handed, z up, metres, seconds, radians; quaternions are x, y, z, w.

Foxglove's schema parser rejects objects without ``properties``, union types such as
``["number", "null"]``, ``null`` types and arrays of arrays, so none of these schemas use them:
a value the station cannot compute (a battery voltage it does not know) is left out of the
message, never sent as null or NaN.
"""

from __future__ import annotations

from typing import Any

Schema = dict[str, Any]

SCHEMA_ENCODING = "jsonschema"
"""MCAP schema encoding of every channel."""

MESSAGE_ENCODING = "json"
"""MCAP message encoding of every channel."""

_DRAFT_07 = "http://json-schema.org/draft-07/schema#"


# --- building blocks ---------------------------------------------------------------------------


def _number(description: str) -> Schema:
    return {"type": "number", "description": description}


def _count(description: str) -> Schema:
    return {"type": "integer", "minimum": 0, "description": description}


def _string(description: str) -> Schema:
    return {"type": "string", "description": description}


def _boolean(description: str) -> Schema:
    return {"type": "boolean", "description": description}


def _object(
    title: str,
    description: str,
    properties: dict[str, Schema],
    optional: tuple[str, ...] = (),
) -> Schema:
    """An object whose properties are all required but ``optional``; no others allowed."""
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": [name for name in properties if name not in optional],
        "additionalProperties": False,
    }


def _array(description: str, items: Schema) -> Schema:
    return {"type": "array", "description": description, "items": items}


def _enum(title: str, description: str, values: tuple[str, ...]) -> Schema:
    """An integer enumeration, as Foxglove writes them: one ``const`` per named value."""
    return {
        "title": title,
        "description": description,
        "oneOf": [
            {"title": name, "const": value, "description": name.replace("_", " ").lower()}
            for value, name in enumerate(values)
        ],
    }


def _time(description: str) -> Schema:
    return {
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "required": ["sec", "nsec"],
        "additionalProperties": False,
    }


def _duration(description: str) -> Schema:
    return {
        "type": "object",
        "title": "duration",
        "description": description,
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "required": ["sec", "nsec"],
        "additionalProperties": False,
    }


def _vector3(description: str) -> Schema:
    axes = {axis: _number(f"{axis} component") for axis in "xyz"}
    return _object("foxglove.Vector3", description, axes)


def _quaternion(description: str) -> Schema:
    parts = {part: _number(f"{part} value") for part in "xyzw"}
    return _object("foxglove.Quaternion", description, parts)


def _color(description: str) -> Schema:
    channels = {
        "r": _number("Red value between 0 and 1"),
        "g": _number("Green value between 0 and 1"),
        "b": _number("Blue value between 0 and 1"),
        "a": _number("Alpha value between 0 and 1"),
    }
    return _object("foxglove.Color", description, channels)


def _pose(description: str) -> Schema:
    return _object(
        "foxglove.Pose",
        description,
        {
            "position": _vector3("Point denoting position in 3D space"),
            "orientation": _quaternion("Quaternion denoting orientation in 3D space"),
        },
    )


def _point3(description: str) -> Schema:
    axes = {axis: _number(f"{axis} coordinate position") for axis in "xyz"}
    return _object("foxglove.Point3", description, axes)


def _top(schema: Schema) -> Schema:
    """A schema as it is embedded in the file: top level, with its draft."""
    return {"$schema": _DRAFT_07, **schema}


# --- Foxglove's schemas --------------------------------------------------------------------------


def _frame_transform() -> Schema:
    return _object(
        "foxglove.FrameTransform",
        "A transform between two reference frames in 3D space",
        {
            "timestamp": _time("Timestamp of transform"),
            "parent_frame_id": _string("Name of the parent frame"),
            "child_frame_id": _string("Name of the child frame"),
            "translation": _vector3("Position of the child frame's origin in the parent frame"),
            "rotation": _quaternion("Orientation of the child frame in the parent frame"),
        },
    )


def _frame_transforms() -> Schema:
    return _object(
        "foxglove.FrameTransforms",
        "An array of FrameTransform messages",
        {"transforms": _array("Array of transforms", _frame_transform())},
    )


def _arrow() -> Schema:
    return _object(
        "foxglove.ArrowPrimitive",
        "A primitive representing an arrow",
        {
            "pose": _pose("Position of the arrow's tail and orientation of the arrow"),
            "shaft_length": _number("Length of the arrow shaft"),
            "shaft_diameter": _number("Diameter of the arrow shaft"),
            "head_length": _number("Length of the arrow head"),
            "head_diameter": _number("Diameter of the arrow head"),
            "color": _color("Color of the arrow"),
        },
    )


def _sized(title: str, description: str, extra: dict[str, Schema] | None = None) -> Schema:
    """Cube, sphere or cylinder: a pose, a size, maybe more, and a colour."""
    properties = {
        "pose": _pose("Position of the center and orientation"),
        "size": _vector3("Size along each axis"),
        **(extra or {}),
        "color": _color("Color"),
    }
    return _object(title, description, properties)


def _line() -> Schema:
    return _object(
        "foxglove.LinePrimitive",
        "A primitive representing a series of points connected by lines",
        {
            "type": _enum(
                "foxglove.LineType",
                "Drawing primitive to use for lines",
                ("LINE_STRIP", "LINE_LOOP", "LINE_LIST"),
            ),
            "pose": _pose("Origin of lines relative to reference frame"),
            "thickness": _number("Line thickness"),
            "scale_invariant": _boolean("Whether thickness is in pixels rather than metres"),
            "points": _array("Points along the line", _point3("A point")),
            "color": _color("Solid color to use for the whole line, when colors is empty"),
            "colors": _array("Per-point colors, or empty", _color("A colour")),
            "indices": _array(
                "Indices into points and colors to draw, or empty for all",
                {"type": "integer", "minimum": 0},
            ),
        },
    )


def _triangles() -> Schema:
    return _object(
        "foxglove.TriangleListPrimitive",
        "A primitive representing a set of triangles or a surface tiled by triangles",
        {
            "pose": _pose("Origin of triangles relative to reference frame"),
            "points": _array("Vertices to use for triangles", _point3("A vertex")),
            "color": _color("Solid color to use for the whole shape, when colors is empty"),
            "colors": _array("Per-vertex colors, or empty", _color("A colour")),
            "indices": _array(
                "Indices into points and colors to draw, or empty for all",
                {"type": "integer", "minimum": 0},
            ),
        },
    )


def _text() -> Schema:
    return _object(
        "foxglove.TextPrimitive",
        "A primitive representing a text label",
        {
            "pose": _pose("Position of the center of the text box and orientation"),
            "billboard": _boolean("Whether the text should respect pose.orientation"),
            "font_size": _number("Font size (height of one line of text)"),
            "scale_invariant": _boolean("Whether font_size is in pixels rather than metres"),
            "color": _color("Color of the text"),
            "text": _string("Text"),
        },
    )


def _model() -> Schema:
    return _object(
        "foxglove.ModelPrimitive",
        "A primitive representing a 3D model file loaded from an external URL or embedded data",
        {
            "pose": _pose("Origin of model relative to reference frame"),
            "scale": _vector3("Scale factor to apply to the model along each axis"),
            "color": _color("Solid color to use for the whole model if override_color is true"),
            "override_color": _boolean("Whether to use the color field to override the model's"),
            "url": _string("URL pointing to model file, or empty when data is given"),
            "media_type": _string("Media type of embedded model (e.g. model/gltf-binary)"),
            "data": {
                "type": "string",
                "contentEncoding": "base64",
                "description": "Embedded model, or empty when url is given",
            },
        },
    )


def _scene_entity() -> Schema:
    return _object(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene",
        {
            "timestamp": _time("Timestamp of the entity"),
            "frame_id": _string("Frame of reference"),
            "id": _string("Identifier for the entity, unique within its topic"),
            "lifetime": _duration("Length of time the entity is shown; zero: until replaced"),
            "frame_locked": _boolean("Whether the entity moves with its frame"),
            "metadata": _array(
                "Additional user-provided metadata associated with the entity",
                _object(
                    "foxglove.KeyValuePair",
                    "A key with its associated value",
                    {"key": _string("Key"), "value": _string("Value")},
                ),
            ),
            "arrows": _array("Arrow primitives", _arrow()),
            "cubes": _array(
                "Cube primitives", _sized("foxglove.CubePrimitive", "A primitive cube")
            ),
            "spheres": _array(
                "Sphere primitives",
                _sized("foxglove.SpherePrimitive", "A primitive sphere or ellipsoid"),
            ),
            "cylinders": _array(
                "Cylinder primitives",
                _sized(
                    "foxglove.CylinderPrimitive",
                    "A primitive cylinder, elliptic cylinder or truncated cone",
                    {
                        "bottom_scale": _number("0-1, ratio of the bottom diameter to size"),
                        "top_scale": _number("0-1, ratio of the top diameter to size"),
                    },
                ),
            ),
            "lines": _array("Line primitives", _line()),
            "triangles": _array("Triangle list primitives", _triangles()),
            "texts": _array("Text primitives", _text()),
            "models": _array("Model primitives", _model()),
        },
    )


def _scene_update() -> Schema:
    deletion = _object(
        "foxglove.SceneEntityDeletion",
        "Command to remove previously published entities",
        {
            "timestamp": _time("Timestamp of the deletion"),
            "type": _enum(
                "foxglove.SceneEntityDeletionType",
                "Type of deletion action to perform",
                ("MATCHING_ID", "ALL"),
            ),
            "id": _string("Identifier which must match if type is MATCHING_ID"),
        },
    )
    return _object(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        {
            "deletions": _array("Scene entities to delete", deletion),
            "entities": _array("Scene entities to add or replace", _scene_entity()),
        },
    )


def _log() -> Schema:
    return _object(
        "foxglove.Log",
        "A log message",
        {
            "timestamp": _time("Timestamp of log message"),
            "level": _enum(
                "foxglove.LogLevel",
                "Log level",
                ("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"),
            ),
            "message": _string("Log message"),
            "name": _string("Process or node name"),
            "file": _string("Filename"),
            "line": _count("Line number in the file"),
        },
    )


# --- the station's own flat records --------------------------------------------------------------


def _xyz(description: str) -> Schema:
    return {
        "type": "array",
        "description": description,
        "items": {"type": "number"},
        "minItems": 3,
        "maxItems": 3,
    }


def _box_state() -> Schema:
    return _object(
        "catenary.BoxState",
        "The box's motion (estimated from mocap on /box/state, desired on /box/desired)",
        {
            "timestamp": _time("Mocap frame time, equal to the log time"),
            "position": _xyz("Centre of mass x, y, z (m, world)"),
            "velocity": _xyz("Centre-of-mass velocity (m/s, world); zeros on /box/desired"),
            "yaw": _number("Heading of the box's forward axis about world z (rad, continuous)"),
            "tilt": _number(
                "Rotation away from resting flat on the nearest face, raw from mocap (rad, 0 at "
                "rest, folded into [0, π/4]); on /box/desired always 0"
            ),
            "tip": _number(
                "How far the box is tipped (rad): during a roll step its rotation about the "
                "pivot edges since the step began, continuous across faces (π/2 a face; on "
                "/box/desired the tip the profile wants); otherwise the tilt off the nearest "
                "face, de-noised over 0.5 s. Absent where unknown"
            ),
            "faces": _count("Faces the box has been rolled over since the flight began"),
        },
        optional=("tip", "faces"),
    )


def _vehicle_state() -> Schema:
    return _object(
        "catenary.VehicleState",
        "A quad's pose from mocap",
        {
            "timestamp": _time("Mocap frame time, equal to the log time"),
            "position": _xyz("Position x, y, z (m, world), from mocap"),
            "velocity": _xyz(
                "Velocity commanded in this tick's setpoint (m/s, world); zeros when no "
                "setpoint was sent. Not a measurement: see /cfN/setpoint"
            ),
            "orientation": {
                "type": "array",
                "description": "Orientation quaternion x, y, z, w, from mocap",
                "items": {"type": "number"},
                "minItems": 4,
                "maxItems": 4,
            },
            "cable_tension": _number(
                "Estimated cable tension at this quad (N), from its thrust and acceleration; "
                "absent until known"
            ),
        },
        optional=("cable_tension",),
    )


def _setpoint() -> Schema:
    return _object(
        "catenary.Setpoint",
        "The full-state setpoint sent to a quad in this tick (after the safety clamp)",
        {
            "timestamp": _time("Mocap frame time of the tick, equal to the log time"),
            "position": _xyz("Position (m, world)"),
            "velocity": _xyz("Velocity (m/s, world)"),
            "acceleration": _xyz("Acceleration, gravity excluded (m/s², world)"),
            "yaw": _number("Heading (rad)"),
            "yaw_rate": _number("Heading rate (rad/s)"),
        },
    )


def _vehicle_status() -> Schema:
    return _object(
        "catenary.VehicleStatus",
        "What the driver reports of a quad; a value it does not know is left out",
        {
            "timestamp": _time("Mocap frame time of the tick, equal to the log time"),
            "armed": _boolean("Motors armed"),
            "flying": _boolean("Motors producing thrust"),
            "locked": _boolean("The vehicle refuses to fly until reset"),
            "battery_v": _number("Battery voltage (V); absent when unknown"),
            "link_quality": _number("Link quality, 0 to 1; absent when unknown"),
            "thrust_n": _number("Collective thrust commanded now (N); absent when unknown"),
            "link": {
                "type": "string",
                "description": "State of the link",
                "enum": ["connected", "lost", "closed"],
            },
        },
        optional=("battery_v", "link_quality", "thrust_n"),
    )


def _phase() -> Schema:
    return _object(
        "catenary.Phase",
        "A change of state of the plan's state machine, with why",
        {
            "timestamp": _time("Time of the change, equal to the log time"),
            "step": _count("Index of the plan step (0-based)"),
            "name": _string("The step as the metrics name it: '<step + 1>:<action>'"),
            "action": _string("What the step does: takeoff, move, drag, roll, hold or land"),
            "state": _string("The state entered (e.g. free, initial_contact, action, done)"),
            "reason": _string("Why, for people"),
        },
    )


def _tick() -> Schema:
    return _object(
        "catenary.Tick",
        "One tick of the station's loop",
        {
            "timestamp": _time("Mocap frame time, equal to the log time"),
            "compute_ms": _number("Time the tick took to compute (ms)"),
            "frame_age_ms": _number("Age of the mocap frame when the station received it (ms)"),
            "missed": _count(
                "Mocap frames missed since the previous tick: frames whose tick could not run "
                "before the next frame was due (older logs: a boolean)"
            ),
            "in_flight": _boolean(
                "The tick is the flight's: from the arming on; false on the ground before the "
                "start (waiting for Start, pre-flight checks)"
            ),
        },
    )


SCHEMAS: dict[str, Schema] = {
    schema["title"]: _top(schema)
    for schema in (
        _frame_transforms(),
        _scene_update(),
        _log(),
        _box_state(),
        _vehicle_state(),
        _setpoint(),
        _vehicle_status(),
        _phase(),
        _tick(),
    )
}
"""Schema name (its title) → JSON Schema (draft-07)."""

TOPICS: dict[str, str] = {
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/log": "foxglove.Log",
    "/box/state": "catenary.BoxState",
    "/box/desired": "catenary.BoxState",
    "/cf1/state": "catenary.VehicleState",
    "/cf2/state": "catenary.VehicleState",
    "/cf1/setpoint": "catenary.Setpoint",
    "/cf2/setpoint": "catenary.Setpoint",
    "/cf1/status": "catenary.VehicleStatus",
    "/cf2/status": "catenary.VehicleStatus",
    "/station/phase": "catenary.Phase",
    "/station/tick": "catenary.Tick",
}
"""Topic → name of the schema of its messages."""
