"""Simulated quads as Crazyflies over CRTP-in-UDP, for unmodified cflib (``udp://`` links).

:class:`CrazyflieEmulator` (:mod:`.emulator`) is the asyncio datagram endpoint; the other
modules are its pure parts: :mod:`.packets` (header, ports), :mod:`.toc` (log and param TOCs),
:mod:`.params` (param protocol), :mod:`.logblocks` (log blocks), :mod:`.commander` (setpoint
decoding, compressed quaternions), :mod:`.localization`, :mod:`.supervisor` (info bitfield)
and :mod:`.telemetry` (log variable values, battery). Byte layouts follow
``crazyflie-crtp.md`` Part B and cflib 0.1.34.
"""

from sim.crtp.emulator import CrazyflieEmulator, EmulatorStats, VehicleCommands
from sim.crtp.telemetry import Battery

__all__ = ["Battery", "CrazyflieEmulator", "EmulatorStats", "VehicleCommands"]
