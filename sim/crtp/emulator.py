"""One simulated quad as a Crazyflie that unmodified cflib reaches at ``udp://host:port``.

:class:`CrazyflieEmulator` is an :class:`asyncio.DatagramProtocol`: the host binds it to a UDP
port on its event loop, and everything (datagrams, :meth:`~CrazyflieEmulator.poll`, the
vehicle's commands) runs on that loop's thread::

    emulator = CrazyflieEmulator(
        name="cf1", vehicle=lab.vehicle("cf1"), clock=lambda: lab.time_s,
        state=lambda: lab.truth().vehicles["cf1"], mass_kg=0.13,
    )
    transport, _ = await loop.create_datagram_endpoint(
        lambda: emulator, local_addr=("127.0.0.1", 19850)
    )
    ...                      # after every mocap frame:
    emulator.poll(lab.time_s)
    ...
    emulator.close()         # the link is gone: cflib's next ping is refused

What it answers (reference ``crazyflie-crtp.md`` Part B; B10 checklist):

* link (15): null packets (``0xFF``, cflib's scan probe) with ``0xFF``; echo (15:0) byte for
  byte (cflib's 10 Hz latency ping); link source (15:1) with ``"Bitcraze Crazyflie"``.
* platform (13): protocol version 12, firmware and device-type strings; legacy arming.
* log (5) and param (2) TOCs, param read/write/misc, log blocks (:mod:`.toc`, :mod:`.params`,
  :mod:`.logblocks`); memory (4): no memories.
* setpoints (7, 3, 8) and localization (6), decoded by :mod:`.commander` and
  :mod:`.localization` and forwarded to the :class:`sim.lab.SimVehicle`, whose firmware model
  owns arming, priorities, the setpoint watchdog and locking.
* supervisor (9): info bitfield and single bits, arm/disarm, recover, emergency stop and the
  1 s emergency-stop watchdog (checked in :meth:`~CrazyflieEmulator.poll`).

Replies go to the address each request came from (cflib's UDP driver ``connect()``s its
socket, so the kernel drops anything from elsewhere); log data goes to the client that started
the block. A datagram that cannot be acted on (empty, oversize, unknown port, channel or
command, truncated, non-finite numbers) is counted in :attr:`EmulatorStats.ignored` by reason
and dropped; nothing raises out of :meth:`~CrazyflieEmulator.datagram_received`.

Where the emulation departs from the firmware (what :class:`sim.lab.SimVehicle` can express):

* Full state: roll and pitch rates are dropped (:class:`~sim.onboard.FullState` carries the
  yaw rate only); yaw comes from the quaternion, as the Mellinger controller takes it.
* High level: take-off and land keep the current yaw (``yaw``/``useCurrentYaw`` ignored);
  ``linear`` go-to is flown as a smooth one; a relative go-to is relative to the current
  estimate (the firmware: to the planner's current setpoint); STOP calls the vehicle's
  ``hl_stop`` if it has one, else a low-level stop (motors off, low-level priority kept).
  Trajectories, spirals, velocity/hover/z-distance/manual setpoints and non-zero-thrust RPYT
  are answered (ENOEXEC for high-level ones) and counted in ``stats.unsupported``.
* A zero-thrust RPYT (cflib's ``close_link`` sends one) stops a flying quad's motors and is
  not forwarded on the ground: there it would only hold CRTP priority, which the sim's
  firmware never times out, and high-level commands would stay refused.
* ``stabilizer.controller``/``estimator``, ``ctrlMel.mass``, ``locSrv.*`` and
  ``commander.enHighLevel`` are stored and read back but do not change the simulated
  controller; external poses are recorded and feed only the Kalman filter's modelled position
  variance (:mod:`.estimator`, reset by ``kalman.resetEstimation``): the estimate is exact.
* No crash or tumble detection, no memories (so no trajectory upload), one link per port.
"""

from __future__ import annotations

import asyncio
import errno
import logging
import math
import struct
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from sim.crtp import commander as cmd
from sim.crtp import localization as loc
from sim.crtp.estimator import PositionVariance
from sim.crtp.logblocks import LogBlocks
from sim.crtp.packets import (
    NULL_PACKET,
    MalformedPacketError,
    Packet,
    Port,
    decode,
    encode,
    is_null_header,
)
from sim.crtp.params import ParamStore
from sim.crtp.supervisor import info_bitfield
from sim.crtp.telemetry import Battery, VehicleState, sample
from sim.crtp.toc import LOG_TOC_ENTRIES, PARAM_TOC_ENTRIES, Toc, TocEntry, check_distinct_crcs
from sim.onboard import FirmwareStatus, FullState
from sim.udp import UdpEndpoint

