"""One PX4 vehicle over pymavlink: its link, its threads, its offboard stream and commands.

Threads touching a :class:`MavlinkVehicle`:

* the **caller** (the station's asyncio loop): ``send_setpoint``, ``send_pose``, ``takeoff``,
  ``land``, ``disarm``, ``reset_estimator``, ``emergency_stop`` only put mail in the
  :class:`~drivers.mailbox.Mailbox` (setpoints and poses latest-wins, the rest queued, the
  emergency stop ahead of all); ``status`` reads an immutable telemetry snapshot.
* the **receiver** (``mav-<name>-rx``): reads the link, keeps the messages of this vehicle's
  system and component, folds them into the snapshot, feeds the link watchdog, answers
  waiters for COMMAND_ACK and PARAM_VALUE, and notices the vehicle leaving OFFBOARD or
  disarming in the air (a *fault*: the station lands on it).
* the **worker** (``mav-<name>``): sends the mail, the GCS heartbeat at 1 Hz, and keeps the
  offboard stream alive at ``stream_rate_hz`` when the station sends no setpoint of its own:
  the take-off or landing ramp, else a hold where the vehicle is. It does so only while the
  station keeps calling it (mocap forwarded within ``station_silence_s``): a station whose loop
  hangs lets the vehicle's offboard-loss failsafe take over rather than hide behind a thread.
* ``open``, ``enter_offboard``, ``arm_motors`` and ``close`` block; they run in threads of
  their own (the fleet's).

The link is LOST after ``stale_after_s`` without any message from the vehicle; it latches, the
worker stops (no more heartbeats or setpoints: the vehicle's failsafe lands it).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from drivers.base import DriverError
from drivers.mailbox import URGENT, Mailbox
from drivers.mavlink.frames import enu_to_ned, euler_of, yaw_ned_to_enu
from drivers.mavlink.messages import (
    FORCE_DISARM,
    PX4_OFFBOARD,
    Target,
    command_message,
    gcs_heartbeat,
    mavlink,
    odometry_message,
    param_value,
    px4_mode,
    result_words,
    set_mode_params,
    setpoint_message,
    vision_position_message,
)
from drivers.mavlink.setup import (
    SetupError,
    check_parameters,
    read_parameters,
    request_telemetry,
)
from drivers.mavlink.telemetry import EstimateSettling, Telemetry, fold
from drivers.staleness import StalenessWatchdog
from groundstation.mission.links import MavlinkAddress
from groundstation.trajectories import Line
from groundstation.types import LinkState, Pose, Setpoint, VehicleStatus, vector
from groundstation.vehicles import VehicleProfile

logger = logging.getLogger(__name__)

_SETPOINT, _POSE = "setpoint", "pose"
_KILL, _DISARM, _RESET = ("kill",), ("disarm",), ("reset",)
_RECEIVE_POLL_S = 0.05
_HEARTBEAT_PERIOD_S = 1.0
_WORDS_WAIT_S = 0.2
_KILL_REPEATS = 3
HEARTBEAT_GRACE_S = 0.5
ATTEMPTS = 3
RETRY_S = 0.5
"""After an ACCEPTED, heartbeats this much later must show the change (s)."""
LAND_HEIGHT_M = 0.0
"""Where the landing ramp ends (world z, m): the floor."""


@dataclass(frozen=True, slots=True)
class LinkSettings:
    """How each vehicle's link is set up and watched.

    Attributes:
        gcs_system_id, gcs_component_id: the station's MAVLink ids.
        mocap_message: ``odometry`` or ``vision_position_estimate``.
        mocap_rate_hz: poses forwarded per second at most; None: all.
        stale_after_s: silence after which the link is LOST (s).
        ack_timeout_s: longest wait for a COMMAND_ACK or PARAM_VALUE (s); PX4 answers in
            milliseconds, the margin is for a loaded link or machine.
        stream_rate_hz: rate of the driver's own setpoints (ramps, holds) (Hz).
        station_silence_s: the worker streams only while the station called within this (s).
        stream_before_offboard_s: setpoints streamed before OFFBOARD is asked for (s).
    """

    gcs_system_id: int = 255
    gcs_component_id: int = 190
    mocap_message: str = "odometry"
    mocap_rate_hz: float | None = None
    stale_after_s: float = 0.5
    ack_timeout_s: float = 3.0
    stream_rate_hz: float = 50.0
    station_silence_s: float = 0.5
    stream_before_offboard_s: float = 1.5


def open_connection(address: MavlinkAddress, baud: int | None, settings: LinkSettings) -> Any:
    """A pymavlink connection (``mavutil.mavlink_connection``), MAVLink 2, common dialect."""
    from pymavlink import mavutil

    mavutil.set_dialect("common")
    return mavutil.mavlink_connection(
        address.pymavlink_device(),
        baud=baud or 115200,
        source_system=settings.gcs_system_id,
        source_component=settings.gcs_component_id,
        autoreconnect=False,
    )


class MavlinkVehicle:
    """One vehicle's link, opened by :meth:`open` and closed by :meth:`close`.

    Args:
        name: the station's name for it (cf1, cf2).
        address: its connection string, parsed.
        baud: the serial rate (serial links only).
        target: its system and component ids.
        profile: its maximum thrust (ATTITUDE_TARGET's fraction → newtons).
        settings: link options.
        connect: opens the pymavlink connection (injectable for tests).
        clock: monotonic time (s).
    """

    def __init__(
        self,
        name: str,
        address: MavlinkAddress,
        baud: int | None,
        target: Target,
        profile: VehicleProfile,
        settings: LinkSettings,
        connect: Callable[[MavlinkAddress, int | None, LinkSettings], Any] = open_connection,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.name = name
        self.address = address
        self.target = target
        self._baud = baud
        self._profile = profile
        self._settings = settings
        self._connect = connect
        self._clock = clock
        self._conn: Any = None
        self._send_lock = threading.Lock()
        self._mailbox = Mailbox((_SETPOINT, _POSE))
        self._watchdog = StalenessWatchdog(settings.stale_after_s, clock)
        self._settling = EstimateSettling(clock)
        self.telemetry = Telemetry()
        self._link = LinkState.CLOSED
        self._state_lock = threading.Lock()
        self._closing = False
        self._estopped = False
        self._receiver: threading.Thread | None = None
        self._worker: threading.Thread | None = None
        self._acks: dict[int, tuple[threading.Event, list[int]]] = {}
        self._params: dict[str, tuple[threading.Event, list[float]]] = {}
        self._texts: list[tuple[float, str]] = []
        self._opened_s = clock()
        self.fault = ""
        """A refusal or a mode the vehicle left on its own (latched; empty while none)."""
        self.lost_reason = ""
        self.warnings: tuple[str, ...] = ()
        """Doubts about its parameters found at connect."""
        self._expect_offboard: float | None = None
        """From when on the heartbeats must say OFFBOARD (None: not expected)."""
        self._expect_armed: float | None = None
        self._took_off = False
        self._arming: bool | None = None
        """What the last COMPONENT_ARM_DISARM sent asked for (None: none pending)."""
        self._reset_counter = 0
        self._forwarded_ned: tuple[float, float, float] | None = None
        self._last_pose_s = -math.inf
        self._station_s = -math.inf
        self._ramp: tuple[Line, float] | None = None
        self._last_sent_s = -math.inf
        self._stream_since_s: float | None = None
        self._loss = (0, 0)
        self._others = ""
        self._held: Setpoint | None = None
        self._quality = 1.0
        self.counts = {"setpoints": 0, "poses": 0, "send_errors": 0}

    # --- lifecycle (blocking; call from a thread) ---------------------------------------------

    def open(self, deadline_s: float) -> None:
        """Connect, wait for the vehicle's heartbeat, ask for telemetry, check parameters.

        Raises:
            DriverError: one line naming the vehicle, its address and what failed.
        """
        try:
            self._conn = self._connect(self.address, self._baud, self._settings)
        except Exception as exc:  # pymavlink raises OSError, SerialException, ...
            raise self._error(f"cannot open: {type(exc).__name__}: {exc}") from None
        self._receiver = threading.Thread(
            target=self._receive, name=f"mav-{self.name}-rx", daemon=True
        )
        self._receiver.start()
        try:
            self._wait_heartbeat(deadline_s)
            request_telemetry(lambda command, params: self._request(command, params, deadline_s))
            verdict = check_parameters(read_parameters(lambda n: self._read_param(n, deadline_s)))
        except SetupError as exc:
            self._abandon()
            raise self._error(str(exc)) from None
        except DriverError:
            self._abandon()
            raise
        if verdict.refusals:
            self._abandon()
            raise self._error("unsafe parameters: " + "; ".join(verdict.refusals))
        self.warnings = verdict.warnings
        for words in verdict.warnings:
            logger.warning("%s (%s): %s", self.name, self.address, words)
        with self._state_lock:
            self._link = LinkState.CONNECTED
        self._watchdog.arm()
        self._station_s = self._clock()
        self._worker = threading.Thread(target=self._run, name=f"mav-{self.name}", daemon=True)
        self._worker.start()

    def close(self) -> None:
        """Stop the threads and close the link; idempotent."""
        self._closing = True
        self._mailbox.close()
        for thread in (self._worker, self._receiver):
            if thread is not None and thread is not threading.current_thread():
                thread.join(timeout=2.0)
        conn, self._conn = self._conn, None
        if conn is not None:
            try:
                conn.close()
            except Exception:
                logger.exception("%s: closing the link failed", self.name)
        with self._state_lock:
            self._link = LinkState.CLOSED

    def _abandon(self) -> None:
        self.close()

    def _error(self, what: str) -> DriverError:
        return DriverError(f"{self.name} ({self.address}): {what}")

    def _wait_heartbeat(self, deadline_s: float) -> None:
        """Send heartbeats until the vehicle's comes (it may learn the station's address)."""
        while self.telemetry.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            if self._clock() >= deadline_s:
                heard = f"; heard only {self._others}" if self._others else ""
                raise self._error(
                    f"no heartbeat from system {self.target.system} component "
                    f"{self.target.component}{heard}"
                )
            self._send(gcs_heartbeat())
            time.sleep(0.05)
        if self.telemetry.autopilot != mavlink.MAV_AUTOPILOT_PX4:
            name = mavlink.enums["MAV_AUTOPILOT"][self.telemetry.autopilot].name
            raise self._error(f"its autopilot is {name}: this driver flies PX4")

    # --- requests with acknowledgements ----------------------------------------------------

    def _request(
        self, command: int, params: tuple[float, ...], deadline_s: float
    ) -> tuple[int, str]:
        """Send a COMMAND_LONG, wait for its ACK (``ack_timeout_s``, not past the deadline).

        Returns:
            The result and the vehicle's words (its STATUSTEXT right after a refusal).

        Raises:
            DriverError: no ACK in time.
        """
        event = threading.Event()
        holder: list[int] = []
        sent_s = self._clock()
        with self._state_lock:
            self._acks[command] = (event, holder)
        self._send(command_message(self.target, command, *params))
        wait = min(self._settings.ack_timeout_s, max(0.0, deadline_s - sent_s))
        if not event.wait(wait):
            name = mavlink.enums["MAV_CMD"][command].name.removeprefix("MAV_CMD_")
            raise self._error(f"no acknowledgement of {name} within {wait:.1f} s")
        result = holder[0]
        words = ""
        if result != mavlink.MAV_RESULT_ACCEPTED:
            words = self._words_since(sent_s)
        return result, words

    def _words_since(self, since_s: float) -> str:
        end = self._clock() + _WORDS_WAIT_S
        while True:
            texts = [text for when, text in self._texts if when >= since_s]
            if texts or self._clock() >= end:
                return texts[-1] if texts else ""
            time.sleep(0.01)

    def _read_param(self, name: str, deadline_s: float) -> float | None:
        event = threading.Event()
        holder: list[float] = []
        with self._state_lock:
            self._params[name] = (event, holder)
        for _ in range(3):
            self._send(
                mavlink.MAVLink_param_request_read_message(
                    self.target.system, self.target.component, name.encode(), -1
                )
            )
            wait = min(self._settings.ack_timeout_s / 2, max(0.0, deadline_s - self._clock()))
            if event.wait(wait):
                return holder[0]
        return None

    # --- the arming sequence (the fleet's thread) -------------------------------------------

    def enter_offboard(self, deadline_s: float) -> bool:
        """Ask for OFFBOARD once the stream has run; False (with :attr:`fault`) if refused.

        An ACCEPTED is then checked against the heartbeats (:meth:`_watch_mode`).
        """
        need = self._settings.stream_before_offboard_s
        while not self._estopped and self.fault == "":
            since = self._stream_since_s
            if since is not None and self._clock() - since >= need:
                break
            if self._clock() >= deadline_s or self._link is not LinkState.CONNECTED:
                return self._refused("OFFBOARD not asked for: no setpoint stream (no position)")
            time.sleep(0.02)
        if not self._command(mavlink.MAV_CMD_DO_SET_MODE, set_mode_params(*PX4_OFFBOARD),
                             "OFFBOARD", deadline_s):  # fmt: skip
            return False
        self._expect_offboard = self._clock() + HEARTBEAT_GRACE_S
        return True

    def arm_motors(self, deadline_s: float) -> bool:
        """Arm; False (with :attr:`fault`) if refused; then checked against the heartbeats."""
        self._arming = True
        if not self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0), "arming",
                             deadline_s):  # fmt: skip
            return False
        self._expect_armed = self._clock() + HEARTBEAT_GRACE_S
        return True

    def _command(
        self, command: int, params: tuple[float, ...], what: str, deadline_s: float
    ) -> bool:
        """Send a command until ACCEPTED: a TEMPORARILY_REJECTED is tried again after
        ``RETRY_S`` (the vehicle may need a moment more of stream or estimate), up to
        ``ATTEMPTS`` times within the deadline; any other refusal is final."""
        for attempt in range(1, ATTEMPTS + 1):
            if self._estopped or self.fault:
                return False
            try:
                result, words = self._request(command, params, deadline_s)
            except DriverError as exc:
                return self._refused(str(exc).split(": ", 1)[-1])
            if result == mavlink.MAV_RESULT_ACCEPTED:
                return True
            again = result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and attempt < ATTEMPTS
            if not again or self._clock() + RETRY_S >= deadline_s:
                why = f" ({words})" if words else ""
                return self._refused(f"{what} refused by the vehicle: {result_words(result)}{why}")
            time.sleep(RETRY_S)
        return False

    def _refused(self, words: str) -> bool:
        with self._state_lock:
            self.fault = self.fault or words
        logger.warning("%s (%s): %s", self.name, self.address, words)
        return False

    # --- commands (caller's thread; never block) -------------------------------------------

    def reset_estimator(self) -> None:
        """Tell the vehicle's estimator the vision source restarted (ODOMETRY reset counter)."""
        self._settling.reset()
        self._queue(_RESET)

    def takeoff(self, height_m: float, duration_s: float) -> None:
        self._queue(("ramp", float(height_m), float(duration_s)))

    def land(self, duration_s: float) -> None:
        self._queue(("ramp", LAND_HEIGHT_M, float(duration_s)))

    def disarm(self) -> None:
        self._expect_offboard = self._expect_armed = None
        self._queue(_DISARM)

    def send_setpoint(self, setpoint: Setpoint) -> None:
        if not self._estopped:
            self._station_s = self._clock()
            self._mailbox.put_latest(_SETPOINT, setpoint)

    def send_pose(self, pose: Pose, time_s: float) -> None:
        """Latest-wins; at most ``mocap_rate_hz`` poses a second (by the frames' time)."""
        self._station_s = self._clock()
        rate = self._settings.mocap_rate_hz
        if self._estopped or (rate is not None and time_s - self._last_pose_s < 0.999 / rate):
            return
        self._last_pose_s = time_s
        self._mailbox.put_latest(_POSE, pose)

    def emergency_stop(self) -> None:
        """Forced disarm, ahead of everything queued; later mail is dropped."""
        self._estopped = True
        self._expect_offboard = self._expect_armed = None
        self._mailbox.put_urgent(_KILL)

    def _queue(self, command: tuple[Any, ...]) -> None:
        if not self._estopped:
            self._mailbox.put(command, discard=(_SETPOINT,))

    # --- status (caller's thread; cheap) ---------------------------------------------------

    def status(self) -> VehicleStatus:
        self._check_stale()
        link, t = self._link, self.telemetry
        connected = link is LinkState.CONNECTED
        return VehicleStatus(
            armed=t.armed,
            flying=t.in_air,
            battery_v=t.battery_v,
            link_quality=self._quality if connected else 0.0,
            thrust_n=t.thrust_fraction * self._profile.max_thrust_n if connected else math.nan,
            link=link,
            estimator_ready=self._settling.settled,
            extra={
                "telemetry_age_s": self._watchdog.age_s(),
                "setpoints_sent": float(self.counts["setpoints"]),
                "poses_sent": float(self.counts["poses"]),
                "setpoints_overwritten": float(self._mailbox.overwritten),
                "mail_dropped": float(self._mailbox.dropped),
                "send_errors": float(self.counts["send_errors"]),
            },
            mode=t.mode,
            fault=self.fault,
        )

    def _check_stale(self) -> None:
        if self._link is LinkState.CONNECTED and self._watchdog.stale():
            self._lose(f"no message for more than {self._watchdog.timeout_s:.2f} s")

    def _lose(self, reason: str) -> None:
        with self._state_lock:
            lost_now = self._link is LinkState.CONNECTED
            if lost_now:
                self._link = LinkState.LOST
                self.lost_reason = reason
        if lost_now:
            logger.warning("%s (%s): link lost: %s", self.name, self.address, reason)
        self._mailbox.close()

    # --- the receiver ------------------------------------------------------------------------

    def _receive(self) -> None:
        while not self._closing:
            conn = self._conn
            if conn is None:
                return
            try:
                message = conn.recv_match(blocking=True, timeout=_RECEIVE_POLL_S)
            except Exception as exc:  # a closed socket, a serial port unplugged
                if not self._closing:
                    self._lose(f"{type(exc).__name__}: {exc}")
                return
            if message is None or message.get_type() == "BAD_DATA":
                continue
            if (message.get_srcSystem(), message.get_srcComponent()) != (
                self.target.system,
                self.target.component,
            ):
                self._note_other(message)
                continue
            self._on_message(message)

    def _note_other(self, message: Any) -> None:
        if message.get_type() == "HEARTBEAT" and message.get_srcSystem() != 255:
            self._others = (
                f"system {message.get_srcSystem()} component {message.get_srcComponent()}"
            )

    def _on_message(self, message: Any) -> None:
        now = self._clock()
        self._watchdog.feed()
        kind = message.get_type()
        before = self.telemetry
        self.telemetry = after = fold(before, message)
        if kind == "COMMAND_ACK":
            # An ACCEPTED is the vehicle's word for it, before the next heartbeat (1 Hz).
            accepted = message.result == mavlink.MAV_RESULT_ACCEPTED
            if message.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                arming, self._arming = self._arming, None
                if arming is not None and accepted:
                    self.telemetry = after = replace(after, armed=arming)
            elif message.command == mavlink.MAV_CMD_DO_SET_MODE and accepted:
                main, sub = PX4_OFFBOARD  # the only mode this driver asks for
                self.telemetry = after = replace(after, custom_mode=main << 16 | sub << 24)
            with self._state_lock:
                waiter = self._acks.pop(int(message.command), None)
            if waiter is not None:
                waiter[1].append(int(message.result))
                waiter[0].set()
        elif kind == "PARAM_VALUE":
            name = message.param_id
            name = name.decode() if isinstance(name, bytes) else str(name)
            with self._state_lock:
                waiter_p = self._params.pop(name.rstrip("\0"), None)
            if waiter_p is not None:
                waiter_p[1].append(param_value(message.param_value, message.param_type))
                waiter_p[0].set()
        elif kind == "STATUSTEXT":
            self._texts = [*self._texts[-9:], (now, after.status_text)]
        elif kind == "LOCAL_POSITION_NED":
            self._settling.feed(after.position_ned, self._forwarded_ned, after.position_valid)
        elif kind == "HEARTBEAT":
            self._watch_mode(after)
        self._update_quality()

    def _watch_mode(self, t: Telemetry) -> None:
        """After OFFBOARD and arming were accepted, the heartbeats must say so (from
        ``HEARTBEAT_GRACE_S`` after the ACK on); a vehicle that then leaves OFFBOARD, or
        disarms in the air, on its own is a fault too."""
        now = self._clock()
        offboard, armed = self._expect_offboard, self._expect_armed
        if offboard is not None and px4_mode(t.custom_mode) != PX4_OFFBOARD and now >= offboard:
            self._expect_offboard = None
            why = f" ({t.status_text})" if t.status_text else ""
            self._refused(f"not in OFFBOARD but in {t.mode}, not asked for{why}")
        if armed is not None and not t.armed and now >= armed:
            self._expect_armed = None
            if t.in_air or not self._took_off:
                self._refused("not armed, not asked to disarm")
        if t.armed and t.in_air:
            self._took_off = True

    def _update_quality(self) -> None:
        conn = self._conn
        if conn is None:
            return
        loss, count = conn.mav_loss, conn.mav_count
        last_loss, last_count = self._loss
        window = (count - last_count) + (loss - last_loss)
        if window >= 100:
            self._quality = 1.0 - (loss - last_loss) / window
            self._loss = (loss, count)

    # --- the worker --------------------------------------------------------------------------

    def _run(self) -> None:
        period = 1.0 / self._settings.stream_rate_hz
        next_heartbeat = next_stream = self._clock()
        while True:
            wait = max(0.0, min(next_heartbeat, next_stream) - self._clock())
            mail = self._mailbox.take(min(wait, _RECEIVE_POLL_S))
            self._check_stale()
            if mail is None and self._mailbox.closed:
                return
            try:
                if mail is not None:
                    self._deliver(mail.kind, mail.value)
                now = self._clock()
                if now < min(next_heartbeat, next_stream):
                    continue
                if now - self._station_s > self._settings.station_silence_s or self._estopped:
                    self._stream_since_s = None  # the station is silent: so are we
                    next_heartbeat = next_stream = now + period
                    continue
                if now >= next_heartbeat:
                    self._send(gcs_heartbeat())
                    next_heartbeat = max(next_heartbeat + _HEARTBEAT_PERIOD_S, now)
                if now >= next_stream:
                    if now - self._last_sent_s >= period:  # the station's own come faster
                        self._stream(now)
                    next_stream = max(next_stream + period, now)
            except Exception:
                self.counts["send_errors"] += 1
                logger.exception("%s: sending failed", self.name)

    def _deliver(self, kind: object, value: Any) -> None:
        if kind == URGENT:
            self._arming = False
            for _ in range(_KILL_REPEATS):
                self._send(
                    command_message(
                        self.target, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_DISARM
                    )
                )
        elif kind == _SETPOINT:
            self._ramp = None
            self._send_setpoint(value)
        elif kind == _POSE:
            self._send_pose(value)
        elif value == _RESET:
            self._reset_counter += 1
        elif value == _DISARM:
            self._arming = False
            self._send(command_message(self.target, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0))
        elif value[0] == "ramp":
            self._start_ramp(value[1], value[2])

    def _start_ramp(self, height_m: float, duration_s: float) -> None:
        here = self._here()
        if here is None:
            self.counts["send_errors"] += 1
            return
        start, yaw = here
        end = vector((start.position[0], start.position[1], height_m))
        line = Line(vector(start.position), end, duration_s, "min_jerk", yaw)
        self._ramp = (line, self._clock())

    def _here(self) -> tuple[Setpoint, float] | None:
        """A setpoint where the vehicle's own estimate puts it, level, and its heading."""
        t = self.telemetry
        position = t.position_enu()
        if position is None or t.quaternion_wxyz is None:
            return None
        yaw = yaw_ned_to_enu(euler_of(t.quaternion_wxyz)[2])
        return Setpoint(vector(position), yaw_rad=yaw), yaw

    def _stream(self, now: float) -> None:
        """The driver's own setpoint: the ramp's, else a hold where the vehicle is."""
        if self._ramp is not None:
            line, start_s = self._ramp
            sample = line.sample(now - start_s)
            setpoint = Setpoint(
                sample.position, sample.velocity, sample.acceleration, sample.yaw_rad
            )
        else:
            here = self._here()
            if here is None:
                return
            setpoint = self._held or here[0]
        self._send_setpoint(setpoint, station=False)

    def _send_setpoint(self, setpoint: Setpoint, station: bool = True) -> None:
        now = self._clock()
        message = setpoint_message(setpoint, self.target, int((now - self._opened_s) * 1e3))
        if message is None:
            self.counts["send_errors"] += 1
            return
        self._send(message)
        self.counts["setpoints"] += 1
        self._last_sent_s = now
        if self._stream_since_s is None:
            self._stream_since_s = now
        if station or self._ramp is not None:
            self._held = Setpoint(setpoint.position, yaw_rad=setpoint.yaw_rad)

    def _send_pose(self, pose: Pose) -> None:
        time_usec = int((self._clock() - self._opened_s) * 1e6)
        if self._settings.mocap_message == "vision_position_estimate":
            message = vision_position_message(pose, time_usec, self._reset_counter)
        else:
            message = odometry_message(pose, time_usec, self._reset_counter)
        self._send(message)
        self.counts["poses"] += 1
        self._forwarded_ned = enu_to_ned(pose.position)

    def _send(self, message: Any) -> None:
        conn = self._conn
        if conn is None:
            return
        with self._send_lock:
            conn.mav.send(message)
