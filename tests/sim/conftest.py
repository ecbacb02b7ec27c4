"""Missions and labs for the simulator tests, built from small YAML templates."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from groundstation.box import BoxGeometry, ContactGeometry, contact_points, quad_offsets
from groundstation.mission import Mission, parse_mission
from sim.lab import SimLab

TEMPLATE = """
version: 1
name: sim_test
fleet:
  driver: sim
  vehicles:
    - {{name: cf1, profile: {profile}}}
    - {{name: cf2, profile: {profile}}}
mocap: {{kind: sim, rate_hz: 120, noise_std_m: {noise}, latency_s: {latency},
        dropout_rate: {dropout}}}
cable: {{length_m: 1.0, linear_density_kg_m: {density}, friction: 0.8}}
box: {{size_m: [0.155, 0.155, 0.155], mass_kg: 0.08, initial_position_m: [0.0, 0.0]}}
surface: {{friction: {friction}}}
safety: {{geofence: {{min_m: [-3, -3, 0], max_m: [3, 3, 2.5]}}}}
plan:
  - {{action: takeoff, height_m: 0.5}}
  - {{action: land}}
"""


def make_mission(
    *,
    profile: str = "crazybolt",
    friction: float = 0.5,
    density: float = 0.01,
    noise: float = 0.0,
    latency: float = 0.0,
    dropout: float = 0.0,
) -> Mission:
    """A two-step mission whose lab has the given physics."""
    text = TEMPLATE.format(
        profile=profile,
        friction=friction,
        density=density,
        noise=noise,
        latency=latency,
        dropout=dropout,
    )
    return parse_mission(text, "sim_test.yaml").mission


@pytest.fixture
def build_lab() -> Iterator[Callable[..., SimLab]]:
    """Factory of labs that are closed after the test."""
    labs: list[SimLab] = []

    def factory(mission: Mission, **kwargs: object) -> SimLab:
        lab = SimLab(mission, **kwargs)
        labs.append(lab)
        return lab

    yield factory
    for lab in labs:
        lab.close()


BOX = BoxGeometry(0.155, 0.155, 0.155, 0.08)


def wrapped_start(
    contact_height_m: float, gamma_rad: float = math.pi / 12, alpha_rad: float = math.pi / 4
) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray, ContactGeometry]:
    """Quads placed per the paper's eq. 8 around the box at the origin, the cable wrapped
    around its rear face and straight to them: (start positions, cable polyline, contact)."""
    leg = (1.0 - BOX.width_m) / 2.0
    contact = ContactGeometry(gamma_rad, alpha_rad, contact_height_m, leg)
    centre = np.array([0.0, 0.0, BOX.height_m / 2.0])
    r1, r2 = quad_offsets(BOX, contact)
    p1, p2 = contact_points(BOX, contact_height_m)
    # Equal chords cut the corners of the polyline; keep them clear of the box's edges.
    out = 0.02
    polyline = np.array(
        [centre + r1, centre + p1 + [-out, -out, 0], centre + p2 + [-out, out, 0], centre + r2]
    )
    return (centre + r1, centre + r2), polyline, contact


def zoned_mission(default_friction: float, zone_friction: float) -> Mission:
    """The test mission with a zone of other friction over 1 m < x < 3.5 m."""
    text = TEMPLATE.format(
        profile="crazybolt",
        friction=default_friction,
        density=0.01,
        noise=0.0,
        latency=0.0,
        dropout=0.0,
    )
    text = text.replace(
        f"surface: {{friction: {default_friction}}}",
        f"surface: {{friction: {default_friction}, zones: [{{min_m: [1.0, -1.0], "
        f"max_m: [3.5, 1.0], friction: {zone_friction}}}]}}",
    )
    return parse_mission(text, "sim_test.yaml").mission