__all__ = ["CrazyflieEmulator", "EmulatorStats", "VehicleCommands"]

logger = logging.getLogger(__name__)

PROTOCOL_VERSION = 12
"""CRTP protocol version reported (firmware ``crtp.h``; ≥ 12: supervisor port, v2 commands)."""

LINK_SOURCE = b"Bitcraze Crazyflie".ljust(30, b"\0")
"""Reply to 15:1 link source; cflib compares the first 18 bytes (reference §B3 row 1)."""

EMERGENCY_STOP_WATCHDOG_S = 1.0
"""Keep-alive period of the emergency-stop watchdog once armed (s; reference §A4)."""

# Channels and commands not owned by a decoder module.
LINK_ECHO, LINK_SOURCE_CHANNEL, LINK_SINK = 0, 1, 2
PLATFORM_COMMAND, PLATFORM_VERSION, PLATFORM_APP = 0, 1, 2
PLATFORM_REQUEST_ARMING, PLATFORM_REQUEST_RECOVERY = 1, 2
VERSION_PROTOCOL, VERSION_FIRMWARE, VERSION_DEVICE_TYPE = 0, 1, 2
SUPERVISOR_INFO, SUPERVISOR_COMMAND = 0, 1
SUPERVISOR_GET_BITFIELD = 0x0C
SUPERVISOR_ARM, SUPERVISOR_RECOVER = 0x01, 0x02
SUPERVISOR_EMERGENCY_STOP, SUPERVISOR_EMERGENCY_STOP_WATCHDOG = 0x03, 0x04
SUPERVISOR_RESPONSE = 0x80
MEM_INFO, MEM_INFO_NBR = 0, 1
TOC_CHANNEL, TOC_GET_ITEM_V2, TOC_GET_INFO_V2 = 0, 2, 3
LOG_CONTROL, LOG_DATA = 1, 2
PARAM_READ, PARAM_WRITE, PARAM_MISC = 1, 2, 3

_ID = struct.Struct("<H")


class VehicleCommands(Protocol):
    """The commands the emulator forwards (:class:`sim.lab.SimVehicle`)."""

    @property
    def status(self) -> FirmwareStatus: ...

    def arm(self, armed: bool = True) -> None: ...

    def send_full_state(self, setpoint: FullState) -> None: ...

    def send_position(self, x: float, y: float, z: float, yaw_rad: float) -> None: ...

    def send_stop(self) -> None: ...

    def notify_setpoint_stop(self) -> None: ...

    def takeoff(self, height_m: float, duration_s: float) -> bool: ...

    def land(self, height_m: float, duration_s: float) -> bool: ...

    def go_to(self, x: float, y: float, z: float, yaw_rad: float, duration_s: float) -> bool: ...

    def emergency_stop(self) -> None: ...

    def reset(self) -> None: ...


