"""Simulated quads as PX4 autopilots over MAVLink 2 on UDP, for unmodified pymavlink.

:class:`Px4Emulator` (:mod:`.emulator`) is the asyncio datagram endpoint; the rest are its
pure parts, as for the CRTP emulator: :mod:`.wire` (pymavlink's codec, rejects counted),
:mod:`.commander` (modes, arming, offboard stream and failsafe), :mod:`.estimator` (EKF2's
frame and validity from external vision), :mod:`.params` (PX4 parameters, bytewise integers)
and :mod:`.telemetry` (message intervals and contents). Facts follow ``mavlink-px4.md``.
"""

from sim.mavlink.emulator import DRILL_KINDS, Px4Emulator, Px4Stats

__all__ = ["DRILL_KINDS", "Px4Emulator", "Px4Stats"]
