"""Named physical profiles of the quadrotors a mission can fly.

Numbers come from the vehicles' firmware platform defaults and the prior work's hardware
notes; where a number was not published it is estimated and marked so in ``source``.
The simulator builds its quadrotors from these, and the mission checker uses them to tell
whether the pair has the spare thrust a drag or a roll needs.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.constants import GRAVITY_M_S2


@dataclass(frozen=True, slots=True)
class VehicleProfile:
    """A quadrotor's rigid-body and actuator limits (SI units, body frame x forward, z up).

    Attributes:
        name: profile key used in mission files.
        description: one line for people.
        mass_kg: take-off mass including markers and battery.
        arm_length_m: distance from the centre of mass to each motor.
        max_thrust_n: total thrust of the four motors at full command.
        inertia_kg_m2: principal moments (Ixx, Iyy, Izz) about the centre of mass.
        thrust_to_torque_m: yaw torque per newton of motor thrust (m).
        requires_arming: the firmware build needs an explicit arm before the motors spin.
        source: where the numbers come from.
    """

    name: str
    description: str
    mass_kg: float
    arm_length_m: float
    max_thrust_n: float
    inertia_kg_m2: tuple[float, float, float]
    thrust_to_torque_m: float
    requires_arming: bool
    source: str

    @property
    def weight_n(self) -> float:
        """Weight m g (N)."""
        return self.mass_kg * GRAVITY_M_S2

    @property
    def thrust_to_weight(self) -> float:
        """Maximum thrust over weight."""
        return self.max_thrust_n / self.weight_n

    @property
    def spare_thrust_n(self) -> float:
        """Thrust left after hovering (N)."""
        return self.max_thrust_n - self.weight_n


PROFILES: dict[str, VehicleProfile] = {
    profile.name: profile
    for profile in (
        VehicleProfile(
            name="crazybolt",
            description="the paper's brushless CrazyBolt catenary quad (2-inch props)",
            mass_kg=0.130,
            arm_length_m=0.085,
            max_thrust_n=2.6 * 0.130 * GRAVITY_M_S2,
            inertia_kg_m2=(2.2e-4, 2.2e-4, 3.8e-4),
            thrust_to_torque_m=0.006,
            requires_arming=True,
            source="mass and arm from the prior work's hardware notes; thrust/weight 2.6 and "
            "inertia estimated by scaling the Crazyflie 2.1 (no datasheet published); "
            "bolt_defconfig requires arming",
        ),
        VehicleProfile(
            name="crazyflie21",
            description="Bitcraze Crazyflie 2.1 (brushed)",
            mass_kg=0.029,
            arm_length_m=0.046,
            max_thrust_n=4 * 0.1125,
            inertia_kg_m2=(16.571710e-6, 16.655602e-6, 29.261652e-6),
            thrust_to_torque_m=0.006,
            requires_arming=False,
            source="firmware platform_defaults_cf2.h (THRUST_MAX per motor, arm); inertia from "
            "the Crazyswarm2 simulator model; CF_MASS 29 g",
        ),
        VehicleProfile(
            name="crazyflie21_brushless",
            description="Bitcraze Crazyflie 2.1 Brushless with guards and Lighthouse deck",
            mass_kg=0.0393,
            arm_length_m=0.050,
            max_thrust_n=4 * 0.2,
            inertia_kg_m2=(2.4e-5, 2.4e-5, 4.2e-5),
            thrust_to_torque_m=0.005693,
            requires_arming=True,
            source="firmware platform_defaults_cf21bl.h (mass, arm, THRUST_MAX, THRUST2TORQUE); "
            "inertia estimated by scaling the Crazyflie 2.1",
        ),
    )
}

DEFAULT_PROFILE = "crazybolt"


def get_profile(name: str) -> VehicleProfile:
    """The profile called ``name``.

    Raises:
        KeyError: with the known names, if there is none.
    """
    try:
        return PROFILES[name]
    except KeyError:
        known = ", ".join(sorted(PROFILES))
        raise KeyError(f"unknown vehicle profile '{name}' (known: {known})") from None
