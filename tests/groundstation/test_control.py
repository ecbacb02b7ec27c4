"""Control laws: the quads' places around the box, the box controller, free-flight moves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.box import BoxGeometry, BoxReference, ContactGeometry, contact_points
from groundstation.control.box_control import BoxController, Placer, placement_setpoints
from groundstation.control.free_flight import FormationMove, FormationPose, formation_setpoints
from groundstation.formation import FormationReference, formation_targets
from groundstation.mission.schema import ControllerSpec
from groundstation.types import BoxState, vector

BOX = BoxGeometry(0.155, 0.155, 0.155, 0.08)
CONTACT = ContactGeometry(math.pi / 12, math.pi / 4, 0.12, 0.4225)


def reference(t: float, w: tuple[float, float, float]) -> BoxReference:
    """A smooth box reference built from sines, with exact derivatives."""
    a, b, c = w
    return BoxReference(
        position=np.array([math.sin(a * t), math.cos(b * t), 0.0775]),
        velocity=np.array([a * math.cos(a * t), -b * math.sin(b * t), 0.0]),
        acceleration=np.array([-a * a * math.sin(a * t), -b * b * math.cos(b * t), 0.0]),
        yaw_rad=math.sin(c * t),
        yaw_rate_rad_s=c * math.cos(c * t),
        yaw_acceleration_rad_s2=-c * c * math.sin(c * t),
        tip_rad=0.3 + 0.2 * math.sin(t),
        tip_rate_rad_s=0.2 * math.cos(t),
        tip_acceleration_rad_s2=-0.2 * math.sin(t),
    )


@settings(max_examples=40, deadline=None)
@given(st.tuples(*(st.floats(0.2, 2.0) for _ in range(3))), st.floats(0.1, 5.0))
def test_places_derivatives_match_finite_differences(w, t: float) -> None:
    placer = Placer(BOX, CONTACT)
    h = 1e-5
    now, before, after = (placer.places(reference(t + d, w)) for d in (0.0, -h, h))
    for i in (0, 1):
        velocity = (after[i].position - before[i].position) / (2 * h)
        acceleration = (after[i].velocity - before[i].velocity) / (2 * h)
        assert now[i].velocity == pytest.approx(velocity, abs=1e-6)
        assert now[i].acceleration == pytest.approx(acceleration, abs=1e-5)


def test_legs_keep_their_world_angles_while_the_box_tips() -> None:
    placer = Placer(BOX, CONTACT)
    for tip in (0.0, 0.4, 0.8):
        ref = BoxReference(np.array([0.0, 0.0, 0.0775]), yaw_rad=0.3, tip_rad=tip)
        places = placer.places(ref)
        rotation = ref_rotation(0.3, tip)
        for place, point in zip(places, contact_points(BOX, 0.12), strict=True):
            contact = ref.position + rotation @ point
            leg = place.position - contact
            assert np.linalg.norm(leg) == pytest.approx(0.4225)
            assert math.asin(leg[2] / np.linalg.norm(leg)) == pytest.approx(math.pi / 12)
        # never below the contact: the quads do not follow a tipping box into the floor
        assert min(p.position[2] for p in places) > 0.12


def ref_rotation(yaw: float, tip: float) -> np.ndarray:
    c, s, ct, st_ = math.cos(yaw), math.sin(yaw), math.cos(tip), math.sin(tip)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    ry = np.array([[ct, 0, st_], [0, 1, 0], [-st_, 0, ct]])
    return rz @ ry


def box_state(position, yaw: float = 0.0) -> BoxState:
    return BoxState(vector(position), vector((0, 0, 0)), yaw, 0.0, 0.0, 0.0)


def test_box_controller_shifts_toward_the_error_and_turns_toward_the_yaw() -> None:
    controller = BoxController(ControllerSpec(), pull_stiffness_n_m=3.0, box_mass_kg=0.08)
    desired = BoxReference(np.array([1.0, 0.0, 0.0775]), yaw_rad=0.2)
    corrected = controller.correct(0.01, desired, box_state((0.9, 0.05, 0.0775), yaw=0.0))
    shift = corrected.position - desired.position
    assert shift[0] > 0 and shift[1] < 0 and shift[2] == 0.0  # pull the lagging box on
    assert corrected.yaw_rad > desired.yaw_rad  # turn further to catch up


def test_box_controller_integral_is_limited() -> None:
    spec = ControllerSpec()
    controller = BoxController(spec, pull_stiffness_n_m=3.0, box_mass_kg=0.08)
    desired = BoxReference(np.array([0.05, 0.0, 0.0775]))
    for _ in range(10_000):
        corrected = controller.correct(0.01, desired, box_state((0.0, 0.0, 0.0775)))
    gains = spec.box_position
    most = (gains.kp[0] * 0.05 + gains.integral_limit_n) / 3.0
    assert corrected.position[0] - 0.05 == pytest.approx(most, rel=1e-6)


def test_placement_setpoints_feed_the_cable_force_forward() -> None:
    places = Placer(BOX, CONTACT).places(BoxReference(np.array([0.0, 0.0, 0.0775])))
    force = np.array([-0.2, 0.1, -0.05])
    setpoints = placement_setpoints(places, (force, None), (0.13, 0.13))
    assert setpoints["cf1"].acceleration == pytest.approx(places[0].acceleration - force / 0.13)
    assert setpoints["cf2"].acceleration == pytest.approx(places[1].acceleration)


def test_formation_move_is_rest_to_rest_and_yaws_the_short_way() -> None:
    start = FormationPose(vector((0, 0, 0.2)), math.radians(170), 0.6)
    goal = FormationPose(vector((1, 0, 0.4)), math.radians(-170), 0.8)
    move = FormationMove(start, goal, 4.0)
    first, middle, last = move.reference(0.0), move.reference(2.0), move.reference(4.0)
    assert not first.lowest_point_velocity.any() and not last.lowest_point_velocity.any()
    assert last.lowest_point == pytest.approx([1, 0, 0.4])
    assert last.yaw_rad == pytest.approx(math.radians(190))  # through 180°, not back through 0
    assert middle.span_m == pytest.approx(0.7)


def test_formation_setpoints_never_ask_a_taut_span() -> None:
    move = FormationMove(
        FormationPose(vector((0, 0, 0.5)), 0.0, 0.99),
        FormationPose(vector((0, 0, 0.5)), 0.0, 0.99),
        1.0,
    )
    setpoints = formation_setpoints(move.reference(0.5), 1.0, 0.01, (0.13, 0.13), 0.95)
    gap = setpoints["cf2"].position - setpoints["cf1"].position
    assert np.hypot(gap[0], gap[1]) == pytest.approx(0.95)


def test_formation_setpoints_feed_the_cable_force_forward() -> None:
    # A moving, turning, widening reference: a = a_ref − F / m for each quad (reference §3.2).
    reference = FormationReference(
        vector((0.1, -0.2, 0.35)), 0.7, 0.62, vector((0.05, -0.02, 0.01)),
        vector((0.01, 0.02, -0.03)), 0.3, -0.1, 0.05, 0.02,
    )  # fmt: skip
    masses = (0.13, 0.15)
    quads = formation_targets(reference, 1.0, 0.01)
    setpoints = formation_setpoints(reference, 1.0, 0.01, masses, 0.95, yaw_rad=0.4)
    for name, quad, mass in zip(("cf1", "cf2"), quads, masses, strict=True):
        setpoint = setpoints[name]
        assert setpoint.position.tolist() == quad.position.tolist()
        assert setpoint.velocity.tolist() == quad.velocity.tolist()
        expected = quad.acceleration - quad.cable_force / mass
        assert setpoint.acceleration == pytest.approx(expected, abs=1e-15)
        assert quad.cable_force[2] == pytest.approx(-0.01 * 9.81 / 2)  # half the cable's weight
        assert setpoint.yaw_rad == 0.4
