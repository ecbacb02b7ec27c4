"""The simulated lab: PyBullet quadrotors with onboard control, a cable, a box, and mocap.

Synchronous and deterministic for a seed; no asyncio inside. May import only the pure models
of ``groundstation`` (catenary, box geometry, vehicle profiles), never the station itself.
"""
