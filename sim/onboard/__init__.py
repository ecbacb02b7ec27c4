"""What runs on each simulated quadrotor: the Crazyflie firmware's behaviour in pure Python.

Contract:
    * Pure: no PyBullet, no I/O, no threads, no clock. Time is the caller's (sim time, s),
      passed to every command and to :meth:`Firmware.step`, which the physics loop calls at
      the firmware rate (500 Hz by default) with the vehicle's state.
    * SI units; world frame right-handed with z up; body frame x forward, y left, z up;
      quaternions (x, y, z, w), body to world; angular velocity in the body frame.
    * The hot path (``Firmware.step``) uses floats and tuples only, so two quads at 500 Hz
      leave the physics loop room to run far faster than real time.

Layers, bottom up: :mod:`~sim.onboard.controller` (Mellinger SE(3) tracking),
:mod:`~sim.onboard.mixer` (motor split and saturation), :mod:`~sim.onboard.commander`
(the high-level planner) and :mod:`~sim.onboard.firmware` (supervisor, priorities, watchdog).
"""

from sim.onboard.commander import HighLevelCommander
from sim.onboard.controller import BodyState, FullState, MellingerController, MellingerGains
from sim.onboard.firmware import (
    Actuation,
    Firmware,
    FirmwareStatus,
    Priority,
    SupervisorState,
)
from sim.onboard.mixer import Mixer

__all__ = [
    "Actuation",
    "BodyState",
    "Firmware",
    "FirmwareStatus",
    "FullState",
    "HighLevelCommander",
    "MellingerController",
    "MellingerGains",
    "Mixer",
    "Priority",
    "SupervisorState",
]
