"""Typed, frozen mission objects: what a mission YAML file may say, with units and defaults.

Every model forbids unknown keys. Angles accept a number of radians or a short expression of
π such as ``pi/12`` or ``-3*pi/4``. Structural checks (types, ranges, one-of choices) live here;
checks that need several sections at once (geometry against the cable length, vehicle names
against the mocap map) live in :mod:`groundstation.mission.semantics`.
"""

from __future__ import annotations

import itertools
import math
import re
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

from groundstation.vehicles import DEFAULT_PROFILE, PROFILES

# Applied to the stripped text; no two repeats can split the same run of spaces, so a match
# takes time linear in the text (a pattern like \s*\*?\s* is quadratic on a run of spaces).
_PI_EXPRESSION = re.compile(
    r"(?P<sign>[-+]?)\s*(?:(?P<num>\d+(?:\.\d*)?)\s*(?:\*\s*)?)?pi(?:\s*/\s*(?P<den>\d+(?:\.\d*)?))?"
)
_ANGLE_TEXT_MAX = 32  # characters; '-3*pi/4' is 7

# Bounds that keep every number physical (and the checker's work finite). See docs/missions.md.
MAX_PLAN_S = 3600.0  # no battery flies a plan longer than an hour
MAX_DISTANCE_M = 100.0  # a lab: positions within ±100 m, lengths up to 100 m
MIN_BOX_SIZE_M = 0.01  # a cable cannot hold a box smaller than a centimetre
MAX_MASS_KG = 1000.0
MAX_FRICTION = 10.0  # rubber on concrete is about 1
MAX_DENSITY_KG_M = 1.0  # a chain; the quads lift a few grams per metre
MAX_ANGLE_RAD = 100.0 * math.pi  # fifty turns
MAX_FACES = 20  # per roll step
MAX_STEPS = 100  # per plan: an hour is 36 s a step


def _parse_angle(value: object) -> object:
    """'pi/12', '-3*pi/4', '2pi' → radians; anything else is left to the float validator."""
    if isinstance(value, str):
        if len(value) > _ANGLE_TEXT_MAX:
            raise ValueError(f"{len(value)} characters is too long for an angle")
        match = _PI_EXPRESSION.fullmatch(value.lower().replace("π", "pi").strip())
        if match is None:
            raise ValueError(f"'{value}' is not an angle: use radians or an expression like pi/12")
        denominator = float(match["den"] or 1.0)
        if denominator == 0.0:
            raise ValueError(f"'{value}' divides by zero")
        angle = math.pi * float(match["num"] or 1.0) / denominator
        return -angle if match["sign"] == "-" else angle
    return value


def _not_bool(value: object) -> object:
    """YAML's true/false must not pass for the numbers 1 and 0."""
    if isinstance(value, bool):
        raise ValueError(f"must be a number, not {str(value).lower()}")
    return value


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


Angle = Annotated[float, BeforeValidator(_parse_angle), Field(ge=-MAX_ANGLE_RAD, le=MAX_ANGLE_RAD)]
NonNegative = Annotated[float, Field(ge=0.0)]
Duration = Annotated[float, Field(gt=0.0, le=MAX_PLAN_S)]  # s; at least a mocap frame: semantics
Length = Annotated[float, Field(gt=0.0, le=MAX_DISTANCE_M)]  # m
Height = Annotated[float, Field(ge=0.0, le=MAX_DISTANCE_M)]  # m
BoxSize = Annotated[float, Field(ge=MIN_BOX_SIZE_M, le=MAX_DISTANCE_M)]  # m
Friction = Annotated[float, Field(ge=0.0, le=MAX_FRICTION)]
Coordinate = Annotated[float, Field(ge=-MAX_DISTANCE_M, le=MAX_DISTANCE_M)]  # m, world
Vec2 = tuple[Coordinate, Coordinate]
Vec3 = tuple[Coordinate, Coordinate, Coordinate]
Gains3 = tuple[float, float, float]
VehicleName = Literal["cf1", "cf2"]


MavlinkId = Annotated[int, BeforeValidator(_not_bool), Field(ge=1, le=255)]


