"""The station's ENU/FLU ↔ the autopilot's NED/FRD, against vectors worked by hand.

Each case is a physical situation whose two descriptions are known without the formulas:
a vehicle facing the station's +x faces east, so its NED heading is +90°; a point 1 m up is
1 m "down" negative; and so on. Every conversion is checked both ways.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from drivers.mavlink.frames import (
    enu_to_ned,
    euler_of,
    flu_to_frd,
    frd_to_flu,
    ned_to_enu,
    quaternion_enu_to_ned,
    quaternion_ned_to_enu,
    wrap_angle,
    yaw_enu_to_ned,
    yaw_ned_to_enu,
    yaw_rate_enu_to_ned,
    yaw_rate_ned_to_enu,
)

H = math.sqrt(0.5)

# (ENU, NED): 1 m along x is 1 m east; along y 1 m north; up is negative down.
VECTORS = [
    ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0)),
    ((0.0, 0.0, 1.0), (0.0, 0.0, -1.0)),
    ((0.5, 0.2, 1.0), (0.2, 0.5, -1.0)),
    ((-1.5, 2.0, 0.3), (2.0, -1.5, -0.3)),
]

# (ENU yaw, NED yaw): facing x (east) is +90°, facing y (north) 0°, facing -x (west) -90°,
# facing -y (south) 180° (wrapped to -180°).
YAWS = [
    (0.0, math.pi / 2),
    (math.pi / 2, 0.0),
    (math.pi, -math.pi / 2),
    (-math.pi / 2, -math.pi),
    (math.pi / 4, math.pi / 4),
]

# (ENU/FLU attitude (x, y, z, w), NED/FRD attitude (w, x, y, z)):
QUATERNIONS = [
    # level, facing east: NED yaw +90° about down.
    ((0.0, 0.0, 0.0, 1.0), (H, 0.0, 0.0, H)),
    # level, facing north (ENU yaw +90°): NED identity.
    ((0.0, 0.0, H, H), (1.0, 0.0, 0.0, 0.0)),
    # facing east, rolled 90° about its forward axis so its left side is up: in FRD that is
    # right wing down, roll +90°; heading still east: q = yaw(90°) ⊗ roll(90°) = (½, ½, ½, ½).
    ((H, 0.0, 0.0, H), (0.5, 0.5, 0.5, 0.5)),
]


@pytest.mark.parametrize(("enu", "ned"), VECTORS)
def test_vectors_both_ways(enu: tuple[float, ...], ned: tuple[float, ...]) -> None:
    assert enu_to_ned(enu) == pytest.approx(ned)
    assert ned_to_enu(ned) == pytest.approx(enu)


def test_body_vectors_flip_y_and_z_both_ways() -> None:
    # A yaw rate of +1 rad/s to the left (FLU z up) is -1 rad/s about FRD's z down.
    assert flu_to_frd((0.1, 0.2, 1.0)) == pytest.approx((0.1, -0.2, -1.0))
    assert frd_to_flu((0.1, -0.2, -1.0)) == pytest.approx((0.1, 0.2, 1.0))


@pytest.mark.parametrize(("enu", "ned"), YAWS)
def test_headings_both_ways(enu: float, ned: float) -> None:
    assert wrap_angle(yaw_enu_to_ned(enu) - ned) == pytest.approx(0.0, abs=1e-12)
    assert wrap_angle(yaw_ned_to_enu(ned) - enu) == pytest.approx(0.0, abs=1e-12)


def test_yaw_rates_change_sign_both_ways() -> None:
    assert yaw_rate_enu_to_ned(0.7) == -0.7
    assert yaw_rate_ned_to_enu(-0.7) == 0.7


@pytest.mark.parametrize(("enu", "ned"), QUATERNIONS)
def test_quaternions_both_ways(enu: tuple[float, ...], ned: tuple[float, ...]) -> None:
    assert _same_rotation(quaternion_enu_to_ned(enu), ned)
    back = quaternion_ned_to_enu(ned)
    assert _same_rotation((back[3], back[0], back[1], back[2]), (enu[3], *enu[:3]))


def test_euler_of_a_worked_attitude() -> None:
    roll, pitch, yaw = euler_of((0.5, 0.5, 0.5, 0.5))  # yaw 90°, roll 90° (above)
    assert (roll, pitch, yaw) == pytest.approx((math.pi / 2, 0.0, math.pi / 2))


_UNIT = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda q: sum(v * v for v in q) > 0.1
)


@given(_UNIT)
def test_quaternion_conversion_is_the_frame_change_of_the_rotation(q: list[float]) -> None:
    """R_ned = M · R_enu · F with M the ENU→NED swap and F the FLU→FRD flip (matrices)."""
    q_enu = np.array(q) / np.linalg.norm(q)
    r_enu = Rotation.from_quat(q_enu).as_matrix()  # scipy: (x, y, z, w)
    m = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    f = np.diag([1.0, -1.0, -1.0])
    w, x, y, z = quaternion_enu_to_ned(q_enu)
    r_ned = Rotation.from_quat([x, y, z, w]).as_matrix()
    assert np.allclose(r_ned, m @ r_enu @ f, atol=1e-9)
    back = quaternion_ned_to_enu((w, x, y, z))
    assert _same_rotation((back[3], *back[:3]), (q_enu[3], *q_enu[:3]))


def _same_rotation(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Quaternions (w, x, y, z) q and −q are one rotation."""
    dot = abs(sum(x * y for x, y in zip(a, b, strict=True)))
    return math.isclose(dot, 1.0, abs_tol=1e-9)
