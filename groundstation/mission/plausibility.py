"""Warnings for numbers that are valid but look like unit slips (issue 12, item 5).

A yaw of 90 is a valid 90 rad, a plan of 40 minutes is within the hour, μ = 5 is within
bounds; each is more likely degrees, a wrong duration, or a typo than what was meant, so
``catenary check`` says so without refusing the file. Also: which cable field to blame when
the cable is too heavy for the quads.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

from pydantic import BaseModel

from groundstation.mission.plan import PlannedStep
from groundstation.mission.schema import CableSpec, Mission, RollStep
from groundstation.mission.source import Finding, LoadedMission, Path_

BATTERY_S = 600.0  # about what a small quadrotor's battery flies
MAX_PLAUSIBLE_FRICTION = 2.0  # no floor or cable grips harder
_DEFAULT_DENSITY_KG_M = CableSpec.model_fields["linear_density_kg_m"].default


def plausibility_warnings(
    loaded: LoadedMission, plan: tuple[PlannedStep, ...]
) -> Iterator[Finding]:
    """Angles past a turn, plans past a battery, friction past 2."""
    mission = loaded.mission
    for path, angle in _angles(mission, ()):
        if abs(angle) > 2.0 * math.pi:
            degrees = f"{angle:g} rad is {math.degrees(angle):.0f}°, more than a turn"
            yield loaded.warning(path, f"{degrees}: did you mean degrees?")
    total = 0.0
    for step in plan:
        total += step.duration_s
        if total > BATTERY_S:
            message = (
                f"the plan lasts {total / 60:.1f} min by the end of this step: longer than a "
                f"battery flies (about {BATTERY_S / 60:g} min)"
            )
            yield loaded.warning(("plan", step.index), message)
            break
    frictions: list[tuple[Path_, float]] = [
        (("cable", "friction"), mission.cable.friction),
        (("surface", "friction"), mission.surface.friction),
    ]
    frictions += [
        (("surface", "zones", i, "friction"), zone.friction)
        for i, zone in enumerate(mission.surface.zones)
    ]
    for path, mu in frictions:
        if mu > MAX_PLAUSIBLE_FRICTION:
            message = f"μ = {mu:g} grips harder than rubber on concrete (about 1): is it a typo?"
            yield loaded.warning(path, message)


def heavy_cable_field(mission: Mission, too_heavy: Callable[[float], bool]) -> Path_:
    """The cable field to blame when the cable is too heavy for the quads.

    ``too_heavy(density_kg_m)`` says whether a cable of the mission's length and that density
    is too heavy. The length is to blame when even the default density (10 g/m) would be —
    a length in centimetres, say; the density otherwise.
    """
    density = min(mission.cable.linear_density_kg_m, _DEFAULT_DENSITY_KG_M)
    return ("cable", "length_m") if too_heavy(density) else ("cable", "linear_density_kg_m")


def _angles(model: BaseModel, path: Path_) -> Iterator[tuple[Path_, float]]:
    """Every angle (a ``*_rad`` field) of a model and its parts, but a roll's total angle.

    A roll's ``angle_rad`` past a turn is more faces, not a slip.
    """
    for name in type(model).model_fields:
        value = getattr(model, name)
        where = (*path, name)
        if name.endswith("_rad") and not (isinstance(model, RollStep) and name == "angle_rad"):
            values = value if isinstance(value, tuple) else (value,)
            for i, angle in enumerate(values):
                if isinstance(angle, float):
                    yield ((*where, i) if isinstance(value, tuple) else where), angle
        elif isinstance(value, BaseModel):
            yield from _angles(value, where)
        elif isinstance(value, tuple):
            for i, item in enumerate(value):
                if isinstance(item, BaseModel):
                    yield from _angles(item, (*where, i))
