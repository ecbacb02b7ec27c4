"""Can this pair of quads drag or roll this box here? The quasi-static budget of a pull.

Combines the box's tip-versus-slide forces (paper §IV, quasi-static) with what the two
vehicles can pull along their cable legs after carrying their own weight and half the
cable's. Used by the mission checker to warn before flight and by ``auto`` plan steps to pick
an action; pure functions only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from groundstation.box import (
    BoxGeometry,
    ContactGeometry,
    force_to_slide_n,
    force_to_tip_n,
    leg_directions,
    max_leg_tension_n,
    net_pull_elevation_rad,
    net_pull_n,
)
from groundstation.constants import GRAVITY_M_S2
from groundstation.vehicles import VehicleProfile

Action = Literal["drag", "roll"]


@dataclass(frozen=True, slots=True)
class PullBudget:
    """Forces of one contact choice (N) and the height the quads fly at (m).

    Attributes:
        available_n: largest net cable force on the box both quads can sustain.
        elevation_rad: elevation of that net force above the floor plane.
        to_slide_n: net force at that elevation that starts the box sliding.
        to_tip_n: net force at that elevation that starts tipping it over its front edge.
        quad_height_m: the quads' height when the legs are straight at the contact angles.
    """

    available_n: float
    elevation_rad: float
    to_slide_n: float
    to_tip_n: float
    quad_height_m: float

    @property
    def tips_first(self) -> bool:
        """The box tips before it slides."""
        return self.to_tip_n < self.to_slide_n

    def can(self, action: Action) -> bool:
        """Whether the pull suffices for ``action`` and the box responds that way."""
        if action == "roll":
            return self.tips_first and self.available_n >= self.to_tip_n
        return not self.tips_first and self.available_n >= self.to_slide_n


def leg_length_m(box: BoxGeometry, cable_length_m: float) -> float:
    """Length of each straight leg when the cable runs across the box's rear face."""
    return (cable_length_m - box.width_m) / 2.0


def pull_budget(
    box: BoxGeometry,
    friction: float,
    contact: ContactGeometry,
    vehicles: tuple[VehicleProfile, VehicleProfile],
    cable_length_m: float,
    cable_linear_density_kg_m: float,
) -> PullBudget:
    """The pull budget for one contact on a floor of the given friction."""
    cable_share_n = cable_linear_density_kg_m * GRAVITY_M_S2 * cable_length_m / 2.0
    tensions = [
        max_leg_tension_n(
            profile.mass_kg, max(profile.max_thrust_n - cable_share_n, 0.0), direction
        )
        for profile, direction in zip(vehicles, leg_directions(contact), strict=True)
    ]
    # Both legs carry one tension: the cable slides over the rear face.
    available = net_pull_n(min(tensions), contact.gamma_rad, contact.alpha_rad)
    elevation = net_pull_elevation_rad(contact.gamma_rad, contact.alpha_rad)
    return PullBudget(
        available_n=available,
        elevation_rad=elevation,
        to_slide_n=force_to_slide_n(box, friction, elevation),
        to_tip_n=force_to_tip_n(box, contact.height_m, elevation),
        quad_height_m=contact.height_m + contact.leg_length_m * math.sin(contact.gamma_rad),
    )


def choose_action(drag: PullBudget, roll: PullBudget) -> tuple[Action, str]:
    """Pick drag or roll for an ``auto`` step, with the reason in words.

    Rolling is preferred where the box tips before it slides and the pair can tip it (high
    friction); dragging where it slides first and the pair can drag it; otherwise the action
    needing the smaller share of the available pull.
    """
    if roll.can("roll"):
        return "roll", (
            f"tips at {roll.to_tip_n:.2f} N before sliding at {roll.to_slide_n:.2f} N; "
            f"pair can pull {roll.available_n:.2f} N"
        )
    if drag.can("drag"):
        return "drag", (
            f"slides at {drag.to_slide_n:.2f} N before tipping at {drag.to_tip_n:.2f} N; "
            f"pair can pull {drag.available_n:.2f} N"
        )
    drag_share = drag.to_slide_n / max(drag.available_n, 1e-9)
    roll_share = roll.to_tip_n / max(roll.available_n, 1e-9)
    action: Action = "drag" if drag_share <= roll_share else "roll"
    return action, (
        f"neither is sure: dragging needs {drag_share:.0%} and rolling {roll_share:.0%} "
        "of the available pull"
    )
