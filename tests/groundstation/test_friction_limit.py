"""Whole box missions either side of the quasi-static friction limit μ* (docs/models.md).

The box drags for μ < μ* = l cos γ / (2 z cos γ + l sin γ) and rolls for μ > μ*. Flown
through the station in the simulated lab at the floor frictions nearest μ* for two contact
heights (μ* 0.77 at 0.08 m, 0.55 at 0.12 m for the paper's box at γ = π/12), as the friction
sweep in docs/sweeps.md flies them: the lab must agree with the model on each side. This is
what a coarser cable got wrong — with 12 segments the drag at μ 0.9 slid the box where it
must tip.
"""

from __future__ import annotations

import asyncio

import pytest
import yaml

from drivers.sim import SimBackend
from groundstation.box import friction_threshold
from groundstation.mission.loader import parse_mission
from groundstation.mission.plan import box_geometry
from groundstation.station import Station
from groundstation.sweep.keys import with_overrides
from tests.groundstation.station_flights import MISSIONS

CELLS = [
    # (mission, contact height m, friction): the two frictions of the sweep around μ*
    ("drag_semicircle", 0.08, 0.6),
    ("drag_semicircle", 0.08, 0.9),
    ("drag_semicircle", 0.12, 0.3),
    ("drag_semicircle", 0.12, 0.6),
    ("roll", 0.08, 0.6),
    ("roll", 0.08, 0.9),
    ("roll", 0.12, 0.3),
    ("roll", 0.12, 0.6),
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "height_m", "friction"), CELLS)
def test_the_lab_drags_below_the_friction_limit_and_rolls_above_it(
    name: str, height_m: float, friction: float
) -> None:
    data = yaml.safe_load((MISSIONS / f"{name}.yaml").read_text())
    overridden = with_overrides(
        data, {("surface", "friction"): friction, ("plan", 1, "contact", "height_m"): height_m}
    )
    mission = parse_mission(yaml.safe_dump(overridden, sort_keys=False)).mission
    contact = mission.plan[1].contact
    limit = friction_threshold(box_geometry(mission), contact.height_m, contact.gamma_rad)
    assert abs(friction - limit) > 0.04  # each cell is clearly on one side of the model
    backend = SimBackend(mission, seed=0, speed=None)
    try:
        result = asyncio.run(Station(mission, backend.fleet, backend.mocap).run())
    finally:
        backend.close()
    box_step_works = friction < limit if name == "drag_semicircle" else friction > limit
    assert result.metrics.success is box_step_works, result.reason
    if not box_step_works:  # it failed for the model's reason, not another
        words = "the box slides" if name == "roll" else "the box stopped following"
        assert words in result.reason or "cable not engaged" in result.reason, result.reason
