"""The tick's small types: vectors made once and shared, never copied where nothing can
change them, and never shared where something could."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.box import BoxReference
from groundstation.types import vector


def test_a_frozen_vector_is_taken_as_it_is() -> None:
    frozen = vector([1.0, 2.0, 3.0])
    assert vector(frozen) is frozen
    assert BoxReference(frozen).position is frozen


@pytest.mark.parametrize(
    "make",
    [
        lambda: np.array([1.0, 2.0, 3.0]),  # writeable: its owner may change it later
        lambda: np.arange(6.0)[:3],  # a view: its base may change
        lambda: np.array([1, 2, 3]),  # integers
        lambda: [1.0, 2.0, 3.0],
    ],
)
def test_anything_that_could_change_or_is_not_float_is_copied_read_only(make) -> None:  # type: ignore[no-untyped-def]
    values = make()
    if isinstance(values, np.ndarray) and values.base is not None:
        values.setflags(write=False)  # read-only, yet its base is not
    made = vector(values)
    assert made is not values and not made.flags.writeable and made.dtype == np.float64
    assert made.tolist() == [1.0, 2.0, 3.0] if made[0] == 1.0 else made.tolist() == [0.0, 1.0, 2.0]
    reference = BoxReference(values).position
    assert reference is not values and not reference.flags.writeable


def test_a_frozen_vector_is_still_checked_for_finiteness() -> None:
    with pytest.raises(ValueError, match="finite 3-vector"):
        BoxReference(vector([0.0, math.nan, 0.0]))
    with pytest.raises(ValueError, match="finite 3-vector"):
        BoxReference(np.zeros(3), velocity=vector([math.inf, 0.0, 0.0]))
