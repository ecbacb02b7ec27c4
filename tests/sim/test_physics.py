"""Physics of the simulated lab against independent figures: the analytic catenary, hover
thrust, and the quasi-static tip-versus-slide limits of the box."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet
import pytest

from groundstation.box import (
    force_to_slide_n,
    force_to_tip_n,
    leg_directions,
    net_pull_elevation_rad,
)
from groundstation.catenary import solve_catenary
from groundstation.constants import GRAVITY_M_S2
from groundstation.mission import load_mission
from sim.lab import SimLab
from sim.onboard import FullState
from sim.world import WorldSettings
from tests.sim.conftest import BOX, make_mission, wrapped_start, zoned_mission

pytestmark = pytest.mark.slow

HEIGHT = 0.8
MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def hold(lab, targets, duration_s: float, feedforward=((0, 0, 0), (0, 0, 0))) -> None:
    """Stream position setpoints (with acceleration feed-forward) to both quads for a while."""
    end = lab.time_s + duration_s
    while lab.time_s < end:
        for name, target, acc in zip(("cf1", "cf2"), targets, feedforward, strict=True):
            lab.vehicle(name).send_full_state(FullState(tuple(target), (0, 0, 0), tuple(acc), 0, 0))
        lab.step_to_next_frame()


def airborne_lab(build_lab, span: float, **mission):
    """Both quads armed at ``HEIGHT``, ``span`` apart, the cable hanging; the lab measures
    the cable's pull on each."""
    starts = (np.array([-span / 2, 0, HEIGHT]), np.array([span / 2, 0, HEIGHT]))
    lab = build_lab(
        make_mission(**mission),
        start_positions=starts,
        box_pose=(2.0, 2.0, 0.0),
        settings=WorldSettings(cable_force_sensors=True),
    )
    for name in ("cf1", "cf2"):
        lab.vehicle(name).arm()
    return lab, starts


@pytest.mark.parametrize("span", [0.5, 0.7, 0.85, 0.95])
def test_hanging_cable_matches_the_analytic_catenary(build_lab, span: float) -> None:
    lab, starts = airborne_lab(build_lab, span, density=0.02)
    hold(lab, starts, 4.0)
    truth = lab.truth()
    p1, p2 = truth.vehicles["cf1"].position, truth.vehicles["cf2"].position
    analytic = solve_catenary(p1, p2, 1.0, 0.02)
    lowest = truth.cable_points[np.argmin(truth.cable_points[:, 2])]
    assert np.linalg.norm(lowest - analytic.lowest_point) < 0.01
    for name, expected in (("cf1", analytic.force_on_1), ("cf2", analytic.force_on_2)):
        measured = truth.vehicles[name].cable_force_n
        assert np.linalg.norm(measured - expected) < 0.05 * np.linalg.norm(expected)


def test_hover_with_cable_holds_setpoints_and_thrust_matches_load(build_lab) -> None:
    lab, starts = airborne_lab(build_lab, 0.6, density=0.05)
    mass = lab.profiles[0].mass_kg
    # The station feeds the analytic cable force forward (reference §3.2): a = -F / m.
    analytic = solve_catenary(starts[0], starts[1], 1.0, 0.05)
    feedforward = (-analytic.force_on_1 / mass, -analytic.force_on_2 / mass)
    hold(lab, starts, 6.0, feedforward)
    truth = lab.truth()
    for name, target in zip(("cf1", "cf2"), starts, strict=True):
        vehicle = truth.vehicles[name]
        assert np.linalg.norm(vehicle.position - target) < 0.01
        # Thrust balances weight and the cable's pull on the quad.
        needed = np.array([0, 0, mass * GRAVITY_M_S2]) - vehicle.cable_force_n
        assert vehicle.thrust_n == pytest.approx(np.linalg.norm(needed), rel=0.05)
        assert vehicle.cable_force_n[2] == pytest.approx(-0.05 * GRAVITY_M_S2 / 2, rel=0.05)


def pull_forward(lab, starts, speed_m_s: float, duration_s: float, leg_pull_n: float = 0.0):
    """Fly both quads forward (+x) at constant speed, each asking its controller for an extra
    pull along its cable leg that ramps up to ``leg_pull_n`` over 60 % of the time (acceleration
    feed-forward, as the station's tension feed-forward does, slowly enough to stay
    quasi-static); return the box's tilt at every frame."""
    t0 = lab.time_s
    tilts = []
    legs = leg_directions(wrapped_start(0.1)[2])
    while lab.time_s < t0 + duration_s:
        t = lab.time_s - t0
        for name, start, leg, profile in zip(
            ("cf1", "cf2"), starts, legs, lab.profiles, strict=True
        ):
            target = start + np.array([speed_m_s * t, 0, 0])
            share = min(1.0, t / (0.6 * duration_s))
            pull = tuple(leg * leg_pull_n * share / profile.mass_kg)
            lab.vehicle(name).send_full_state(FullState(tuple(target), (speed_m_s, 0, 0), pull))
        lab.step_to_next_frame()
        tilts.append(lab.truth().box.tilt_rad)
    return tilts


