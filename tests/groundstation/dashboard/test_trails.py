"""Tests for groundstation.dashboard.trails: beads dropped along a path by flight time."""

from __future__ import annotations

import numpy as np

from groundstation.dashboard.trails import TRAIL_S, BeadTrail

FRAME_S = 0.04


def _fly(trail: BeadTrail, start_s: float, end_s: float, step_s: float = FRAME_S) -> list[dict]:
    """Move along x at 0.5 m/s from ``start_s`` to ``end_s``; the changes of each frame."""
    changes = []
    for time_s in np.arange(start_s, end_s, step_s):
        changes.append(trail.update(float(time_s), np.array([0.5 * time_s, 0.0, 1.0])))
    return changes


def test_beads_are_dropped_every_tenth_of_a_second_and_kept_three_seconds() -> None:
    trail = BeadTrail()
    _fly(trail, 0.0, 10.0)
    beads = trail.beads()
    # At 25 frames a second a bead falls on every third frame (0.12 s) over the last 3 s.
    spacing_s = np.diff(beads[:, 0]) / 0.5
    np.testing.assert_allclose(spacing_s, 3 * FRAME_S, rtol=1e-6)
    last_s = 10.0 - FRAME_S
    times = beads[:, 0] / 0.5
    assert last_s - 3 * FRAME_S < times[-1] <= last_s + 1e-9, "the newest bead is recent"
    # The oldest is within 3 s of the last frame, and the one before it is gone.
    assert times[0] >= last_s - TRAIL_S - 1e-9
    assert times[0] - 3 * FRAME_S < last_s - TRAIL_S + 1e-9


def test_each_frame_changes_at_most_a_new_bead_and_an_expired_one() -> None:
    trail = BeadTrail()
    changes = _fly(trail, 0.0, 10.0)
    assert max(len(c) for c in changes) <= 2
    steady = changes[-60:]
    assert sum(1 for c in steady for at in c.values() if at is None) > 0, "old beads go"


def test_slow_frames_still_expire_beads_after_three_seconds() -> None:
    trail = BeadTrail()
    _fly(trail, 0.0, 20.0, step_s=1.0)  # a browser that draws a picture a second
    beads = trail.beads()
    assert len(beads) == 4  # 16, 17, 18 and 19 s: within 3 s of the last frame
    np.testing.assert_allclose(beads[:, 0], 0.5 * np.array([16.0, 17.0, 18.0, 19.0]))


def test_unseen_drops_nothing_and_going_back_in_time_starts_again() -> None:
    trail = BeadTrail()
    _fly(trail, 0.0, 1.0)
    shown = len(trail.beads())
    assert trail.update(1.2, None) == {}
    assert len(trail.beads()) == shown
    changed = trail.update(0.5, np.array([0.0, 0.0, 0.0]))  # a seek back
    parked = [slot for slot, at in changed.items() if at is None]
    assert len(changed) == shown and len(parked) == shown - 1  # slot 0 takes the new bead
    assert len(trail.beads()) == 1
    np.testing.assert_array_equal(trail.beads()[0], [0.0, 0.0, 0.0])


def test_clear_parks_every_bead() -> None:
    trail = BeadTrail()
    _fly(trail, 0.0, 2.0)
    assert trail.showing
    cleared = trail.clear()
    assert set(cleared.values()) == {None} and len(cleared) > 10
    assert not trail.showing and len(trail.beads()) == 0
