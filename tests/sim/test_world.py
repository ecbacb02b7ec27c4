"""sim.world: the cable's joints laid along its points in closed form, as scipy laid them."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim.world import _joint_positions, _segment_orientations

RNG = np.random.default_rng(7)
POLYLINES = {
    **{f"random-{k}": RNG.normal(size=(17, 3)).cumsum(axis=0) for k in range(20)},
    "straight up, then down": np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, 0.0]]),
    "hanging, then on the floor": np.array(
        [[0.0, 0.0, 1.0], [0.0, 0.0, 0.5], [0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]
    ),
    "nearly straight down": np.array([[0.0, 0.0, 1.0], [1e-9, 0.0, 0.5], [1e-9, 1e-4, 0.0]]),
    "nearly straight up": np.array([[0.0, 0.0, 0.0], [1e-12, 0.0, 0.5], [1e-12, 1e-7, 1.0]]),
}


def scipy_joint_positions(points: np.ndarray) -> np.ndarray:
    """The joints' positions as the world was built before, with scipy's rotations."""
    parent, positions = Rotation.identity(), []
    for a, b in itertools.pairwise(points):
        direction = (b - a) / np.linalg.norm(b - a)
        orientation, _ = Rotation.align_vectors([direction], [[0.0, 0.0, 1.0]])
        positions.append((parent.inv() * orientation).as_quat())
        parent = orientation
    positions.append(parent.inv().as_quat())
    return np.array(positions)


@pytest.mark.parametrize("points", POLYLINES.values(), ids=POLYLINES.keys())
def test_the_joints_are_scipy_s_within_1e_12(points: np.ndarray) -> None:
    ours = np.array(_joint_positions(points))
    assert ours.shape == (len(points), 4)
    np.testing.assert_allclose(ours, scipy_joint_positions(points), rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("points", POLYLINES.values(), ids=POLYLINES.keys())
def test_each_segment_points_its_z_axis_along_the_cable(points: np.ndarray) -> None:
    directions = np.diff(points, axis=0)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    z_axes = Rotation.from_quat(_segment_orientations(points)).apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(z_axes, directions, rtol=0.0, atol=1e-14)
