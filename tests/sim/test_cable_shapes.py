"""Tests for sim.cable_shapes: the cable laid flat on the floor is an arc of its own length."""

from __future__ import annotations

import numpy as np
import pytest

from sim.cable_shapes import floor_arc


@pytest.mark.parametrize("chord_m", [0.001, 0.3, 0.6, 0.9, 0.999])
def test_a_floor_arc_has_the_cable_length_and_ends_at_the_quads(chord_m: float) -> None:
    start, end = np.array([0.2, -0.1, 0.5]), np.array([0.2 + chord_m, -0.1, 0.7])
    arc = floor_arc(start, end, 1.0, 0.01, bulge=np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(arc[0], [0.2, -0.1, 0.01], atol=1e-9)
    np.testing.assert_allclose(arc[-1], [0.2 + chord_m, -0.1, 0.01], atol=1e-9)
    # 4000 chords of a circle: shorter than the arc by (θ/4000)²/24 of it, here < 1e-7.
    assert np.sum(np.linalg.norm(np.diff(arc, axis=0), axis=1)) == pytest.approx(1.0, abs=1e-6)
    assert np.all(arc[:, 2] == pytest.approx(0.01))
    assert np.all(arc[1:-1, 1] > -0.1), "the arc bows toward the bulge"


def test_ends_a_cable_length_apart_cannot_be_laid_in_an_arc() -> None:
    with pytest.raises(ValueError, match="cannot lay 1 m of cable"):
        floor_arc(np.zeros(3), np.array([1.0, 0.0, 0.0]), 1.0, 0.0, bulge=np.array([0, 1, 0]))