@dataclass
class EmulatorStats:
    """Counters of one emulator since it was built (times on the emulator's clock, s).

    Attributes:
        datagrams_in, datagrams_out: datagrams received and sent.
        bytes_in, bytes_out: their sizes.
        ignored: datagrams dropped as unusable; ``ignored_by_reason`` splits them.
        setpoints: setpoints and high-level commands received, by kind (``full_state``,
            ``position``, ``stop``, ``notify_setpoint_stop``, ``rpyt``, ``hl_takeoff``,
            ``hl_land``, ``hl_go_to``, ``hl_stop``, ``hl_set_group_mask``).
        refused: of those, the ones the firmware refused (disarmed, locked, wrong priority,
            invalid duration), by kind.
        commands: supervisor and platform commands by kind (``arm``, ``disarm``,
            ``recover``, ``emergency_stop``, ``emergency_stop_watchdog``, ``param_stop``,
            ``emergency_stop_watchdog_expired``).
        localization: external poses by kind (``extpos``, ``extpose``, ``extpos_packed``,
            ``extpose_packed``).
        unsupported: well-formed requests of kinds not emulated (e.g. velocity setpoints,
            trajectories), by kind.
        toc_requests: TOC requests answered (``log_info``, ``log_item``, ``param_info``,
            ``param_item``); a client with a cached TOC sends only the info requests.
        param_reads, param_writes: param read and write requests answered.
        log_packets_out: log data packets sent.
        echo_replies, null_replies: link echoes and null packets answered.
        errors_received: socket errors the transport reported (``error_received``).
        internal_errors: exceptions from handling a datagram (a bug; logged).
        last_datagram_s: when the last datagram arrived.
        last_setpoint_s: when the last setpoint or high-level command arrived.
        last_peer: the address of the last well-formed request.
    """

    datagrams_in: int = 0
    datagrams_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    ignored: int = 0
    ignored_by_reason: Counter[str] = field(default_factory=Counter)
    setpoints: Counter[str] = field(default_factory=Counter)
    refused: Counter[str] = field(default_factory=Counter)
    commands: Counter[str] = field(default_factory=Counter)
    localization: Counter[str] = field(default_factory=Counter)
    unsupported: Counter[str] = field(default_factory=Counter)
    toc_requests: Counter[str] = field(default_factory=Counter)
    param_reads: int = 0
    param_writes: int = 0
    log_packets_out: int = 0
    echo_replies: int = 0
    null_replies: int = 0
    errors_received: int = 0
    internal_errors: int = 0
    last_datagram_s: float | None = None
    last_setpoint_s: float | None = None
    last_peer: Any = None


Handler = Callable[[Packet, Any, float], None]


