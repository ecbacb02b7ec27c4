"""PX4 vehicles over MAVLink 2 (pymavlink) as the station's fleet driver.

Per vehicle (``fleet.vehicles[].uri``: ``udpout:``, ``udpin:``, ``tcp:``, a serial device with
``baud``; ``system_id``, ``component_id``): a GCS heartbeat at 1 Hz; the vehicle's heartbeat
awaited within the connect timeout; telemetry asked for with SET_MESSAGE_INTERVAL; the
parameters the station relies on read and judged (:mod:`.setup`); setpoints as
SET_POSITION_TARGET_LOCAL_NED and mocap as ODOMETRY or VISION_POSITION_ESTIMATE, converted from
the station's ENU/FLU to NED/FRD (:mod:`.frames`, :mod:`.messages`); the PX4 offboard sequence
to arm (:mod:`.fleet`); a link LOST after 0.5 s without any message.

Modules: :mod:`.fleet` (the driver, arming), :mod:`.vehicle` (one link and its threads),
:mod:`.setup` (streams, parameters), :mod:`.telemetry` (snapshot, estimator check),
:mod:`.messages` (what is sent), :mod:`.frames` (conversions).
"""

from drivers.mavlink.fleet import MavlinkFleet

__all__ = ["MavlinkFleet"]
