"""Crazyflies over cflib (``radio://``, ``udp://``, ``usb://``) as the station's fleet driver.

Per vehicle, after the link is open (with a deadline cflib's own ``open_link`` lacks):

* parameters ``stabilizer.controller`` = 2 (Mellinger), ``stabilizer.estimator`` = 2 (Kalman),
  ``commander.enHighLevel`` = 1 and, when the firmware has it, ``ctrlMel.mass`` = the profile's
  mass; each write is confirmed by the vehicle's reply;
* a status log block (``pm.vbat``, ``supervisor.info``, ``controller.cmd_thrust``) at 20 Hz
  gives battery, armed/flying/locked and the collective thrust in newtons (the command divided
  by ``ctrlMel.massThrust``, the Mellinger controller's units per newton); its silence for
  more than 0.4 s, or cflib's link-loss callbacks, mark the link LOST;
* setpoints go out as full-state setpoints (yaw as a level quaternion, yaw rate in rad/s),
  mocap as extpose, arming and the emergency stop through the supervisor, take-off and land
  through the high-level commander right after a notify-setpoint-stop.

Threading:

* The station's thread (its asyncio loop) only puts mail into one mailbox per vehicle and
  reads an immutable telemetry snapshot: no call made on the tick does I/O or waits.
* One sender thread per vehicle (``cf-cf1``, ``cf-cf2``) takes the mail and makes the cflib
  calls, which block on a radio until it takes the packet. Setpoints and mocap poses are
  latest-wins slots (a stalled link sends the newest, never a backlog); arm, take-off and land
  are queued in order (a take-off or land discards the pending setpoint); the emergency stop
  jumps the queue and silences everything after it.
* cflib's own threads deliver log data, link statistics and link-loss callbacks.
* ``connect`` opens both links concurrently (``asyncio.to_thread``), ``close`` closes them the
  same way; after a link is LOST its sender stops and its commands are dropped while the other
  vehicle carries on.

Modules: :mod:`.fleet` (the driver), :mod:`.vehicle` (one link and its threads),
:mod:`.setup` (parameters, log block), :mod:`.sender` (the cflib calls), :mod:`drivers.mailbox`
(the hand-over), :mod:`.telemetry` (pure conversions).
"""

from drivers.crazyflie.fleet import CrazyflieFleet, default_toc_cache_dir

__all__ = ["CrazyflieFleet", "default_toc_cache_dir"]
