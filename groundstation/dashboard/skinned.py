"""Meshes a browser reshapes by moving bones: a tube along a polyline, beads at points.

Why bones: viser's page (1.1.1) applies node poses and skinned-mesh bone poses in its frame
loop, right before it draws, but rebuilds line and point geometry, colours and sizes in a
React commit after that picture — so a cable drawn as line segments showed one frame late
beside quads drawn as nodes (a whole second on a software-WebGL page drawing one picture a
second). A tube whose rings hang on bones, and beads that are bones, change shape through
bone poses only, so they land in the same picture as the quads and the box.

Pure geometry: the meshes in their bind pose and the bone poses that put them where a
polyline or a set of points is. Frames: a bone's local z runs along the tube; quaternions are
viser's (w, x, y, z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PARKED_M = (0.0, 0.0, -1000.0)
"""Where a bead or a tube that shows nothing is put: far below the floor, out of any view."""


@dataclass(frozen=True, slots=True, eq=False)
class SkinnedMesh:
    """A mesh in its bind pose, each vertex moved by one bone.

    Attributes:
        vertices: (V, 3) bind-pose vertices (m).
        faces: (F, 3) vertex indices, counter-clockwise seen from outside.
        bind_positions: (B, 3) bone positions in the bind pose (m); bones unrotated.
        skin_weights: (V, B) weight of each bone on each vertex (one 1 per row).
    """

    vertices: np.ndarray
    faces: np.ndarray
    bind_positions: np.ndarray
    skin_weights: np.ndarray

    @property
    def bones(self) -> int:
        return len(self.bind_positions)


def tube_mesh(bones: int, radius_m: float, sides: int = 6) -> SkinnedMesh:
    """A tube of ``bones`` rings, ring i on bone i, bound along the z axis 1 m apart.

    Posed, ring i sits at bone i's position in the plane normal to the bone's z axis.
    """
    if bones < 2 or sides < 3:
        raise ValueError(f"a tube needs 2 bones and 3 sides, got {bones} and {sides}")
    angles = np.arange(sides) * (2.0 * math.pi / sides)
    ring = np.column_stack([radius_m * np.cos(angles), radius_m * np.sin(angles), np.zeros(sides)])
    bind = np.column_stack([np.zeros(bones), np.zeros(bones), np.arange(bones, dtype=float)])
    vertices = (ring[None, :, :] + bind[:, None, :]).reshape(-1, 3)
    faces = []
    for i in range(bones - 1):
        for k in range(sides):
            a, b = i * sides + k, i * sides + (k + 1) % sides
            faces += [(a, b, b + sides), (a, b + sides, a + sides)]
    weights = np.repeat(np.eye(bones), sides, axis=0)
    return SkinnedMesh(vertices.astype(np.float32), np.array(faces, dtype=np.uint32), bind, weights)


_OCTAHEDRON = np.array(
    [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], dtype=float
)
_OCTAHEDRON_FACES = np.array(
    [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
)


def beads_mesh(count: int, radius_m: float) -> SkinnedMesh:
    """``count`` beads (octahedra of ``radius_m``), bead j on bone j, all bound at the origin.

    Posed, bead j is centred on bone j's position (bones need no rotation).
    """
    if count < 1:
        raise ValueError(f"beads need at least one, got {count}")
    corners = len(_OCTAHEDRON)
    vertices = np.tile(radius_m * _OCTAHEDRON, (count, 1))
    faces = np.concatenate([_OCTAHEDRON_FACES + j * corners for j in range(count)])
    weights = np.repeat(np.eye(count), corners, axis=0)
    return SkinnedMesh(
        vertices.astype(np.float32), faces.astype(np.uint32), np.zeros((count, 3)), weights
    )


def corner_samples(points: np.ndarray, count: int) -> np.ndarray:
    """``count`` points along a polyline with every one of its vertices among them.

    Each segment gets at least one of the ``count - 1`` intervals, the rest go one by one to
    the segment whose intervals are longest: a cable bent round a box keeps its corners, and
    its longest straight piece is as short as it can be.
    """
    points = np.asarray(points, dtype=float)
    segments = len(points) - 1
    if segments < 1 or count < len(points):
        raise ValueError(f"{len(points)} points cannot be sampled by {count}")
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    share = np.ones(segments, dtype=int)
    for _ in range(count - len(points)):
        share[int(np.argmax(lengths / share))] += 1
    pieces = [
        points[k] + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (points[k + 1] - points[k])
        for k, n in enumerate(share)
    ]
    return np.vstack([*pieces, points[-1:]])


def tube_poses(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bone poses that lay a :func:`tube_mesh` along ``points`` (one per bone).

    Each bone's z axis is the polyline's tangent there (the bisector at a corner); its x axis
    is carried from bone to bone by parallel transport, so the rings do not twist.

    Returns:
        positions (B, 3) m, and orientations (B, 4) as (w, x, y, z).
    """
    points = np.asarray(points, dtype=float)
    steps = np.diff(points, axis=0)
    norms = np.linalg.norm(steps, axis=1)
    directions = np.divide(
        steps, norms[:, None], out=np.zeros_like(steps), where=norms[:, None] > 1e-12
    )
    tangents = np.zeros_like(points)
    tangents[:-1] += directions
    tangents[1:] += directions
    orientations = np.empty((len(points), 4))
    previous_t, previous_x = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)
    for i, tangent in enumerate(tangents):
        t = _unit(tangent) or previous_t
        x = _unit(_reject(previous_x, t)) or _unit(_reject(_least_aligned_axis(t), t))
        assert x is not None
        orientations[i] = _wxyz_of_axes(x, _cross(t, x), t)
        previous_t, previous_x = t, x
    return points.copy(), orientations


Vector = tuple[float, float, float]


def _unit(v: np.ndarray | Vector) -> Vector | None:
    x, y, z = (float(c) for c in v)
    n = math.sqrt(x * x + y * y + z * z)
    return None if n < 1e-9 else (x / n, y / n, z / n)


def _reject(v: Vector, unit: Vector) -> Vector:
    """``v`` without its component along ``unit``."""
    d = v[0] * unit[0] + v[1] * unit[1] + v[2] * unit[2]
    return (v[0] - d * unit[0], v[1] - d * unit[1], v[2] - d * unit[2])


def _least_aligned_axis(t: Vector) -> Vector:
    k = min(range(3), key=lambda i: abs(t[i]))
    return (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)


def _cross(a: Vector, b: Vector) -> Vector:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _wxyz_of_axes(x: Vector, y: Vector, z: Vector) -> tuple[float, float, float, float]:
    """The rotation whose columns are the orthonormal axes x, y, z (Shepperd's method)."""
    m00, m10, m20 = x
    m01, m11, m21 = y
    m02, m12, m22 = z
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        return (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    if m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        return ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    if m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        return ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
    return ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