class VehicleSpec(_Model):
    """One quadrotor: its name in the station, how to reach it, and its physical profile.

    ``system_id``, ``component_id`` and ``baud`` are the mavlink driver's: the vehicle's
    MAVLink ids (default: system 1 for cf1, 2 for cf2; component 1, the autopilot) and the
    rate of a serial link (bit/s; required for one, refused for a network address).
    """

    name: VehicleName
    uri: str | None = None
    profile: str = DEFAULT_PROFILE
    initial_position_m: Vec3 | None = None
    system_id: MavlinkId | None = None
    component_id: MavlinkId = 1
    baud: Annotated[int, BeforeValidator(_not_bool)] | None = None

    @field_validator("profile")
    @classmethod
    def _known_profile(cls, profile: str) -> str:
        if profile not in PROFILES:
            known = ", ".join(sorted(PROFILES))
            raise ValueError(f"unknown profile '{profile}' (known: {known})")
        return profile


class MavlinkSpec(_Model):
    """How the mavlink driver talks to the vehicles.

    Attributes:
        gcs_system_id, gcs_component_id: the station's own MAVLink ids (255 and 190, a
            ground station's, by default).
        mocap_message: how mocap poses reach the autopilot's estimator: ``odometry``
            (ODOMETRY, 245 bytes) or ``vision_position_estimate`` (48 bytes: for slow radios).
        mocap_rate_hz: poses forwarded per second per vehicle; None: every mocap frame.
            PX4's EKF2 wants 30-50 Hz at least.
        connect_timeout_s: the whole connect of both vehicles — heartbeat, telemetry
            requests, parameters (s).
    """

    gcs_system_id: MavlinkId = 255
    gcs_component_id: MavlinkId = 190
    mocap_message: Literal["odometry", "vision_position_estimate"] = "odometry"
    mocap_rate_hz: Annotated[float, Field(ge=5.0, le=1000.0)] | None = None
    connect_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 10.0


class FleetSpec(_Model):
    """The two vehicles and the driver that flies them (``mavlink``: its settings)."""

    driver: Literal["sim", "crazyflie", "mavlink"] = "sim"
    vehicles: tuple[VehicleSpec, VehicleSpec]
    mavlink: MavlinkSpec = MavlinkSpec()


class MocapSpec(_Model):
    """Where poses come from, at what rate, and how the mocap names the bodies.

    ``noise_std_m``, ``latency_s`` and ``dropout_rate`` shape the simulated lab's mocap only.
    """

    kind: Literal["sim", "optitrack", "vicon", "qualisys", "vrpn"] = "sim"
    host: str | None = None
    rate_hz: Annotated[float, Field(ge=10.0, le=1000.0)] = 120.0
    """Frames per second; every tick of the station is one. Below 10 Hz a frame is older than
    the default hold timeout (0.1 s) before the next one comes, and a slow rate such as
    0.01 Hz never ends a flight."""
    bodies: dict[Literal["cf1", "cf2", "box"], Annotated[str, Field(min_length=1)]] = Field(
        default_factory=lambda: {"cf1": "cf1", "cf2": "cf2", "box": "box"}
    )
    noise_std_m: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    latency_s: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    dropout_rate: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0

    @field_validator("bodies")
    @classmethod
    def _every_body(cls, bodies: dict[str, str]) -> dict[str, str]:
        missing = {"cf1", "cf2", "box"} - set(bodies)
        if missing:
            raise ValueError(f"must name every body; missing: {', '.join(sorted(missing))}")
        return bodies

    @model_validator(mode="after")
    def _host_for_real_mocap(self) -> MocapSpec:
        if self.kind != "sim" and not self.host:
            raise ValueError(f"mocap kind '{self.kind}' needs a host")
        return self


class CableSpec(_Model):
    """The inextensible cable joining the two quads' centres of mass."""

    length_m: Length
    linear_density_kg_m: Annotated[float, Field(ge=0.0, le=MAX_DENSITY_KG_M)] = 0.01
    friction: Friction = 0.8


class BoxSpec(_Model):
    """The box: size (width along its y, length along its x, height), mass, resting pose."""

    size_m: tuple[BoxSize, BoxSize, BoxSize]
    mass_kg: Annotated[float, Field(gt=0.0, le=MAX_MASS_KG)]
    initial_position_m: Vec2
    initial_yaw_rad: Angle = 0.0


class ZoneSpec(_Model):
    """A rectangle of the floor (world xy, m) whose friction differs from the default."""

    name: str | None = None
    min_m: Vec2
    max_m: Vec2
    friction: Friction

    @model_validator(mode="after")
    def _ordered(self) -> ZoneSpec:
        if not (self.min_m[0] < self.max_m[0] and self.min_m[1] < self.max_m[1]):
            raise ValueError("zone min_m must be below max_m on both axes")
        return self


