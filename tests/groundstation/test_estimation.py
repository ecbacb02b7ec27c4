"""Estimates from mocap: fitted motion, the box's yaw across rolls, the cable's pull."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from groundstation.box import tilt_of
from groundstation.estimation import (
    BodyTracker,
    BoxYaw,
    Estimator,
    SteadyTilt,
    TensionEstimator,
)
from groundstation.state_machine import tip_since
from groundstation.types import Pose, vector

RATE = 120.0


def pose(position, rotation: Rotation | None = None) -> Pose:
    q = (rotation or Rotation.identity()).as_quat()
    return Pose(vector(position), vector(q, 4))


def test_tracker_recovers_velocity_and_acceleration_through_noise() -> None:
    rng = np.random.default_rng(0)
    tracker = BodyTracker()
    for k in range(240):
        t = k / RATE
        truth = np.array([0.5 * t * t, math.sin(t), 1.0])
        tracker.update(t, pose(truth + rng.normal(0, 0.001, 3)))
    t = 239 / RATE
    assert tracker.velocity == pytest.approx([t, math.cos(t), 0.0], abs=0.05)
    assert tracker.acceleration == pytest.approx([1.0, -math.sin(t), 0.0], abs=0.25)


def test_tracker_copes_with_dropped_frames() -> None:
    tracker = BodyTracker()
    for k in range(0, 120, 3):  # every third frame only
        t = k / RATE
        tracker.update(t, pose((0.2 * t, 0.0, 0.0)))
    assert tracker.velocity == pytest.approx([0.2, 0, 0], abs=1e-6)
    assert tracker.age_s(1.5) == pytest.approx(1.5 - 117 / RATE)


def fitted_derivative(times: np.ndarray, points: np.ndarray, degree: int) -> np.ndarray:
    """The ``degree``-th derivative at the last sample of the least-squares polynomial fit,
    solved afresh (times as the tracker rounds them, to the µs)."""
    offsets = np.rint((times - times[-1]) * 1e6) * 1e-6
    coefficients = np.linalg.lstsq(np.vander(offsets, degree + 1, increasing=True), points)[0]
    return coefficients[degree] * math.factorial(degree)


class DequeTracker:
    """The tracker as it was before its samples moved into preallocated arrays and its fits
    into cached weights: deques made into arrays and a least-squares solve every tick."""

    def __init__(self) -> None:
        self.times: deque[float] = deque()
        self.points: deque[tuple[float, float, float]] = deque()
        self.velocity = self.acceleration = np.zeros(3)

    def update(self, time_s: float, position: np.ndarray) -> None:
        self.times.append(time_s)
        self.points.append(tuple(position))
        while self.times[0] < time_s - 0.25:
            self.times.popleft()
            self.points.popleft()
        times, points = np.array(self.times), np.array(self.points)
        recent = int(np.searchsorted(times, time_s - 0.05))
        if len(times) - recent >= 2:
            self.velocity = fitted_derivative(times[recent:], points[recent:], 1)
        if len(times) >= 5:
            self.acceleration = fitted_derivative(times, points, 2)


@pytest.mark.parametrize("rate_hz", [100.0, 120.0, 360.0, 1000.0])
def test_tracker_equals_the_deque_tracker_through_dropouts_and_gaps(rate_hz: float) -> None:
    rng = np.random.default_rng(int(rate_hz))
    fast, reference = BodyTracker(), DequeTracker()
    t = 0.0
    for k in range(3000):
        # mostly every frame; a dropped frame now and then, a long gap (lost body) twice
        t += (1 if rng.random() > 0.05 else 2) / rate_hz + (0.4 if k in (900, 2100) else 0.0)
        position = np.array([math.sin(t), 0.3 * t, 1.0]) + rng.normal(0.0, 0.001, 3)
        fast.update(t, Pose(vector(position), vector((0.0, 0.0, 0.0, 1.0), 4)))
        reference.update(t, position)
        # The same fit by another route (a cached pseudo-inverse row against a fresh solve):
        # measured at most 4e-13 m/s and 1.2e-10 m/s² (the noise's acceleration at 1 kHz
        # reaches 1000 m/s²), so this holds it to rounding.
        np.testing.assert_allclose(fast.velocity, reference.velocity, rtol=0, atol=1e-11)
        np.testing.assert_allclose(fast.acceleration, reference.acceleration, rtol=0, atol=1e-9)


def test_box_yaw_is_continuous_and_survives_a_roll() -> None:
    yaw = BoxYaw(0.0)
    angles = np.linspace(0.0, 3.5, 50)  # past π: stays continuous
    for angle in angles:
        estimate = yaw.update(pose((0, 0, 0), Rotation.from_euler("z", angle)))
    assert estimate == pytest.approx(3.5)
    rolled = Rotation.from_euler("z", 3.5) * Rotation.from_euler("y", math.pi / 2)
    assert yaw.update(pose((0, 0, 0), rolled)) == pytest.approx(3.5)


def test_tension_estimate_recovers_a_steady_cable_pull() -> None:
    tracker = BodyTracker()
    tension = TensionEstimator(mass_kg=0.13)
    assert tension.force_n is None and math.isnan(tension.magnitude_n)
    pull = np.array([0.1, -0.05, -0.2])
    # Hovering still: the thrust vector balances weight and the cable's pull, tilting the quad.
    thrust_vector = np.array([0.0, 0.0, 0.13 * 9.81]) - pull
    tilt, _ = Rotation.align_vectors([thrust_vector], [[0.0, 0.0, 1.0]])
    for k in range(60):
        t = k / RATE
        tracker.update(t, pose((0, 0, 1), tilt))
        tension.update(t, tracker, float(np.linalg.norm(thrust_vector)))
    assert tension.force_n == pytest.approx(pull, abs=1e-6)
    assert tension.magnitude_n == pytest.approx(np.linalg.norm(pull), abs=1e-6)
    tension.update(1.0, tracker, math.nan)  # an unknown thrust changes nothing
    assert tension.force_n == pytest.approx(pull, abs=1e-6)


def test_estimator_reports_what_it_has_seen() -> None:
    estimator = Estimator({"cf1": 0.13, "cf2": 0.13}, 0.0)
    assert estimator.box(0.0) is None
    estimator.update(0.0, {"box": pose((1, 2, 0.0775))}, {"cf1": math.nan, "cf2": math.nan})
    assert estimator.box(0.1).position == pytest.approx([1, 2, 0.0775])
    assert estimator.vehicle("cf1", 0.1) is None
    assert estimator.cable_force("cf1") is None
    assert estimator.last_seen()["box"] == 0.0


@pytest.mark.parametrize("angle", [0.0, 0.5, math.pi / 2])
def test_tip_since_measures_the_forward_tip(angle: float) -> None:
    heading = 0.7
    start = Rotation.from_euler("z", heading)
    # Tipping forward along the heading is a rotation about the heading's left axis.
    axis = np.array([-math.sin(heading), math.cos(heading), 0.0])
    now = Rotation.from_rotvec(axis * angle) * start
    assert tip_since(start.as_matrix(), now.as_matrix(), heading) == pytest.approx(angle)


def _noisy_box_poses(tilt_rad: float, count: int, noise_rad: float, seed: int = 0) -> list[Pose]:
    """A box yawed 0.3 rad and tipped ``tilt_rad`` about its own y axis, seen with mocap
    attitude noise."""
    rng = np.random.default_rng(seed)
    base = Rotation.from_euler("ZY", [0.3, tilt_rad])
    poses = []
    for _ in range(count):
        noisy = Rotation.from_rotvec(rng.normal(0.0, noise_rad, 3)) * base
        poses.append(Pose(vector((0.0, 0.0, 0.08)), vector(noisy.as_quat(), 4)))
    return poses


def test_steady_tilt_does_not_read_mocap_noise_as_tipping() -> None:
    noise = math.radians(1.15)  # the simulated mocap's attitude noise
    steady, raw = SteadyTilt(), []
    readings = []
    for pose in _noisy_box_poses(0.0, 2400, noise):
        steady.update(pose)
        raw.append(tilt_of(tuple(pose.quaternion_xyzw)))
        readings.append(steady.tilt_rad)
    assert all(math.isnan(r) for r in readings[:59])  # unknown until its window is full
    assert max(raw) > math.radians(3.0)  # the raw tilt's largest reading: noise
    assert np.nanmax(readings) < math.radians(0.7)


@pytest.mark.parametrize("tilt_deg", [5.0, 20.0, 40.0, 60.0])
def test_steady_tilt_follows_a_real_tilt(tilt_deg: float) -> None:
    steady = SteadyTilt()
    for pose in _noisy_box_poses(math.radians(tilt_deg), 120, math.radians(1.15), seed=3):
        steady.update(pose)
    # Past 45° the nearest face is another one: the tilt is measured off that face.
    expected = tilt_deg if tilt_deg <= 45.0 else 90.0 - tilt_deg
    assert math.degrees(steady.tilt_rad) == pytest.approx(expected, abs=0.5)


def test_steady_tilt_waits_for_a_moving_box_to_come_to_rest() -> None:
    steady = SteadyTilt()
    poses = _noisy_box_poses(0.0, 120, math.radians(1.15), seed=5)
    for angle in np.linspace(0.0, 0.4, 30):  # tipping 0.4 rad in a quarter second
        poses += _noisy_box_poses(float(angle), 1, math.radians(1.15), seed=6)
    rest = _noisy_box_poses(0.4, 90, math.radians(1.15), seed=7)
    readings = []
    for pose in [*poses, *rest]:
        steady.update(pose)
        readings.append(steady.tilt_rad)
    moving = readings[120:150]
    assert all(math.isnan(r) or r < math.radians(1.0) for r in moving[:3])
    assert all(math.isnan(r) for r in moving[10:])  # no mean of a moving box
    assert math.degrees(readings[-1]) == pytest.approx(math.degrees(0.4), abs=0.5)
