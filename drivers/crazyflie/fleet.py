"""The two Crazyflies of a mission as one :class:`~drivers.base.FleetDriver`, over cflib.

Threading: each vehicle has one sender thread fed through a mailbox (latest-wins slots for
setpoints and mocap poses, a short queue for arm/take-off/land, an urgent lane for the
emergency stop), so every call the station makes on its tick returns after a lock and a
dictionary write. ``connect`` opens both links at once, each in a thread of its own
(``asyncio.to_thread``), within one deadline; ``close`` closes them the same way. See
:mod:`drivers.crazyflie.vehicle` for what each vehicle's threads do.
"""

from __future__ import annotations

import asyncio
import os
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from drivers.base import DriverError
from drivers.crazyflie import cflib_output
from drivers.crazyflie.vehicle import CrazyflieVehicle, LinkSettings
from drivers.fanout import VehicleFleet, connect_failure
from drivers.parallel import close_all
from groundstation.mission.schema import FleetSpec, VehicleSpec
from groundstation.types import VEHICLES
from groundstation.vehicles import get_profile

URI_SCHEMES = ("radio://", "udp://", "usb://")
"""Link URIs cflib can open for a vehicle."""

_drivers_lock = threading.Lock()


def default_toc_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/catenary/toc`` (``~/.cache/catenary/toc`` when unset)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "catenary" / "toc"


def _usable_cache_dir(wanted: Path) -> Path | None:
    """``wanted`` created if need be, else a directory under the temp dir, else None."""
    for candidate in (wanted, Path(tempfile.gettempdir()) / "catenary-toc"):
        try:
            candidate.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(candidate, os.W_OK):
            return candidate
    return None


def _init_cflib_drivers() -> None:
    """cflib's link drivers, registered once per process (its init appends on every call), and
    its output made one line each (:mod:`.cflib_output`)."""
    import cflib.crtp

    with _drivers_lock:
        cflib_output.install()
        if not cflib.crtp.CLASSES:
            cflib.crtp.init_drivers()


def _default_factory(**kwargs: Any) -> Any:
    from cflib.crazyflie import Crazyflie

    return Crazyflie(**kwargs)


class CrazyflieFleet(VehicleFleet):
    """cf1 and cf2 as real (or CRTP-emulated) Crazyflies.

    Args:
        vehicles: the mission's vehicles (names cf1 and cf2, each with a cflib URI and a
            profile), or its :class:`FleetSpec`.
        connect_timeout_s: the whole connect — link, TOCs, parameters, first telemetry —
            of both vehicles, which open concurrently (s).
        toc_cache_dir: where cflib caches TOCs across connects; None: the user's cache dir
            (:func:`default_toc_cache_dir`, or the temp dir when that is not writable).
        toc_cache: False to download the TOCs on every connect.
        log_period_s: period of the status log block: battery, supervisor bits, thrust (s).
        stale_after_s: silence of the status log after which a link counts as lost (s).
        send_orientation: forward mocap attitude too (extpose); False: position only (extpos).
        extra_params: further parameters to set on both vehicles, e.g.
            ``{"locSrv.extPosStdDev": 1e-3}``; confirmed like the rest.
        factory: builds a cflib ``Crazyflie`` (keyword ``rw_cache``); for tests.
        clock: monotonic time source (s).

    Raises:
        DriverError: a vehicle is missing, has no URI, or one cflib cannot open.
    """

    def __init__(
        self,
        vehicles: Sequence[VehicleSpec] | FleetSpec,
        *,
        connect_timeout_s: float = 10.0,
        toc_cache_dir: Path | str | None = None,
        toc_cache: bool = True,
        log_period_s: float = 0.05,
        stale_after_s: float = 0.4,
        send_orientation: bool = True,
        extra_params: Mapping[str, float] | None = None,
        factory: Callable[..., Any] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        specs = vehicles.vehicles if isinstance(vehicles, FleetSpec) else tuple(vehicles)
        if not connect_timeout_s > 0:
            raise ValueError(f"connect timeout must be positive, got {connect_timeout_s}")
        self._timeout_s = connect_timeout_s
        self._cache_wanted = Path(toc_cache_dir) if toc_cache_dir else default_toc_cache_dir()
        self._cache = toc_cache
        self._settings = dict(
            log_period_s=log_period_s,
            stale_after_s=stale_after_s,
            send_orientation=send_orientation,
            extra_params=dict(extra_params or {}),
        )
        LinkSettings(**self._settings)  # check the values now, not at connect
        self._factory = factory or _default_factory
        self._clock = clock
        self._specs = _check_specs(specs)
        self._vehicles: dict[str, CrazyflieVehicle] = {}
        self._closed = False

    # --- lifecycle ------------------------------------------------------------------------

    async def connect(self) -> None:
        """Open both links concurrently within ``connect_timeout_s``.

        Raises:
            DriverError: one line per failed vehicle (joined by "; "), naming its URI; the
                other vehicle's link is closed again.
        """
        self._check_unopened("crazyflie fleet")
        deadline_s = self._clock() + self._timeout_s
        await asyncio.to_thread(_init_cflib_drivers)
        cache = None
        if self._cache:
            cache = await asyncio.to_thread(_usable_cache_dir, self._cache_wanted)
        settings = LinkSettings(toc_cache_dir=cache, **self._settings)
        vehicles = {
            spec.name: CrazyflieVehicle(
                spec.name,
                str(spec.uri),
                get_profile(spec.profile),
                settings,
                self._factory,
                self._clock,
            )
            for spec in self._specs
        }
        try:
            results = await asyncio.gather(
                *(asyncio.to_thread(v.open, deadline_s) for v in vehicles.values()),
                return_exceptions=True,
            )
        except BaseException:
            _close_in_background(vehicles.values())
            raise
        error = connect_failure(results)
        if error is not None:
            # In the background: cflib's close_link waits up to 1 s for its receive thread,
            # and the error is due within the timeout.
            _close_in_background(vehicles.values())
            raise error
        self._vehicles = vehicles

    async def close(self) -> None:
        """Stop the workers and close both links; idempotent."""
        self._closed = True
        vehicles, self._vehicles = list(self._vehicles.values()), {}
        if vehicles:
            await asyncio.to_thread(close_all, vehicles, "cf")

    def vehicle(self, name: str) -> CrazyflieVehicle:
        """One vehicle's link (for diagnostics and tests)."""
        return self._vehicles[name]


def _check_specs(specs: Sequence[VehicleSpec]) -> tuple[VehicleSpec, ...]:
    names = sorted(spec.name for spec in specs)
    if names != sorted(VEHICLES):
        raise DriverError(f"crazyflie fleet: needs vehicles {', '.join(VEHICLES)}, got {names}")
    for spec in specs:
        if not spec.uri or not spec.uri.startswith(URI_SCHEMES):
            raise DriverError(
                f"{spec.name}: uri {spec.uri!r} is not a Crazyflie link "
                f"(use one of {', '.join(URI_SCHEMES)})"
            )
        get_profile(spec.profile)
    return tuple(specs)


def _close_in_background(vehicles: Any) -> None:
    vehicles = list(vehicles)
    threading.Thread(target=close_all, args=(vehicles, "cf"), name="cf-close", daemon=True).start()
