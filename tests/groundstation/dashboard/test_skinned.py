"""Tests for groundstation.dashboard.skinned: tubes and beads posed by their bones.

The meshes are posed here as three.js skins them (linear blend skinning: each vertex moved
by its bones' pose times the inverse of their bind pose, weighted), so the tests check what
a browser would draw: the tube's rings centred on the cable's points, round, square to the
cable and not twisted; beads centred where they are put.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.box import BoxGeometry, ContactGeometry
from groundstation.cable_shape import CABLE_SAMPLES, free_cable, pressed_cable
from groundstation.dashboard.skinned import (
    SkinnedMesh,
    beads_mesh,
    corner_samples,
    tube_mesh,
    tube_poses,
)

RADIUS_M = 0.006
SIDES = 6


def _rotation(wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = wxyz
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _skin(mesh: SkinnedMesh, positions: np.ndarray, wxyzs: np.ndarray | None) -> np.ndarray:
    """The posed vertices, as a skinned mesh with unrotated bind bones is drawn."""
    rotations = [np.eye(3)] * mesh.bones if wxyzs is None else [_rotation(q) for q in wxyzs]
    posed = np.zeros_like(mesh.vertices, dtype=float)
    for bone in range(mesh.bones):
        local = mesh.vertices - mesh.bind_positions[bone]
        moved = local @ rotations[bone].T + positions[bone]
        posed += mesh.skin_weights[:, bone : bone + 1] * moved
    return posed


def _rings(mesh: SkinnedMesh, posed: np.ndarray) -> np.ndarray:
    return posed.reshape(mesh.bones, SIDES, 3)


def _lay(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mesh = tube_mesh(len(points), RADIUS_M, SIDES)
    positions, wxyzs = tube_poses(points)
    return _rings(mesh, _skin(mesh, positions, wxyzs)), positions, wxyzs


def _tangents(points: np.ndarray) -> np.ndarray:
    steps = np.diff(points, axis=0)
    steps /= np.linalg.norm(steps, axis=1, keepdims=True)
    tangents = np.zeros_like(points)
    tangents[:-1] += steps
    tangents[1:] += steps
    return tangents / np.linalg.norm(tangents, axis=1, keepdims=True)


HANGING = free_cable(np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.3, 1.1]), 1.0, 0.01).points
PRESSED = pressed_cable(
    np.array([-0.5, 0.0, 0.5]),
    np.array([-0.5, 0.3, 0.5]),
    BoxGeometry(0.155, 0.155, 0.155, 0.1),
    np.array([0.0, 0.0, 0.0775]),
    0.3,
    ContactGeometry(math.pi / 12, math.pi / 4, 0.05, 0.42),
)
assert PRESSED is not None


@pytest.mark.parametrize("points", [HANGING, corner_samples(PRESSED.points, CABLE_SAMPLES)])
def test_the_tube_rings_are_centred_on_the_cable_round_and_square_to_it(
    points: np.ndarray,
) -> None:
    rings, positions, wxyzs = _lay(points)
    np.testing.assert_array_equal(positions, points)
    np.testing.assert_allclose(np.linalg.norm(wxyzs, axis=1), 1.0, atol=1e-12)
    centres = rings.mean(axis=1)
    np.testing.assert_allclose(centres, points, atol=1e-12)
    spokes = rings - centres[:, None, :]
    np.testing.assert_allclose(np.linalg.norm(spokes, axis=2), RADIUS_M, rtol=1e-6)  # float32 mesh
    # Each ring lies in the plane normal to the cable's tangent there.
    along = np.einsum("rsk,rk->rs", spokes, _tangents(points))
    np.testing.assert_allclose(along, 0.0, atol=1e-12)


def test_the_rings_do_not_twist_along_a_smooth_cable() -> None:
    rings, _, _ = _lay(HANGING)
    first_spokes = rings[:, 0] - rings.mean(axis=1)
    cosines = np.einsum("rk,rk->r", first_spokes[1:], first_spokes[:-1]) / RADIUS_M**2
    # Neighbouring tangents of this catenary turn by under 10°; the spokes by no more.
    assert cosines.min() > math.cos(math.radians(10.0))


@pytest.mark.parametrize(
    "points",
    [
        np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.5], [0.0, 0.0, 0.0]]),  # straight down
        np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),  # back on itself
        np.array([[0.2, 0.1, 0.3], [0.2, 0.1, 0.3], [0.5, 0.1, 0.3]]),  # two ends at one point
    ],
)
def test_degenerate_cables_still_give_round_rings_on_their_points(points: np.ndarray) -> None:
    rings, _, wxyzs = _lay(points)
    assert np.all(np.isfinite(wxyzs))
    np.testing.assert_allclose(rings.mean(axis=1), points, atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(rings - points[:, None, :], axis=2), RADIUS_M, rtol=1e-6
    )


def test_corner_samples_keep_every_corner_and_share_intervals_by_length() -> None:
    corners = np.array([[0.0, 0.0, 0.0], [0.9, 0.0, 0.0], [0.9, 0.1, 0.0], [0.9, 0.1, 0.5]])
    samples = corner_samples(corners, 24)
    assert samples.shape == (24, 3)
    indices = [int(np.flatnonzero(np.all(samples == c, axis=1))[0]) for c in corners]
    assert indices == sorted(indices) and indices[0] == 0 and indices[-1] == 23
    intervals = np.diff(indices)
    # 0.9 m, 0.1 m and 0.5 m in 23 intervals: the longest interval as short as can be,
    # 0.9 / 13 = 0.069 m (14 + 1 + 8 would leave 0.1 m, 13 + 1 + 9 the same).
    np.testing.assert_array_equal(intervals, [13, 2, 8])
    # Points run along the polyline in order, evenly within each segment.
    steps = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    np.testing.assert_allclose(steps[:13], 0.9 / 13, rtol=1e-9)
    assert samples[:, 0].tolist() == sorted(samples[:, 0].tolist())


def test_corner_samples_of_a_straight_cable_and_of_too_few_samples() -> None:
    taut = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    samples = corner_samples(taut, 5)
    np.testing.assert_allclose(samples[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_array_equal(corner_samples(HANGING, len(HANGING)), HANGING)
    with pytest.raises(ValueError, match="cannot be sampled"):
        corner_samples(HANGING, len(HANGING) - 1)


def test_beads_are_centred_where_their_bones_are() -> None:
    mesh = beads_mesh(3, 0.01)
    at = np.array([[0.1, 0.2, 0.3], [1.0, -1.0, 0.0], [0.0, 0.0, -1000.0]])
    posed = _skin(mesh, at, None).reshape(3, -1, 3)
    np.testing.assert_allclose(posed.mean(axis=1), at, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(posed - at[:, None, :], axis=2), 0.01, rtol=1e-6)


def test_every_vertex_hangs_on_one_bone_and_faces_index_real_vertices() -> None:
    for mesh in (tube_mesh(CABLE_SAMPLES, RADIUS_M, SIDES), beads_mesh(31, 0.006)):
        np.testing.assert_array_equal(mesh.skin_weights.sum(axis=1), 1.0)
        assert mesh.faces.max() < len(mesh.vertices)
        assert mesh.skin_weights.shape == (len(mesh.vertices), mesh.bones)
