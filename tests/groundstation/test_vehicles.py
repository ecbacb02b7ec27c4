"""Vehicle profiles: the numbers later layers rely on."""

from __future__ import annotations

import pytest

from groundstation.vehicles import DEFAULT_PROFILE, PROFILES, get_profile


def test_default_is_the_papers_catenary_quad() -> None:
    bolt = get_profile(DEFAULT_PROFILE)
    assert bolt.name == "crazybolt"
    assert 0.11 <= bolt.mass_kg <= 0.135
    assert bolt.thrust_to_weight >= 2.5


@pytest.mark.parametrize(
    ("name", "max_thrust_n", "arm_m"),
    [("crazyflie21", 0.45, 0.046), ("crazyflie21_brushless", 0.8, 0.050)],
)
def test_crazyflie_profiles_follow_firmware_defaults(name: str, max_thrust_n: float, arm_m: float):
    profile = get_profile(name)
    assert profile.max_thrust_n == pytest.approx(max_thrust_n)
    assert profile.arm_length_m == pytest.approx(arm_m)
    assert profile.thrust_to_weight > 1.2  # it can fly, but not pull much
    assert profile.spare_thrust_n == pytest.approx(profile.max_thrust_n - profile.weight_n)


def test_every_profile_is_physical() -> None:
    for profile in PROFILES.values():
        ixx, iyy, izz = profile.inertia_kg_m2
        assert 0 < ixx <= izz and 0 < iyy <= izz  # a flat quad spins hardest about z
        assert profile.thrust_to_weight > 1.0


def test_unknown_profile_names_the_known_ones() -> None:
    with pytest.raises(KeyError, match="known: crazybolt, crazyflie21, crazyflie21_brushless"):
        get_profile("mavic")