class SurfaceSpec(_Model):
    """Floor friction: a default and rectangular zones (a later zone wins where they overlap)."""

    friction: Friction
    zones: tuple[ZoneSpec, ...] = ()

    def friction_at(self, x: float, y: float) -> float:
        """Coulomb friction coefficient under the world point (x, y)."""
        for zone in reversed(self.zones):
            if zone.min_m[0] <= x <= zone.max_m[0] and zone.min_m[1] <= y <= zone.max_m[1]:
                return zone.friction
        return self.friction


class GeofenceSpec(_Model):
    """Axis-aligned box (world, m) that every setpoint must stay inside."""

    min_m: Vec3 = (-3.0, -3.0, 0.0)
    max_m: Vec3 = (3.0, 3.0, 2.5)

    @model_validator(mode="after")
    def _ordered(self) -> GeofenceSpec:
        if not all(lo < hi for lo, hi in zip(self.min_m, self.max_m, strict=True)):
            raise ValueError("geofence min_m must be below max_m on every axis")
        return self

    def contains(self, point: tuple[float, float, float]) -> bool:
        """Whether a world point lies inside the fence (boundary included)."""
        return all(lo <= p <= hi for lo, p, hi in zip(self.min_m, point, self.max_m, strict=True))


class SafetySpec(_Model):
    """Limits the safety layer enforces on every setpoint and on lost inputs."""

    min_altitude_m: Height = 0.15
    geofence: GeofenceSpec = GeofenceSpec()
    mocap_timeout_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.1
    land_after_s: Annotated[float, Field(gt=0.0, le=60.0)] = 0.5
    max_span_ratio: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.95

    @model_validator(mode="after")
    def _land_after_timeout(self) -> SafetySpec:
        if self.land_after_s < self.mocap_timeout_s:
            raise ValueError("land_after_s must not be shorter than mocap_timeout_s")
        if self.min_altitude_m >= self.geofence.max_m[2]:
            raise ValueError("min_altitude_m must be below the geofence ceiling")
        return self


class BoxPositionGains(_Model):
    """Box-level PID of the paper's eq. 6, per world axis (N/m, N·s/m, N/(m·s))."""

    kp: Gains3 = (1.2, 1.2, 0.0)
    kv: Gains3 = (0.6, 0.6, 0.0)
    ki: Gains3 = (0.3, 0.3, 0.0)
    integral_limit_n: NonNegative = 0.3


class BoxYawGains(_Model):
    """Box-level PD on yaw of the paper's eq. 7 (1/rad-scaled, as used by the controller)."""

    kp: NonNegative = 1.0
    kv: NonNegative = 0.3


class ControllerSpec(_Model):
    """Gains of the box controller, and whether to feed the estimated cable force forward."""

    box_position: BoxPositionGains = BoxPositionGains()
    box_yaw: BoxYawGains = BoxYawGains()
    tension_feedforward: bool = True


class ContactSpec(_Model):
    """Where the cable touches the box's rear face and where the quads sit relative to it.

    ``leg_length_m`` defaults to the straight cable's own: (cable length - box width) / 2.
    """

    gamma_rad: Annotated[Angle, Field(gt=0.0, lt=math.pi / 2)] = math.pi / 12
    alpha_rad: Annotated[Angle, Field(ge=0.0, lt=math.pi / 2)] = math.pi / 4
    height_m: Height
    leg_length_m: Length | None = None


def default_drag_contact() -> ContactSpec:
    return ContactSpec(height_m=0.05)


def default_roll_contact() -> ContactSpec:
    return ContactSpec(height_m=0.12)


class LineSpec(_Model):
    """Straight box path in the floor plane (world xy, m)."""

    type: Literal["line"]
    start_m: Vec2 | None = None
    end_m: Vec2
    duration_s: Duration
    timing: Literal["linear", "min_jerk"] = "min_jerk"
    yaw_rad: Angle | None = None


class ArcSpec(_Model):
    """Circular box path: centre, radius, polar start angle and signed sweep (rad)."""

    type: Literal["arc"]
    center_m: Vec2
    radius_m: Length
    start_angle_rad: Angle
    sweep_rad: Angle
    duration_s: Duration
    timing: Literal["linear", "min_jerk"] = "linear"
    yaw_rad: Angle | None = None

    @model_validator(mode="after")
    def _sweeps(self) -> ArcSpec:
        if self.sweep_rad == 0.0:
            raise ValueError("sweep_rad must not be zero")
        return self