def box_scenario(build_lab, friction: float, contact_height: float, profile: str = "crazybolt"):
    starts, polyline, _ = wrapped_start(contact_height)
    lab = build_lab(
        make_mission(friction=friction, profile=profile),
        start_positions=starts,
        cable_points=polyline,
        box_pose=(0.0, 0.0, 0.0),
    )
    for name in ("cf1", "cf2"):
        lab.vehicle(name).arm()
    return lab, starts


def test_measuring_the_pull_or_pairing_the_robot_s_own_links_changes_no_motion(build_lab) -> None:
    """The joint sensors only observe, and the robot's own collision group only keeps pairs
    of its links (which never collide) out of the broadphase: with either changed, a take-off
    off the floor and a pull on the box move every body exactly as before."""

    def take_off(lab: SimLab) -> np.ndarray:
        for name in ("cf1", "cf2"):
            lab.vehicle(name).arm()
            lab.vehicle(name).takeoff(0.5, 1.5)
        lab.run_for(2.0)
        return lab.truth().cable_points

    def pull(lab: SimLab) -> np.ndarray:
        starts, _, _ = wrapped_start(0.1)
        for name in ("cf1", "cf2"):
            lab.vehicle(name).arm()
        tilts = pull_forward(lab, starts, 0.1, 1.5, leg_pull_n=0.3)
        truth = lab.truth()
        return np.concatenate([truth.cable_points.ravel(), truth.box.position, tilts])

    def motion(settings: WorldSettings | None = None, default_group: bool = False) -> np.ndarray:
        starts, polyline, _ = wrapped_start(0.1)
        labs = (
            build_lab(make_mission(), settings=settings),
            build_lab(
                make_mission(friction=0.8),
                start_positions=starts,
                cable_points=polyline,
                box_pose=(0.0, 0.0, 0.0),
                settings=settings,
            ),
        )
        if default_group:  # Bullet's own group and mask for a dynamic body
            for lab in labs:
                for link in range(-1, lab.world.segments + 1):
                    pybullet.setCollisionFilterGroupMask(
                        lab.world.robot, link, 1, -1, physicsClientId=lab.world.client
                    )
        lifted = take_off(labs[0])
        assert lifted[:, 2].min() > 0.05  # the cable left the floor
        return np.concatenate([lifted.ravel(), pull(labs[1])])

    shipped = motion()
    assert np.array_equal(motion(WorldSettings(cable_force_sensors=True)), shipped)
    assert np.array_equal(motion(default_group=True), shipped)


def test_pulled_low_the_box_slides_on_low_friction(build_lab) -> None:
    lab, starts = box_scenario(build_lab, friction=0.2, contact_height=0.05)
    tilts = pull_forward(lab, starts, 0.15, 3.0)
    box = lab.truth().box
    assert box.position[0] > 0.25
    assert max(tilts) < math.radians(10)
    assert abs(box.position[1]) < 0.05


def test_pulled_high_the_box_tips_onto_its_next_face_on_high_friction(build_lab) -> None:
    lab, starts = box_scenario(build_lab, friction=1.0, contact_height=0.12)
    tilts = pull_forward(lab, starts, 0.1, 4.0)
    box = lab.truth().box
    assert max(tilts) > math.radians(40)  # it went over its edge
    assert box.tilt_rad < math.radians(10)  # and came to rest on a face
    # One quarter turn about the front edge moves the centre by (l + h) / 2.
    assert box.position[0] == pytest.approx(BOX.length_m, abs=0.04)
    assert box.position[2] == pytest.approx(BOX.height_m / 2, abs=0.01)


def test_pulled_high_on_moderate_friction_it_slides_as_the_quasi_static_test_says(build_lab):
    mu = 0.3
    elevation = net_pull_elevation_rad(math.pi / 12, math.pi / 4)
    assert force_to_slide_n(BOX, mu, elevation) < force_to_tip_n(BOX, 0.12, elevation)
    lab, starts = box_scenario(build_lab, friction=mu, contact_height=0.12)
    tilts = pull_forward(lab, starts, 0.15, 3.0)
    box = lab.truth().box
    assert box.position[0] > 0.2
    assert max(tilts) < math.radians(30)


def test_a_crazyflie_pair_cannot_tip_the_box_but_brushless_quads_can(build_lab) -> None:
    # Tipping needs about 0.25 N along each leg (quasi-static); both pairs are asked for 0.35 N.
    # A 29 g Crazyflie 2.1 can give at most ~0.22 N there; a Crazyflie 2.1 Brushless ~0.6 N.
    results = {}
    for profile in ("crazyflie21", "crazyflie21_brushless"):
        lab, starts = box_scenario(build_lab, 1.0, 0.12, profile=profile)
        tilts = pull_forward(lab, starts, 0.02, 7.0, leg_pull_n=0.4)
        results[profile] = max(tilts)
    assert results["crazyflie21"] < math.radians(20)
    assert results["crazyflie21_brushless"] > math.radians(40)


