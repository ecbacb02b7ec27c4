"""One Crazyflie over cflib: its link, its setup, its sender thread and its telemetry.

Threads touching a :class:`CrazyflieVehicle`:

* the **caller** (the station's asyncio loop): ``send_*``, ``reset_estimator``, ``arm``,
  ``takeoff``, ``land``, ``emergency_stop`` only put mail in the
  :class:`~drivers.mailbox.Mailbox`; ``status`` reads the latest telemetry
  snapshot. None of them does I/O or waits.
* the **worker** (one per vehicle, ``cf-<name>``): takes mail and calls cflib's ``send_*``,
  which on a radio link blocks until the radio thread takes the packet (up to 2 s).
* **cflib's threads**: log data, link statistics and link-loss callbacks; they replace the
  immutable telemetry snapshot or mark the link lost.
* ``open`` and ``close`` block and run in a thread of their own (``asyncio.to_thread``).

Link loss is latched: cflib's ``connection_lost``/``disconnected`` callbacks, or no log packet
for longer than ``stale_after_s`` (checked by ``status`` and by the worker), make the link
LOST; the worker then stops and later commands are dropped.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivers.base import DriverError
from drivers.crazyflie.cflib_output import first_line
from drivers.crazyflie.sender import (
    ARM,
    DISARM,
    ESTOP,
    RESET_ESTIMATOR,
    land_command,
    send_command,
    send_pose,
    send_setpoint,
    takeoff_command,
)
from drivers.crazyflie.setup import (
    MASS_THRUST_PARAM,
    POSITION_VARIANCES,
    SUPERVISOR_INFO,
    THRUST_COMMAND,
    VBAT,
    SetupError,
    read_float,
    status_log_config,
    wanted_parameters,
    write_parameters,
)
from drivers.crazyflie.telemetry import (
    EstimatorSettling,
    SupervisorInfo,
    newtons_per_thrust_unit,
    thrust_newtons,
)
from drivers.mailbox import Mailbox
from drivers.staleness import StalenessWatchdog
from groundstation.types import LinkState, Pose, Setpoint, VehicleStatus
from groundstation.vehicles import VehicleProfile

logger = logging.getLogger(__name__)

_SETPOINT = "setpoint"
_POSE = "pose"
_WORKER_POLL_S = 0.05
_DISCONNECTED = "link lost: disconnected"


@dataclass(frozen=True, slots=True)
class LinkSettings:
    """How each vehicle's link is set up and watched.

    Attributes:
        toc_cache_dir: where cflib keeps TOCs between connects; None: no cache.
        log_period_s: period of the status log block (s; 0.01–2.54).
        stale_after_s: silence after which the link counts as lost (s).
        send_orientation: forward mocap as extpose (position and attitude); False: extpos.
        extra_params: further parameters to set after connecting, by full name.
    """

    toc_cache_dir: Path | None = None
    log_period_s: float = 0.05
    stale_after_s: float = 0.4
    send_orientation: bool = True
    extra_params: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not 0.01 <= self.log_period_s <= 2.54:
            raise ValueError(f"log period must be 0.01–2.54 s, got {self.log_period_s}")
        if not self.stale_after_s > self.log_period_s:
            raise ValueError("stale_after_s must exceed the log period")


@dataclass(frozen=True, slots=True)
class _Telemetry:
    """The latest status log sample (replaced whole by cflib's log thread)."""

    battery_v: float = math.nan
    info: SupervisorInfo = field(default_factory=SupervisorInfo)
    thrust_n: float = math.nan


class CrazyflieVehicle:
    """One vehicle's link, opened by :meth:`open` and closed by :meth:`close`.

    Args:
        name: the station's name for it (cf1, cf2).
        uri: cflib link URI (``radio://0/80/2M/E7E7E7E701``, ``udp://127.0.0.1:19850``).
        profile: mass (set on board) and maximum thrust (for the thrust conversion).
        settings: link options.
        factory: builds the cflib ``Crazyflie`` (keyword ``rw_cache``); injectable for tests.
        clock: monotonic time source (s).
    """

    def __init__(
        self,
        name: str,
        uri: str,
        profile: VehicleProfile,
        settings: LinkSettings,
        factory: Callable[..., Any],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.name = name
        self.uri = uri
        self.profile = profile
        self._settings = settings
        self._factory = factory
        self._clock = clock
        self._cf: Any = None
        self._mailbox = Mailbox((_SETPOINT, _POSE))
        self._worker: threading.Thread | None = None
        self._watchdog = StalenessWatchdog(settings.stale_after_s, clock)
        self._settling = EstimatorSettling(clock)
        self._telemetry = _Telemetry()
        self._link = LinkState.CLOSED
        self._state_lock = threading.Lock()
        self.lost_reason = ""
        """Why the link was declared lost (empty while it was not)."""
        self._closing = False
        self._estopped = False
        self._ready = threading.Event()
        self._down = threading.Event()
        self._failure = ""
        self._radio_quality: float | None = None
        self._latency_ms = math.nan
        self._newtons_per_unit = newtons_per_thrust_unit(None, profile.max_thrust_n)
        self.send_errors = 0

    # --- lifecycle (blocking; call from a thread) ---------------------------------------------

    def open(self, deadline_s: float) -> None:
        """Connect, set the parameters, start telemetry and the worker, by ``deadline_s``.

        Raises:
            DriverError: one line naming the vehicle, its URI and what failed.
        """
        try:
            self._open_link(deadline_s)
            self._set_params(deadline_s)
            self._start_telemetry(deadline_s)
        except (DriverError, SetupError) as exc:
            self._abandon()
            raise self._error(self._failure or str(exc)) from None
        except Exception as exc:  # cflib raises bare Exceptions for link and USB problems
            self._abandon()
            raise self._error(f"{type(exc).__name__}: {first_line(str(exc))}") from exc
        with self._state_lock:
            self._link = LinkState.CONNECTED
        if self._down.is_set():  # went down between the last wait and now
            self._lose(self._failure or "link lost while connecting")
        self._worker = threading.Thread(target=self._run, name=f"cf-{self.name}", daemon=True)
        self._worker.start()

    def close(self) -> None:
        """Stop the worker and close the link; idempotent."""
        self._closing = True
        self._mailbox.close()
        if self._worker is not None and self._worker is not threading.current_thread():
            self._worker.join(timeout=3.0)
        cf, self._cf = self._cf, None
        if cf is not None:
            _close_quietly(cf, self.name)
        with self._state_lock:
            self._link = LinkState.CLOSED

    def _open_link(self, deadline_s: float) -> None:
        cache = self._settings.toc_cache_dir
        self._cf = cf = self._factory(rw_cache=None if cache is None else str(cache))
        cf.fully_connected.add_callback(lambda _uri: self._ready.set())
        cf.connection_failed.add_callback(self._on_failed)
        cf.connection_lost.add_callback(self._on_lost)
        cf.disconnected.add_callback(lambda _uri: self._on_lost(_uri, ""))
        cf.link_statistics.link_quality_updated.add_callback(self._on_quality)
        cf.link_statistics.latency_updated.add_callback(self._on_latency)
        cf.open_link(self.uri)
        if not self._wait(self._ready, deadline_s):
            raise SetupError("no answer (connection timed out)")
        _stop_latency_pings(cf)

    def _set_params(self, deadline_s: float) -> None:
        param = self._cf.param
        wanted = wanted_parameters(self.profile, param.toc, self._settings.extra_params)
        write_parameters(param, wanted, lambda event: self._wait(event, deadline_s))
        mass_thrust = read_float(param, MASS_THRUST_PARAM)
        self._newtons_per_unit = newtons_per_thrust_unit(mass_thrust, self.profile.max_thrust_n)

    def _start_telemetry(self, deadline_s: float) -> None:
        config = status_log_config(self._cf.log.toc, self._settings.log_period_s)
        first = threading.Event()
        config.data_received_cb.add_callback(lambda *_args: first.set())
        config.data_received_cb.add_callback(self._on_log)
        self._cf.log.add_config(config)
        config.start()
        if not self._wait(first, deadline_s):
            raise SetupError("no telemetry from the status log block")
        self._watchdog.arm()

    def _abandon(self) -> None:
        """Close a half-open link in the background: cflib's close waits up to 1 s for its
        receive thread, and the connect must fail within its timeout."""
        self._closing = True
        self._mailbox.close()
        cf, self._cf = self._cf, None
        if cf is not None:
            threading.Thread(
                target=_close_quietly,
                args=(cf, self.name),
                name=f"cf-{self.name}-close",
                daemon=True,
            ).start()

    def _wait(self, event: threading.Event, deadline_s: float) -> bool:
        """Wait for ``event`` until the deadline; False also as soon as the link went down."""
        while not event.is_set():
            remaining = deadline_s - self._clock()
            if remaining <= 0 or self._down.is_set() or self._closing:
                return event.is_set()
            event.wait(min(remaining, 0.02))
        return True

    def _error(self, what: str) -> DriverError:
        return DriverError(f"{self.name} ({self.uri}): {what}")

    # --- cflib callbacks (cflib's threads) ----------------------------------------------------

    def _on_failed(self, _uri: str, message: str) -> None:
        self._failure = f"connection failed: {first_line(message)}"
        self._down.set()

    def _on_lost(self, _uri: str, message: str) -> None:
        """cflib's ``disconnected`` (no message) or ``connection_lost`` (with its cause)."""
        if self._closing:
            return
        reason = f"link lost: {first_line(message)}" if message else _DISCONNECTED
        self._failure = self._failure or reason
        self._down.set()
        self._lose(reason)

    def _on_quality(self, percent: float) -> None:
        self._radio_quality = min(1.0, max(0.0, float(percent) / 100.0))

    def _on_latency(self, latency_ms: float) -> None:
        self._latency_ms = float(latency_ms)

    def _on_log(self, _timestamp: int, data: Mapping[str, float], _config: object) -> None:
        self._watchdog.feed()
        with self._state_lock:
            self._settling.feed([data[name] for name in POSITION_VARIANCES if name in data])
        old = self._telemetry
        thrust = data.get(THRUST_COMMAND)
        bits = data.get(SUPERVISOR_INFO)
        self._telemetry = _Telemetry(
            battery_v=float(data.get(VBAT, old.battery_v)),
            info=old.info if bits is None else SupervisorInfo.decode(int(bits)),
            thrust_n=(
                math.nan if thrust is None else thrust_newtons(thrust, self._newtons_per_unit)
            ),
        )

    def _lose(self, reason: str) -> None:
        with self._state_lock:
            lost_now = self._link is LinkState.CONNECTED
            if lost_now or self.lost_reason == _DISCONNECTED:
                self.lost_reason = reason  # cflib's connection_lost follows with the cause
            if lost_now:
                self._link = LinkState.LOST
        if lost_now:
            logger.warning("%s (%s): %s", self.name, self.uri, reason)
        self._mailbox.close()

    def _check_stale(self) -> None:
        if self._link is LinkState.CONNECTED and self._watchdog.stale():
            self._lose(f"no telemetry for more than {self._watchdog.timeout_s:.2f} s")

    # --- commands (caller's thread; never block) ----------------------------------------------

    def reset_estimator(self) -> None:
        """Restart the Kalman filter; ``estimator_ready`` is False until it settles again."""
        with self._state_lock:
            self._settling.reset()
        self._command(RESET_ESTIMATOR)

    def arm(self) -> None:
        """Ask the supervisor to arm the motors."""
        self._command(ARM)

    def disarm(self) -> None:
        """Ask the supervisor to disarm the motors (after landing)."""
        self._command(DISARM)

    def takeoff(self, height_m: float, duration_s: float) -> None:
        """High-level take-off to ``height_m`` (absolute) in ``duration_s``, keeping yaw."""
        self._command(takeoff_command(height_m, duration_s))

    def land(self, duration_s: float) -> None:
        """Hand over to the high-level commander and land (height 0) in ``duration_s``."""
        self._command(land_command(duration_s))

    def send_setpoint(self, setpoint: Setpoint) -> None:
        """Latest-wins: the worker sends the newest setpoint it has not sent yet."""
        if not self._estopped:
            self._mailbox.put_latest(_SETPOINT, setpoint)

    def send_pose(self, pose: Pose) -> None:
        """Latest-wins: the worker forwards the newest mocap pose to the onboard estimator."""
        if not self._estopped:
            self._mailbox.put_latest(_POSE, pose)

    def emergency_stop(self) -> None:
        """Motors off: ahead of everything queued; later setpoints and commands are dropped."""
        self._estopped = True
        self._mailbox.put_urgent(ESTOP)

    def _command(self, command: tuple[Any, ...]) -> None:
        if not self._estopped:
            self._mailbox.put(command, discard=(_SETPOINT,))

    # --- status (caller's thread; cheap) ------------------------------------------------------

    def status(self) -> VehicleStatus:
        """The latest telemetry, link state and link quality."""
        self._check_stale()
        link = self._link
        telemetry = self._telemetry
        info = telemetry.info
        connected = link is LinkState.CONNECTED
        if not connected:
            quality = 0.0
        else:
            quality = 1.0 if self._radio_quality is None else self._radio_quality
        return VehicleStatus(
            armed=info.is_armed,
            flying=info.is_flying,
            battery_v=telemetry.battery_v,
            link_quality=quality,
            thrust_n=telemetry.thrust_n if connected else math.nan,
            link=link,
            locked=info.is_locked,
            estimator_ready=self._settling.settled,
            extra={
                "telemetry_age_s": self._watchdog.age_s(),
                "latency_ms": self._latency_ms,
                "can_fly": float(info.can_fly),
                "crashed": float(info.is_crashed),
                "tumbled": float(info.is_tumbled),
                "setpoints_overwritten": float(self._mailbox.overwritten),
                "mail_dropped": float(self._mailbox.dropped),
                "send_errors": float(self.send_errors),
            },
        )

    # --- the worker ---------------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            mail = self._mailbox.take(_WORKER_POLL_S)
            self._check_stale()  # a dead link must not keep this thread sending
            if mail is None:
                if self._mailbox.closed:
                    return
                continue
            try:
                self._send(mail.kind, mail.value)
            except Exception:
                self.send_errors += 1
                logger.exception("%s: sending %s failed", self.name, mail.kind)

    def _send(self, kind: object, value: Any) -> None:
        cf = self._cf
        if cf is None:
            return
        if kind == _SETPOINT:
            sent = send_setpoint(cf, value)
        elif kind == _POSE:
            sent = send_pose(cf, value, self._settings.send_orientation)
        else:
            sent = send_command(cf, value)
            if value == RESET_ESTIMATOR:  # samples from before the write are not evidence
                with self._state_lock:
                    self._settling.reset()
        if not sent:
            self.send_errors += 1


def _close_quietly(cf: Any, name: str) -> None:
    try:
        cf.close_link()
    except Exception:
        logger.exception("%s: closing the link failed", name)


def _stop_latency_pings(cf: Any) -> None:
    """Stop cflib's latency ping thread (link statistics stay on for radio link quality).

    cflib 0.1.34 calls the link-error callback from inside ``send_packet`` while holding its
    send lock; that callback stops link statistics, which joins the ping thread — and the ping
    thread waits for the send lock: a deadlock on every link loss found by a send (measured:
    the station never exited). Without the ping thread the loss is still seen, by our sends
    failing and by the telemetry watchdog.
    """
    latency = getattr(getattr(cf, "link_statistics", None), "latency", None)
    if latency is not None:
        latency.stop()
