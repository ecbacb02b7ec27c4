"""One simulated quad as a PX4 autopilot that unmodified pymavlink reaches over UDP.

:class:`Px4Emulator` is an :class:`asyncio.DatagramProtocol` bound by the lab host to a UDP port
(14540, 14541, ... by default). It answers whoever sends to it: the address of the last
datagram holding a valid message is where telemetry goes (a client connects with pymavlink's
``udpout:HOST:PORT`` and speaks first, as PX4 learns its partner from incoming traffic).
Everything runs on the loop's thread; the host calls :meth:`Px4Emulator.poll` after every
mocap frame.

What it answers (MAVLink 2, system id per vehicle, component 1):

* COMMAND_LONG and COMMAND_INT for this system (or broadcast 0), each with a COMMAND_ACK and,
  on a refusal, a STATUSTEXT in PX4's words: DO_SET_MODE, COMPONENT_ARM_DISARM
  (:mod:`.commander`), SET_MESSAGE_INTERVAL and REQUEST_MESSAGE (:mod:`.telemetry`), NAV_LAND;
  NAV_TAKEOFF is denied (no global position); anything else is UNSUPPORTED.
* SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED: the type_mask's ignored fields dropped;
  all of position, velocity and acceleration ignored, or FORCE_SET with acceleration, is
  refused; every valid one is proof of life, flown while in OFFBOARD.
* ODOMETRY (frame LOCAL_NED or LOCAL_FRD; estimator type not MOCAP) and
  VISION_POSITION_ESTIMATE fused by the EKF2 model (:mod:`.estimator`); ATT_POS_MOCAP and
  MOCAP-type ODOMETRY are counted and not fused, as PX4's EKF2 does not subscribe to them.
* PARAM_REQUEST_READ, PARAM_REQUEST_LIST, PARAM_SET (:mod:`.params`); TIMESYNC requests.

Datagrams that hold no usable message — empty, garbage, a bad checksum, an unknown id, cut
short, non-finite numbers where numbers are used — are counted in
:attr:`Px4Stats.ignored` by reason and dropped; nothing raises out of ``datagram_received``.
A drill can make the link lose every message of some types (:attr:`Px4Emulator.drop`).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from sim.crtp.telemetry import Battery, VehicleState
from sim.mavlink import telemetry
from sim.mavlink.commander import (
    ACCEPTED,
    DENIED,
    UNSUPPORTED,
    Commander,
    CommandResult,
    LocalSetpoint,
    TrueState,
    Vehicle,
)
from sim.mavlink.estimator import VisionEstimator
from sim.mavlink.params import LAB_DEFAULTS, ParamStore
from sim.mavlink.wire import Codec, Rejected, mavlink
from sim.onboard.controller import yaw_of
from sim.udp import UdpEndpoint

__all__ = ["Px4Emulator", "Px4Stats"]

logger = logging.getLogger(__name__)

FRAME_LOCAL_NED, FRAME_LOCAL_FRD = 1, 20
ESTIMATOR_TYPE_MOCAP = 6
FORCE_SET = 512
_IGNORE_BITS = ((1, 2, 4), (8, 16, 32), (64, 128, 256))
_FIELDS = (("x", "y", "z"), ("vx", "vy", "vz"), ("afx", "afy", "afz"))
YAW_IGNORE, YAW_RATE_IGNORE = 1024, 2048
SEVERITY_WARNING = 4
MAX_PARAM_ID = 16
DRILL_KINDS = {
    "setpoints": frozenset({"SET_POSITION_TARGET_LOCAL_NED"}),
    "mocap": frozenset({"ODOMETRY", "VISION_POSITION_ESTIMATE"}),
}
"""What a drill can make the link lose, by name (see ``catenary sim serve --drop``)."""


class _UnusableError(ValueError):
    """A message that cannot be acted on; its text is the stats key."""


@dataclass
class Px4Stats:
    """Counters of one emulated PX4 (times on the emulator's clock, s).

    Attributes:
        datagrams_in, datagrams_out, bytes_in, bytes_out: traffic.
        ignored: messages or bytes dropped as unusable; ``ignored_by_reason`` splits them.
        messages: usable messages received, by type.
        for_others: commands, setpoints and param requests for another system id.
        commands: COMMAND_ACKs sent, as ``NAME:RESULT``.
        refused: setpoints refused (``frame``, ``no_fields``, ``force``).
        not_fused: mocap messages EKF2 ignores (``mocap_estimator``, ``att_pos_mocap``,
            ``frame``, ``ev_ctrl``).
        dropped_by_drill: messages the drill made the link lose, by type.
        internal_errors: exceptions while handling a datagram (a bug; logged).
        last_peer: where telemetry goes.
    """

    datagrams_in: int = 0
    datagrams_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    ignored: int = 0
    ignored_by_reason: Counter[str] = field(default_factory=Counter)
    messages: Counter[str] = field(default_factory=Counter)
    for_others: int = 0
    commands: Counter[str] = field(default_factory=Counter)
    refused: Counter[str] = field(default_factory=Counter)
    not_fused: Counter[str] = field(default_factory=Counter)
    dropped_by_drill: Counter[str] = field(default_factory=Counter)
    internal_errors: int = 0
    last_peer: Any = None


class Px4Emulator(UdpEndpoint):
    """A simulated quad's MAVLink side, as PX4.

    Args:
        name: the vehicle's name (logs).
        vehicle: its commands (a :class:`sim.lab.SimVehicle`).
        clock: the simulation clock (s).
        state: its exact state (a :class:`sim.lab.VehicleTruth`).
        max_thrust_n: its maximum collective thrust, for ATTITUDE_TARGET's fraction (N).
        system_id: its MAVLink system id.
        params: parameter values other than a mocap lab's defaults
            (:data:`~sim.mavlink.params.LAB_DEFAULTS` over PX4's).
        battery: the battery model.
    """

    def __init__(
        self,
        name: str,
        vehicle: Vehicle,
        clock: Callable[[], float],
        state: Callable[[], VehicleState],
        max_thrust_n: float,
        *,
        system_id: int = 1,
        params: dict[str, float] | None = None,
        battery: Battery | None = None,
    ) -> None:
        self.name = name
        self._clock = clock
        self._state = state
        self._max_thrust_n = max_thrust_n
        self.system_id = system_id
        self.codec = Codec(system_id)
        self.params = ParamStore({**LAB_DEFAULTS, "MAV_SYS_ID": system_id, **(params or {})})
        self.estimator = VisionEstimator()
        self.commander = Commander(vehicle, self.estimator, self.params)
        self.streams = telemetry.Streams()
        self.battery = battery or Battery()
        self.stats = Px4Stats()
        self.drop: frozenset[str] = frozenset()
        """Message types the link loses (a failure drill)."""
        self.on_text: Callable[[str], None] | None = None
        """Called with every STATUSTEXT's words (arming, refusals, failsafes)."""
        self._born_s = clock()
        self._peer: Any = None
        self._local_target: tuple[Any, Any, Any, float] | None = None
        self._handlers: dict[str, Callable[[Any, float], None]] = {
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_setpoint,
            "ODOMETRY": self._on_odometry,
            "VISION_POSITION_ESTIMATE": self._on_vision_position,
            "ATT_POS_MOCAP": lambda _m, _t: self.stats.not_fused.update(["att_pos_mocap"]),
            "PARAM_REQUEST_READ": self._on_param_read,
            "PARAM_REQUEST_LIST": self._on_param_list,
            "PARAM_SET": self._on_param_set,
            "TIMESYNC": self._on_timesync,
        }

    # --- the host's API ---------------------------------------------------------------------

    def poll(self, now_s: float | None = None) -> None:
        """The commander's step, STATUSTEXTs, and the telemetry due; after every frame."""
        now = self._clock() if now_s is None else now_s
        truth = self._state()
        self.commander.step(now, _true_state(truth))
        for text in self.commander.messages:
            self._say(text)
        self.commander.messages.clear()
        due = self.streams.due(now)
        if not due or self._peer is None:
            return
        snapshot = self.snapshot(now, truth)
        for message_id in due:
            message = telemetry.build(message_id, snapshot)
            if message is not None:
                self._send(message)

    def snapshot(self, now_s: float, truth: VehicleState | None = None) -> telemetry.Snapshot:
        """What the telemetry says now."""
        truth = truth or self._state()
        commander = self.commander
        return telemetry.Snapshot(
            time_boot_ms=int((now_s - self._born_s) * 1e3),
            custom_mode=commander.mode.custom_mode,
            armed=commander.armed,
            failsafe=commander.failsafe,
            landed=commander.landed,
            position_valid=self.estimator.valid(now_s),
            frame=self.estimator.frame,
            position=tuple(truth.position),
            velocity=tuple(truth.velocity),
            quaternion_xyzw=tuple(truth.quaternion_xyzw),
            angular_velocity_flu=tuple(getattr(truth, "angular_velocity_body", (0.0, 0.0, 0.0))),
            thrust_fraction=float(truth.thrust_n) / self._max_thrust_n,
            battery_v=self.battery.voltage(now_s - self._born_s),
            target=self._local_target if commander.mode.main == 6 else None,
        )

    def close(self) -> None:
        """Close the socket (the link is gone); the vehicle and its failsafes run on."""
        self.close_socket()

    # --- asyncio.DatagramProtocol ------------------------------------------------------------

    def error_received(self, exc: Exception) -> None:
        logger.debug("%s: socket error %s", self.name, exc)

    def datagram_received(self, data: bytes, addr: Any) -> None:
        """Handle one datagram; never raises."""
        stats = self.stats
        stats.datagrams_in += 1
        stats.bytes_in += len(data)
        try:
            now = self._clock()
            messages, rejected = self.codec.decode(data)
            if not data:
                rejected.append(Rejected("empty", 0))
            for piece in rejected:
                self._ignore(piece.reason)
            for message in messages:
                kind = message.get_type()
                if kind in self.drop:
                    stats.dropped_by_drill[kind] += 1
                    continue
                self._peer = stats.last_peer = addr
                stats.messages[kind] += 1
                handler = self._handlers.get(kind)
                if handler is None:
                    continue
                try:
                    handler(message, now)
                except _UnusableError as exc:
                    self._ignore(str(exc))
        except Exception:
            stats.internal_errors += 1
            logger.exception("%s: error handling %s from %s", self.name, data.hex(), addr)

    # --- handlers ----------------------------------------------------------------------------

    def _for_me(self, message: Any) -> bool:
        if message.target_system in (0, self.system_id):
            return True
        self.stats.for_others += 1
        return False

    def _on_command(self, message: Any, now: float) -> None:
        if not self._for_me(message):
            return
        command = int(message.command)
        params = [float(getattr(message, f"param{i}")) for i in range(1, 5)]
        outcome = self._command(command, params, now)
        name = mavlink.enums["MAV_CMD"].get(command)
        label = name.name.removeprefix("MAV_CMD_") if name is not None else str(command)
        self.stats.commands[f"{label}:{outcome.result}"] += 1
        self._send(
            mavlink.MAVLink_command_ack_message(
                command, outcome.result, 0, 0, message.get_srcSystem(), message.get_srcComponent()
            )
        )
        if outcome.text:
            self._say(outcome.text)

    def _command(self, command: int, p: list[float], now: float) -> CommandResult:
        commander = self.commander
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            return commander.set_mode(now, p[0], p[1], p[2])
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return commander.arm_disarm(now, p[0], p[1])
        if command == mavlink.MAV_CMD_NAV_LAND:
            return commander.land_now(now)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return CommandResult(DENIED, "takeoff denied: no global position")
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            known = math.isfinite(p[0]) and self.streams.set_interval(int(p[0]), p[1])
            return CommandResult(ACCEPTED if known else DENIED)
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            wanted = int(p[0]) if math.isfinite(p[0]) else -1
            message = telemetry.build(wanted, self.snapshot(now))
            if message is None:
                return CommandResult(DENIED)
            self._send(message)
            return CommandResult(ACCEPTED)
        return CommandResult(UNSUPPORTED)

    def _on_setpoint(self, message: Any, now: float) -> None:
        if not self._for_me(message):
            return
        if message.coordinate_frame != FRAME_LOCAL_NED:
            self.stats.refused["frame"] += 1
            return
        mask = int(message.type_mask)
        groups = []
        for bits, names in zip(
            _IGNORE_BITS, (("x", "y", "z"), ("vx", "vy", "vz"), ("afx", "afy", "afz")), strict=True
        ):
            values = [
                float(getattr(message, n))
                for n, bit in zip(names, bits, strict=True)
                if not mask & bit
            ]
            groups.append(tuple(values) if len(values) == 3 else None)
        position, velocity, acceleration = groups
        if position is None and velocity is None and acceleration is None:
            self.stats.refused["no_fields"] += 1
            return
        if mask & FORCE_SET and acceleration is not None:
            self.stats.refused["force"] += 1
            return
        yaw = None if mask & YAW_IGNORE else float(message.yaw)
        yaw_rate = None if mask & YAW_RATE_IGNORE else float(message.yaw_rate)
        used = [v for g in groups if g is not None for v in g]
        used += [v for v in (yaw, yaw_rate) if v is not None]
        if not all(math.isfinite(v) for v in used):
            raise _UnusableError("non_finite")
        self.commander.setpoint(now, LocalSetpoint(position, velocity, acceleration, yaw, yaw_rate))
        zero = (0.0, 0.0, 0.0)
        self._local_target = (position or zero, velocity or zero, acceleration or zero, yaw or 0.0)

    def _fuse(self, now: float, position: Iterable[float], yaw: float | None, reset: int) -> None:
        truth = self._state()
        fused = self.estimator.fuse(
            now,
            tuple(position),
            yaw,
            tuple(truth.position),
            yaw_of(tuple(truth.quaternion_xyzw)),
            reset,
            int(self.params.value("EKF2_EV_CTRL")),
        )
        if not fused:
            self.stats.not_fused["ev_ctrl_or_non_finite"] += 1

    def _on_odometry(self, message: Any, now: float) -> None:
        if message.estimator_type == ESTIMATOR_TYPE_MOCAP:
            self.stats.not_fused["mocap_estimator"] += 1
            return
        if message.frame_id not in (FRAME_LOCAL_NED, FRAME_LOCAL_FRD):
            self.stats.not_fused["frame"] += 1
            return
        w, x, y, z = (float(v) for v in message.q)
        yaw = None
        if all(math.isfinite(v) for v in (w, x, y, z)):
            yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        self._fuse(now, (message.x, message.y, message.z), yaw, int(message.reset_counter))

    def _on_vision_position(self, message: Any, now: float) -> None:
        yaw = float(message.yaw)
        reset = int(message.reset_counter)
        self._fuse(
            now, (message.x, message.y, message.z), yaw if math.isfinite(yaw) else None, reset
        )

    def _on_param_read(self, message: Any, now: float) -> None:
        if not self._for_me(message):
            return
        name = _param_name(message.param_id)
        self._send_param(self.params.read(name, int(message.param_index)))

    def _on_param_list(self, message: Any, now: float) -> None:
        if self._for_me(message):
            for value in self.params.all():
                self._send_param(value)

    def _on_param_set(self, message: Any, now: float) -> None:
        if not self._for_me(message):
            return
        value = float(message.param_value)
        self._send_param(self.params.write(_param_name(message.param_id), value))

    def _on_timesync(self, message: Any, now: float) -> None:
        if message.tc1 == 0:
            self._send(mavlink.MAVLink_timesync_message(int(now * 1e9), message.ts1))

    # --- sending -----------------------------------------------------------------------------

    def _say(self, text: str) -> None:
        """A STATUSTEXT to the client, and the words to :attr:`on_text` (the host's log)."""
        self._send(mavlink.MAVLink_statustext_message(SEVERITY_WARNING, text.encode()[:50]))
        if self.on_text is not None:
            self.on_text(text)

    def _send_param(self, value: Any) -> None:
        if value is not None:
            self._send(
                mavlink.MAVLink_param_value_message(
                    value.name.encode(), value.wire_value, value.kind, value.count, value.index
                )
            )

    def _send(self, message: Any) -> None:
        transport, peer = self._transport, self._peer
        if transport is None or transport.is_closing() or peer is None:
            return
        datagram = self.codec.encode(message)
        transport.sendto(datagram, peer)
        self.stats.datagrams_out += 1
        self.stats.bytes_out += len(datagram)

    def _ignore(self, reason: str) -> None:
        self.stats.ignored += 1
        self.stats.ignored_by_reason[reason] += 1


def _param_name(raw: Any) -> str:
    text = raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\0", 1)[0][:MAX_PARAM_ID]


def _true_state(truth: VehicleState) -> TrueState:
    p = tuple(float(v) for v in truth.position)
    v = tuple(float(c) for c in truth.velocity)
    return TrueState(p, v, yaw_of(tuple(float(c) for c in truth.quaternion_xyzw)))  # type: ignore[arg-type]