@pytest.mark.parametrize(
    ("box_x", "mu"), [(0.0, 0.2), (1.5, 0.6)], ids=["default floor", "friction zone"]
)
@pytest.mark.parametrize("push", [0.7, 1.3])
def test_box_friction_limit_on_the_floor_and_in_zones(build_lab, box_x, mu, push) -> None:
    """A horizontal push at the centre of mass: below μ m g the box stays, above it slides
    with a = (F − μ m g) / m (Coulomb friction, the tiles' μ times the box's 1.0)."""
    lab = build_lab(zoned_mission(0.2, 0.6), box_pose=(box_x, 0.0, 0.0))
    weight = BOX.mass_kg * GRAVITY_M_S2
    force = push * mu * weight
    client, box = lab.world.client, lab.world.box
    lab.run_for(0.2)
    start = lab.truth().box.position
    duration = 1.0
    end = lab.time_s + duration
    while lab.time_s < end - 1e-9:
        position = lab.truth().box.position
        pybullet.applyExternalForce(
            box, -1, (force, 0, 0), tuple(position), pybullet.WORLD_FRAME, physicsClientId=client
        )
        lab._physics_step()
    moved = lab.truth().box.position[0] - start[0]
    if push < 1.0:
        assert abs(moved) < 0.002
    else:
        expected = 0.5 * (force - mu * weight) / BOX.mass_kg * duration**2
        assert moved == pytest.approx(expected, rel=0.1)


@pytest.mark.parametrize("height", [0.65, 0.8])
def test_a_quad_dropped_by_its_emergency_stop_lands_and_the_lab_stays_sane(height) -> None:
    # These two drops (hover lab, seed 1, cf1 alone) whipped the cable into a numerical
    # blow-up before the cable's joints were damped: cf2 sank through the floor and the chain
    # flew tens of metres.
    mission = load_mission(MISSIONS / "hover.yaml").mission
    lab = SimLab(mission, seed=1)
    try:
        starts = {name: lab.truth().vehicles[name].position.copy() for name in ("cf1", "cf2")}
        cf1 = lab.vehicle("cf1")
        cf1.arm()
        cf1.takeoff(height, 1.5)
        for _ in range(300):
            lab.step_to_next_frame()
        assert lab.truth().vehicles["cf1"].position[2] > height - 0.1
        cf1.emergency_stop()
        lowest = math.inf
        for _ in range(360):
            lab.step_to_next_frame()
            truth = lab.truth()
            lowest = min(lowest, float(truth.cable_points[:, 2].min()))
            lowest = min(lowest, *(float(v.position[2]) for v in truth.vehicles.values()))
        assert lowest > -0.01  # nothing sank through the floor
        for name, vehicle in truth.vehicles.items():
            assert vehicle.position[2] == pytest.approx(0.015, abs=0.01), name  # on the floor
            assert np.linalg.norm((vehicle.position - starts[name])[:2]) < 0.5, name
            assert np.linalg.norm(vehicle.velocity) < 0.05, name
    finally:
        lab.close()


@pytest.mark.parametrize("hover_s", [0.0, 0.2, 0.4])
def test_a_landing_quad_comes_straight_down_as_the_cable_folds_under_it(
    build_lab, hover_s: float
) -> None:
    """The last of the cable to leave the floor at take-off is the first back on it when
    landing: it must fold under a quad that is still 10 cm up. Landed by the high-level
    commander over 1.5 s, each quad touched down after 1.29–1.33 s, within 12 mm of where the
    landing began, whatever the cable's swing; a cable of 12.5 cm segments near the quads
    could not fold there and propped them — 18–41 mm sideways, down after 1.43–1.57 s
    (docs/simulation.md, "Speed")."""
    lab = build_lab(make_mission())
    for name in ("cf1", "cf2"):
        lab.vehicle(name).arm()
        assert lab.vehicle(name).takeoff(0.5, 1.5)
    lab.run_for(1.9 + hover_s)
    start = {name: vehicle.position for name, vehicle in lab.truth().vehicles.items()}
    landing_from = lab.time_s
    for name in start:
        assert lab.vehicle(name).land(0.0, 1.5)
    drift = dict.fromkeys(start, 0.0)
    down_after: dict[str, float] = {}
    while lab.time_s < landing_from + 2.0:
        lab.step_to_next_frame()
        truth = lab.truth()
        for name, begun in start.items():
            position = truth.vehicles[name].position
            drift[name] = max(drift[name], float(np.hypot(*(position - begun)[:2])))
            if position[2] < 0.02:
                down_after.setdefault(name, lab.time_s - landing_from)
    for name in start:
        assert drift[name] < 0.02, (name, drift[name])
        assert down_after[name] < 1.4, (name, down_after)