class WaypointsSpec(_Model):
    """Smooth box path through points at given times (clamped cubic spline)."""

    type: Literal["waypoints"]
    points_m: Annotated[tuple[Vec2, ...], Field(min_length=2)]
    times_s: tuple[Annotated[float, Field(ge=0.0, le=MAX_PLAN_S)], ...]
    yaw_rad: tuple[Angle, ...] | None = None

    @model_validator(mode="after")
    def _consistent(self) -> WaypointsSpec:
        if len(self.times_s) != len(self.points_m):
            raise ValueError("times_s needs one time per point")
        if self.times_s[0] != 0.0 or any(b <= a for a, b in itertools.pairwise(self.times_s)):
            raise ValueError("times_s must start at 0 and increase strictly")
        if self.yaw_rad is not None and len(self.yaw_rad) != len(self.points_m):
            raise ValueError("yaw_rad needs one angle per point")
        return self


BoxPathSpec = Annotated[LineSpec | ArcSpec | WaypointsSpec, Field(discriminator="type")]


class TakeoffStep(_Model):
    """Both quads climb straight up from where they stand to ``height_m``."""

    action: Literal["takeoff"]
    height_m: Length
    duration_s: Duration = 3.0


class MoveStep(_Model):
    """Free-catenary flight to a lowest point, cable yaw and span (min-jerk in each)."""

    action: Literal["move"]
    lowest_point_m: Vec3
    yaw_rad: Angle
    span_m: Length
    duration_s: Duration


class DragStep(_Model):
    """Pull the box along a path with the cable low on its rear face."""

    action: Literal["drag"]
    path: BoxPathSpec
    contact: ContactSpec = Field(default_factory=default_drag_contact)
    max_retries: Annotated[int, Field(ge=0, le=10)] = 2


class RollStep(_Model):
    """Tip the box over its front edge, ``faces`` times or by ``angle_rad`` in all."""

    action: Literal["roll"]
    faces: Annotated[int, Field(ge=1, le=MAX_FACES)] | None = None
    angle_rad: (
        Annotated[float, BeforeValidator(_parse_angle), Field(gt=0.0, le=MAX_FACES * math.pi / 2)]
        | None
    ) = None
    heading_rad: Angle | None = None
    duration_per_face_s: Duration = 4.0
    contact: ContactSpec = Field(default_factory=default_roll_contact)
    max_retries: Annotated[int, Field(ge=0, le=10)] = 2

    @model_validator(mode="after")
    def _one_amount(self) -> RollStep:
        if (self.faces is None) == (self.angle_rad is None):
            raise ValueError("give exactly one of faces or angle_rad")
        return self

    @property
    def total_angle_rad(self) -> float:
        """Total tip angle over the step (rad)."""
        return self.angle_rad if self.angle_rad is not None else self.faces * math.pi / 2


class AutoStep(_Model):
    """Move the box along a straight line, by dragging or rolling — whichever physics allows."""

    action: Literal["auto"]
    target_m: Vec2
    duration_s: Duration
    drag_contact: ContactSpec = Field(default_factory=default_drag_contact)
    roll_contact: ContactSpec = Field(default_factory=default_roll_contact)
    max_retries: Annotated[int, Field(ge=0, le=10)] = 2


class HoldStep(_Model):
    """Hover in place."""

    action: Literal["hold"]
    duration_s: Duration


class LandStep(_Model):
    """Descend straight down and stop the motors."""

    action: Literal["land"]
    duration_s: Duration = 3.0


Step = Annotated[
    TakeoffStep | MoveStep | DragStep | RollStep | AutoStep | HoldStep | LandStep,
    Field(discriminator="action"),
]


class Mission(_Model):
    """A whole mission file."""

    version: Annotated[Literal[1], BeforeValidator(_not_bool)]
    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    fleet: FleetSpec
    mocap: MocapSpec = MocapSpec()
    cable: CableSpec
    box: BoxSpec
    surface: SurfaceSpec
    safety: SafetySpec = SafetySpec()
    controller: ControllerSpec = ControllerSpec()
    plan: Annotated[tuple[Step, ...], Field(min_length=1, max_length=MAX_STEPS)]

    def vehicle(self, name: str) -> VehicleSpec:
        """The vehicle called ``name`` (cf1 or cf2)."""
        return next(v for v in self.fleet.vehicles if v.name == name)


def known_keys() -> list[str]:
    """Every key any mission model accepts, for "did you mean" hints."""
    return sorted({key for model in _Model.__subclasses__() for key in model.model_fields})
