"""Free-catenary flight: a min-jerk move of lowest point, yaw and span, and its setpoints."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.formation import FormationReference, clamp_span, formation_target_floats
from groundstation.trajectories import time_scaling
from groundstation.types import Setpoint, vector


@dataclass(frozen=True, slots=True)
class FormationPose:
    """Lowest point (m), cable yaw (rad) and span (m) of the free catenary."""

    lowest_point: np.ndarray
    yaw_rad: float
    span_m: float


def formation_of(cf1: np.ndarray, cf2: np.ndarray, sag_m: float) -> FormationPose:
    """The formation two quad positions describe, given the cable's sag for their span."""
    delta = cf2 - cf1
    span = float(math.hypot(delta[0], delta[1]))
    middle = (cf1 + cf2) / 2.0
    return FormationPose(
        vector((middle[0], middle[1], middle[2] - sag_m)), math.atan2(delta[1], delta[0]), span
    )


@dataclass(frozen=True, slots=True)
class FormationMove:
    """A rest-to-rest min-jerk move between two formation poses (yaw the short way)."""

    start: FormationPose
    goal: FormationPose
    duration_s: float

    def reference(self, t_s: float) -> FormationReference:
        """The formation reference ``t_s`` seconds into the move (held at the end)."""
        tau = min(max(t_s / self.duration_s, 0.0), 1.0)
        s, ds, dds = time_scaling(tau, "min_jerk")
        ds, dds = ds / self.duration_s, dds / self.duration_s**2
        dc = self.goal.lowest_point - self.start.lowest_point
        dyaw = math.remainder(self.goal.yaw_rad - self.start.yaw_rad, 2 * math.pi)
        dspan = self.goal.span_m - self.start.span_m
        return FormationReference(
            lowest_point=self.start.lowest_point + s * dc,
            yaw_rad=self.start.yaw_rad + s * dyaw,
            span_m=self.start.span_m + s * dspan,
            lowest_point_velocity=ds * dc,
            lowest_point_acceleration=dds * dc,
            yaw_rate_rad_s=ds * dyaw,
            yaw_acceleration_rad_s2=dds * dyaw,
            span_rate_m_s=ds * dspan,
            span_acceleration_m_s2=dds * dspan,
        )


def formation_setpoints(
    reference: FormationReference,
    length_m: float,
    linear_density_kg_m: float,
    masses_kg: tuple[float, float],
    max_span_ratio: float,
    yaw_rad: float = 0.0,
) -> dict[str, Setpoint]:
    """Setpoints for cf1 and cf2 with the analytic cable force fed forward (a −= F / m)."""
    span = clamp_span(reference.span_m, length_m, max_span_ratio)
    if span != reference.span_m:
        reference = FormationReference(
            reference.lowest_point, reference.yaw_rad, span, reference.lowest_point_velocity,
            reference.lowest_point_acceleration, reference.yaw_rate_rad_s,
            reference.yaw_acceleration_rad_s2,
        )  # fmt: skip
    quads = formation_target_floats(reference, length_m, linear_density_kg_m)
    return {
        name: Setpoint(
            vector(position),
            vector(velocity),
            vector(tuple(a - f / mass for a, f in zip(acceleration, force, strict=True))),
            yaw_rad,
        )
        for name, (position, velocity, acceleration, force), mass in zip(
            ("cf1", "cf2"), quads, masses_kg, strict=True
        )
    }