class CrazyflieEmulator(UdpEndpoint):
    """A simulated quad's radio side: CRTP over UDP for cflib's ``udp://`` driver.

    Args:
        name: the vehicle's name (logs, firmware string).
        vehicle: its commands (a :class:`sim.lab.SimVehicle`).
        clock: the simulation clock (s); stamps setpoints, log data and watchdogs.
        state: the quad's current state (e.g. its :class:`sim.lab.VehicleTruth`); called
            when log data is due and for relative go-to.
        mass_kg: the boot value of ``ctrlMel.mass`` (kg).
        auto_armed: the vehicle flies without an arming request (supervisor bit 2); by
            default inferred from whether it is armed when the emulator is built.
        battery: the ``pm.vbat`` model; drains from the emulator's construction time.
        firmware_version: reported to the platform version query.
        device_type: reported to the device-type query.
    """

    def __init__(
        self,
        name: str,
        vehicle: VehicleCommands,
        clock: Callable[[], float],
        state: Callable[[], VehicleState],
        mass_kg: float,
        *,
        auto_armed: bool | None = None,
        battery: Battery | None = None,
        firmware_version: str = "catenary-sim",
        device_type: str = "CF2.1",
    ) -> None:
        self.name = name
        self.vehicle = vehicle
        self._clock = clock
        self._state = state
        self.battery = battery or Battery()
        self.auto_armed = vehicle.status.armed if auto_armed is None else auto_armed
        self.firmware_version = firmware_version
        self.device_type = device_type
        self.log_toc = Toc("log", LOG_TOC_ENTRIES)
        self.param_toc = Toc("param", PARAM_TOC_ENTRIES)
        check_distinct_crcs(self.log_toc, self.param_toc)
        self.params = ParamStore(
            self.param_toc, {"ctrlMel.mass": mass_kg}, on_write=self._param_written
        )
        self.log_blocks = LogBlocks(self.log_toc)
        self.stats = EmulatorStats()
        self.last_external_pose: loc.ExternalPose | None = None
        """The last extpos/extpose the client sent (world frame)."""
        self.last_external_pose_s: float | None = None
        """When it arrived (clock, s)."""
        self._transport: asyncio.DatagramTransport | None = None
        self._born_s = clock()
        self._hl_plan_end_s: float | None = None
        self._estop_keepalive_s: float | None = None
        self._estimator_reset_pending = False
        self.position_variance = PositionVariance(self._born_s)
        """The onboard Kalman filter's position uncertainty, fed by external poses."""
        self._handlers: dict[tuple[int, int], Handler] = {
            (Port.LINK, LINK_ECHO): self._on_echo,
            (Port.LINK, LINK_SOURCE_CHANNEL): self._on_link_source,
            (Port.LINK, LINK_SINK): self._on_sink,
            (Port.PLATFORM, PLATFORM_COMMAND): self._on_platform_command,
            (Port.PLATFORM, PLATFORM_VERSION): self._on_version,
            (Port.PLATFORM, PLATFORM_APP): self._on_app_channel,
            (Port.LOGGING, TOC_CHANNEL): self._on_log_toc,
            (Port.LOGGING, LOG_CONTROL): self._on_log_control,
            (Port.PARAM, TOC_CHANNEL): self._on_param_toc,
            (Port.PARAM, PARAM_READ): self._on_param_read,
            (Port.PARAM, PARAM_WRITE): self._on_param_write,
            (Port.PARAM, PARAM_MISC): self._on_param_misc,
            (Port.MEM, MEM_INFO): self._on_mem_info,
            (Port.GENERIC_SETPOINT, 0): self._on_generic_setpoint,
            (Port.GENERIC_SETPOINT, 1): self._on_meta,
            (Port.COMMANDER, 0): self._on_rpyt,
            (Port.HIGH_LEVEL, 0): self._on_high_level,
            (Port.LOCALIZATION, 0): self._on_ext_position,
            (Port.LOCALIZATION, 1): self._on_localization_generic,
            (Port.LOCALIZATION, 2): self._on_ext_position_packed,
            (Port.SUPERVISOR, SUPERVISOR_INFO): self._on_supervisor_info,
            (Port.SUPERVISOR, SUPERVISOR_COMMAND): self._on_supervisor_command,
        }

    # --- the host's API ---------------------------------------------------------------------

    def poll(self, now_s: float | None = None) -> None:
        """Run the periodic work: log data due at ``now_s``, the emergency-stop watchdog.

        Call after every simulation frame, from the loop's thread.

        Args:
            now_s: the time on the emulator's ``clock`` (default: read it now).
        """
        now = self._clock() if now_s is None else now_s
        if self._estimator_reset_pending:
            self._estimator_reset_pending = False
            self.params.set("kalman.resetEstimation", 0)
            self.position_variance.reset(now)
        keepalive = self._estop_keepalive_s
        if keepalive is not None and now - keepalive > EMERGENCY_STOP_WATCHDOG_S:
            self._estop_keepalive_s = None
            self.stats.commands["emergency_stop_watchdog_expired"] += 1
            self.vehicle.emergency_stop()
        due = self.log_blocks.due(now)
        if not due:
            return
        values = self.telemetry(now)
        t_ms = int(now * 1000.0)
        for block in due:
            payload = self.log_blocks.data_packet(block, values, t_ms)
            if self._send(block.address, Port.LOGGING, LOG_DATA, payload):
                self.stats.log_packets_out += 1

    def telemetry(self, now_s: float | None = None) -> dict[str, float]:
        """Every log variable's current value by ``group.name`` (see :mod:`.telemetry`)."""
        now = self._clock() if now_s is None else now_s
        return sample(
            self._state(),
            vbat_v=self.battery.voltage(now - self._born_s),
            supervisor_info=self.supervisor_info(now),
            mass_thrust=float(self.params.value("ctrlMel.massThrust")),
            position_variance_m2=self.position_variance.variances(now),
        )

    def supervisor_info(self, now_s: float | None = None) -> int:
        """The supervisor bitfield now (reference §A8; see :mod:`.supervisor`)."""
        now = self._clock() if now_s is None else now_s
        status = self.vehicle.status
        end = self._hl_plan_end_s
        finished = status.priority == "high_level" and end is not None and now >= end
        return info_bitfield(status, auto_armed=self.auto_armed, hl_finished=finished)

    def external_pose_age_s(self, now_s: float | None = None) -> float | None:
        """Seconds since the last external pose arrived, or None if none has."""
        if self.last_external_pose_s is None:
            return None
        now = self._clock() if now_s is None else now_s
        return now - self.last_external_pose_s

    def reboot(self) -> None:
        """Reboot the emulated Crazyflie: the vehicle's firmware (the only way out of LOCKED),
        parameters back to their boot values, log blocks and watchdogs cleared.

        The firmware needs one simulation step before it accepts high-level commands.
        """
        self.vehicle.reset()
        self.params.reset()
        self.log_blocks.reset()
        self._hl_plan_end_s = None
        self._estop_keepalive_s = None
        self._estimator_reset_pending = False

    def close(self) -> None:
        """Close the socket: to a connected client the vehicle is gone (link loss).

        Log blocks are dropped; the vehicle and its firmware keep running (an armed
        emergency-stop watchdog still trips in :meth:`poll`). Idempotent.
        """
        self.log_blocks.reset()
        self.close_socket()

    # --- asyncio.DatagramProtocol ------------------------------------------------------------

    def error_received(self, exc: Exception) -> None:
        """A socket error (e.g. ICMP port unreachable from a client that left): counted."""
        self.stats.errors_received += 1
        logger.debug("%s: socket error %s", self.name, exc)

    def datagram_received(self, data: bytes, addr: Any) -> None:
        """Handle one CRTP packet; never raises."""
        stats = self.stats
        stats.datagrams_in += 1
        stats.bytes_in += len(data)
        try:
            now = self._clock()
            stats.last_datagram_s = now
            packet = decode(data)
            if is_null_header(packet.header):
                stats.last_peer = addr
                if self._send_raw(addr, NULL_PACKET):
                    stats.null_replies += 1
                return
            handler = self._handlers.get((packet.port, packet.channel))
            if handler is None:
                known = any(port == packet.port for port, _ in self._handlers)
                raise MalformedPacketError("unknown_channel" if known else "unknown_port")
            handler(packet, addr, now)
            stats.last_peer = addr
        except MalformedPacketError as exc:
            stats.ignored += 1
            stats.ignored_by_reason[exc.reason] += 1
            logger.debug("%s: ignored %s from %s: %s", self.name, data.hex(), addr, exc.reason)
        except Exception:
            stats.internal_errors += 1
            logger.exception("%s: error handling %s from %s", self.name, data.hex(), addr)

    # --- sending -----------------------------------------------------------------------------

    def _send(self, addr: Any, port: int, channel: int, payload: bytes = b"") -> bool:
        return self._send_raw(addr, encode(port, channel, payload))

    def _send_raw(self, addr: Any, datagram: bytes) -> bool:
        transport = self._transport
        if transport is None or transport.is_closing() or addr is None:
            return False
        transport.sendto(datagram, addr)
        self.stats.datagrams_out += 1
        self.stats.bytes_out += len(datagram)
        return True

    # --- link and platform -------------------------------------------------------------------

    def _on_echo(self, packet: Packet, addr: Any, now: float) -> None:
        # Byte-for-byte echo (firmware crtpservice.c linkEcho); cflib's ping is <Bd.
        if self._send(addr, Port.LINK, LINK_ECHO, packet.payload):
            self.stats.echo_replies += 1

    def _on_link_source(self, packet: Packet, addr: Any, now: float) -> None:
        self._send(addr, Port.LINK, LINK_SOURCE_CHANNEL, LINK_SOURCE)

    def _on_sink(self, packet: Packet, addr: Any, now: float) -> None:
        """Link sink: the firmware drops it."""

    def _on_version(self, packet: Packet, addr: Any, now: float) -> None:
        command = _command(packet)
        if command == VERSION_PROTOCOL:
            reply = bytes((VERSION_PROTOCOL, PROTOCOL_VERSION))
        elif command == VERSION_FIRMWARE:
            reply = bytes((VERSION_FIRMWARE,)) + self.firmware_version.encode()[:29]
        elif command == VERSION_DEVICE_TYPE:
            reply = bytes((VERSION_DEVICE_TYPE,)) + self.device_type.encode()[:29]
        else:
            raise MalformedPacketError("unknown_version_command")
        self._send(addr, Port.PLATFORM, PLATFORM_VERSION, reply)

    def _on_platform_command(self, packet: Packet, addr: Any, now: float) -> None:
        # Legacy (protocol < 12) arming and recovery; reply [cmd, success, state].
        command = _command(packet)
        if command == PLATFORM_REQUEST_ARMING:
            success, armed = self._arm(_byte(packet, 1))
            self._send(addr, Port.PLATFORM, PLATFORM_COMMAND, bytes((command, success, armed)))
        elif command == PLATFORM_REQUEST_RECOVERY:
            self.stats.commands["recover"] += 1
            self._send(addr, Port.PLATFORM, PLATFORM_COMMAND, bytes((command, 1, 1)))
        elif command in (0, 3):  # continuous wave, user notification: nothing to emulate
            self.stats.unsupported[f"platform_command_{command}"] += 1
        else:
            raise MalformedPacketError("unknown_platform_command")

    def _on_app_channel(self, packet: Packet, addr: Any, now: float) -> None:
        self.stats.unsupported["app_channel"] += 1

    def _on_mem_info(self, packet: Packet, addr: Any, now: float) -> None:
        if _command(packet) != MEM_INFO_NBR:
            raise MalformedPacketError("unknown_mem_command")
        self._send(addr, Port.MEM, MEM_INFO, bytes((MEM_INFO_NBR, 0)))

    # --- TOCs, params, log blocks ------------------------------------------------------------

    def _on_log_toc(self, packet: Packet, addr: Any, now: float) -> None:
        reply = _toc_reply(self.log_toc, packet)
        self.stats.toc_requests["log_info" if reply[0] == TOC_GET_INFO_V2 else "log_item"] += 1
        self._send(addr, Port.LOGGING, TOC_CHANNEL, reply)

    def _on_param_toc(self, packet: Packet, addr: Any, now: float) -> None:
        reply = _toc_reply(self.param_toc, packet)
        kind = "param_info" if reply[0] == TOC_GET_INFO_V2 else "param_item"
        self.stats.toc_requests[kind] += 1
        self._send(addr, Port.PARAM, TOC_CHANNEL, reply)

    def _on_log_control(self, packet: Packet, addr: Any, now: float) -> None:
        reply = self.log_blocks.control(packet.payload, addr, now)
        self._send(addr, Port.LOGGING, LOG_CONTROL, reply)

    def _on_param_read(self, packet: Packet, addr: Any, now: float) -> None:
        reply = self.params.read(packet.payload)
        self.stats.param_reads += 1
        self._send(addr, Port.PARAM, PARAM_READ, reply)

    def _on_param_write(self, packet: Packet, addr: Any, now: float) -> None:
        reply = self.params.write(packet.payload)
        if reply is None:
            self.stats.refused["param_write_read_only"] += 1
            return
        self.stats.param_writes += 1
        self._send(addr, Port.PARAM, PARAM_WRITE, reply)

    def _on_param_misc(self, packet: Packet, addr: Any, now: float) -> None:
        reply = self.params.misc(packet.payload)
        if reply is not None:
            self._send(addr, Port.PARAM, PARAM_MISC, reply)

    def _param_written(self, entry: TocEntry, value: float) -> None:
        name = entry.full_name
        if name == "stabilizer.stop" and value:
            self.stats.commands["param_stop"] += 1
            self.vehicle.emergency_stop()
        elif name == "kalman.resetEstimation" and value:
            self._estimator_reset_pending = True

    # --- low-level setpoints -----------------------------------------------------------------

    def _received_setpoint(self, kind: str, now: float) -> bool:
        """Count a setpoint; return whether the firmware will take it (armed)."""
        self.stats.setpoints[kind] += 1
        self.stats.last_setpoint_s = now
        armed = self.vehicle.status.armed
        if not armed:
            self.stats.refused[kind] += 1
        return armed

    def _on_generic_setpoint(self, packet: Packet, addr: Any, now: float) -> None:
        setpoint = cmd.decode_generic_setpoint(packet.payload)
        if isinstance(setpoint, cmd.UnsupportedCommand):
            self.stats.unsupported[setpoint.kind] += 1
            return
        if isinstance(setpoint, cmd.FullStateSetpoint):
            self._received_setpoint("full_state", now)
            self.vehicle.send_full_state(
                FullState(
                    position=setpoint.position,
                    velocity=setpoint.velocity,
                    acceleration=setpoint.acceleration,
                    yaw_rad=setpoint.yaw_rad,
                    yaw_rate_rad_s=setpoint.body_rates_rad_s[2],
                )
            )
        elif isinstance(setpoint, cmd.PositionSetpoint):
            self._received_setpoint("position", now)
            x, y, z, yaw_deg = setpoint
            self.vehicle.send_position(x, y, z, math.radians(yaw_deg))
        else:
            self._received_setpoint("stop", now)
            self.vehicle.send_stop()

    def _on_meta(self, packet: Packet, addr: Any, now: float) -> None:
        cmd.decode_meta(packet.payload)
        self.stats.setpoints["notify_setpoint_stop"] += 1
        self.stats.last_setpoint_s = now
        if self.vehicle.status.priority != "low_level":
            self.stats.refused["notify_setpoint_stop"] += 1
        self.vehicle.notify_setpoint_stop()

    def _on_rpyt(self, packet: Packet, addr: Any, now: float) -> None:
        # cflib's close_link sends one zero-thrust RPYT. In the firmware it takes CRTP priority
        # with zero thrust: a flying quad's motors stop, and so they do here. On the ground it
        # would only hold CRTP priority until the setpoint times out; the sim's firmware has no
        # such timeout on the ground (high-level commands would stay refused until a
        # notify-setpoint-stop), so it is not forwarded then. Attitude flight is not emulated.
        setpoint = cmd.decode_rpyt(packet.payload)
        if setpoint.thrust != 0:
            self.stats.unsupported["rpyt_thrust"] += 1
            return
        self.stats.setpoints["rpyt"] += 1
        self.stats.last_setpoint_s = now
        if self.vehicle.status.flying:
            self.vehicle.send_stop()

    # --- high-level commander ----------------------------------------------------------------

    def _on_high_level(self, packet: Packet, addr: Any, now: float) -> None:
        command = cmd.decode_high_level(packet.payload)
        status = self._high_level(command, now)
        # Firmware reply: the request's first three bytes, then the errno (reference §B6).
        head = packet.payload[:3].ljust(3, b"\0")
        self._send(addr, Port.HIGH_LEVEL, 0, head + bytes((status,)))

    def _high_level(self, command: cmd.HighLevelCommand, now: float) -> int:
        """Apply a high-level command; the firmware's return code (0, EBUSY, EINVAL, ...)."""
        if isinstance(command, cmd.UnsupportedCommand):
            self.stats.unsupported[command.kind] += 1
            return errno.ENOEXEC
        kind = {
            cmd.SetGroupMask: "hl_set_group_mask",
            cmd.HighLevelStop: "hl_stop",
            cmd.Takeoff: "hl_takeoff",
            cmd.Land: "hl_land",
            cmd.GoTo: "hl_go_to",
        }[type(command)]
        self.stats.setpoints[kind] += 1
        self.stats.last_setpoint_s = now
        if isinstance(command, cmd.SetGroupMask):
            self.params.set("hlCommander.groupmask", command.group_mask)
            return 0
        if not self._in_group(command.group_mask):
            return 0
        if isinstance(command, cmd.HighLevelStop):
            self._hl_stop()
            self._hl_plan_end_s = now
            return 0
        duration = command.duration_s
        if not duration > 0.0:
            self.stats.refused[kind] += 1
            return errno.EINVAL
        if isinstance(command, cmd.Takeoff):
            accepted = self.vehicle.takeoff(command.height_m, duration)
        elif isinstance(command, cmd.Land):
            accepted = self.vehicle.land(command.height_m, duration)
        else:
            x, y, z, yaw = command.x, command.y, command.z, command.yaw_rad
            if command.relative:
                state = self._state()
                px, py, pz = (float(c) for c in state.position)
                qx, qy, qz, qw = (float(c) for c in state.quaternion_xyzw)
                x, y, z = px + x, py + y, pz + z
                yaw += math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            accepted = self.vehicle.go_to(x, y, z, yaw, duration)
        if not accepted:
            self.stats.refused[kind] += 1
            return errno.EBUSY
        self._hl_plan_end_s = now + duration
        return 0

    def _in_group(self, group_mask: int) -> bool:
        mine = int(self.params.value("hlCommander.groupmask"))
        return group_mask == 0 or bool(group_mask & mine)

    def _hl_stop(self) -> None:
        # The planner's STOP (idle: motors off). SimVehicle may not expose it; then a
        # low-level stop is the nearest public command (motors off, but low-level priority
        # until a notify-setpoint-stop).
        stop = getattr(self.vehicle, "hl_stop", None)
        if callable(stop):
            stop()
        else:
            self.vehicle.send_stop()

    # --- localization ------------------------------------------------------------------------

    def _record_pose(self, pose: loc.ExternalPose, now: float) -> None:
        self.stats.localization[pose.kind] += 1
        self.last_external_pose = pose
        self.last_external_pose_s = now
        std_dev_m = float(self.params.value("locSrv.extPosStdDev"))
        self.position_variance.measure_position(now, std_dev_m)

    def _on_ext_position(self, packet: Packet, addr: Any, now: float) -> None:
        self._record_pose(loc.decode_ext_position(packet.payload), now)

    def _on_ext_position_packed(self, packet: Packet, addr: Any, now: float) -> None:
        for pose in loc.decode_ext_position_packed(packet.payload):
            self._record_pose(pose, now)

    def _on_localization_generic(self, packet: Packet, addr: Any, now: float) -> None:
        message = loc.decode_localization_generic(packet.payload)
        # Every message kind is a tuple (NamedTuples): test the named kinds first.
        if isinstance(message, loc.ExternalPose):
            self._record_pose(message, now)
        elif isinstance(message, loc.EmergencyStop):
            self._emergency_stop()
        elif isinstance(message, loc.EmergencyStopWatchdog):
            self._emergency_stop_keepalive(now)
        elif isinstance(message, cmd.UnsupportedCommand):
            self.stats.unsupported[message.kind] += 1
        else:
            for pose in message:
                self._record_pose(pose, now)

    # --- supervisor --------------------------------------------------------------------------

    def _on_supervisor_info(self, packet: Packet, addr: Any, now: float) -> None:
        command = _command(packet)
        bits = self.supervisor_info(now)
        if command == SUPERVISOR_GET_BITFIELD:
            reply = bytes((SUPERVISOR_RESPONSE | command,)) + _ID.pack(bits)
        elif 0x01 <= command <= 0x0B:  # one bit each, bit = command - 1
            reply = bytes((SUPERVISOR_RESPONSE | command, (bits >> (command - 1)) & 1))
        else:
            raise MalformedPacketError("unknown_supervisor_info")
        self._send(addr, Port.SUPERVISOR, SUPERVISOR_INFO, reply)

    def _on_supervisor_command(self, packet: Packet, addr: Any, now: float) -> None:
        command = _command(packet)
        if command == SUPERVISOR_ARM:
            success, armed = self._arm(_byte(packet, 1))
            reply = bytes((SUPERVISOR_RESPONSE | command, success, armed))
            self._send(addr, Port.SUPERVISOR, SUPERVISOR_COMMAND, reply)
        elif command == SUPERVISOR_RECOVER:
            # No crash state in the sim: recovery succeeds and nothing is crashed.
            self.stats.commands["recover"] += 1
            reply = bytes((SUPERVISOR_RESPONSE | command, 1, 1))
            self._send(addr, Port.SUPERVISOR, SUPERVISOR_COMMAND, reply)
        elif command == SUPERVISOR_EMERGENCY_STOP:
            self._emergency_stop()
        elif command == SUPERVISOR_EMERGENCY_STOP_WATCHDOG:
            self._emergency_stop_keepalive(now)
        else:
            raise MalformedPacketError("unknown_supervisor_command")

    def _arm(self, do_arm: int) -> tuple[int, int]:
        """Forward an arming request; (success, is armed) as the supervisor replies."""
        wanted = bool(do_arm)
        self.stats.commands["arm" if wanted else "disarm"] += 1
        self.vehicle.arm(wanted)
        armed = self.vehicle.status.armed
        return int(armed == wanted), int(armed)

    def _emergency_stop(self) -> None:
        self.stats.commands["emergency_stop"] += 1
        self.vehicle.emergency_stop()

    def _emergency_stop_keepalive(self, now: float) -> None:
        self.stats.commands["emergency_stop_watchdog"] += 1
        self._estop_keepalive_s = now


def _command(packet: Packet) -> int:
    return _byte(packet, 0)


def _byte(packet: Packet, index: int) -> int:
    if len(packet.payload) <= index:
        raise MalformedPacketError("truncated")
    return packet.payload[index]


def _toc_reply(toc: Toc, packet: Packet) -> bytes:
    command = _command(packet)
    if command == TOC_GET_INFO_V2:
        return toc.info_v2()
    if command == TOC_GET_ITEM_V2:
        if len(packet.payload) < 3:
            raise MalformedPacketError("truncated")
        return toc.item_v2(_ID.unpack_from(packet.payload, 1)[0])
    raise MalformedPacketError("unknown_toc_command")
