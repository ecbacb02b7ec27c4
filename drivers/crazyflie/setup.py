"""What a vehicle is told and asked for right after its link opens: parameters and telemetry.

Runs on the connecting thread. Every parameter the station relies on must be in the firmware's
TOC and every write is confirmed by the vehicle's reply (cflib reports the value the firmware
sends back after a write); failures are :class:`SetupError` with a message for people.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping
from typing import Any

from groundstation.vehicles import VehicleProfile

CONTROLLER_MELLINGER = 2
ESTIMATOR_KALMAN = 2

REQUIRED_PARAMS: Mapping[str, float] = {
    "stabilizer.controller": CONTROLLER_MELLINGER,
    "stabilizer.estimator": ESTIMATOR_KALMAN,
    "commander.enHighLevel": 1,
}
"""Parameters the station relies on, with the values it sets."""

MASS_PARAM = "ctrlMel.mass"
"""The Mellinger controller's vehicle mass (kg); set from the profile when the firmware has it."""

MASS_THRUST_PARAM = "ctrlMel.massThrust"
"""Mellinger thrust units per newton: converts ``controller.cmd_thrust`` to newtons."""

RESET_ESTIMATION_PARAM = "kalman.resetEstimation"
"""Writing 1 restarts the Kalman filter (the firmware clears it once done)."""

VBAT = "pm.vbat"
SUPERVISOR_INFO = "supervisor.info"
THRUST_COMMAND = "controller.cmd_thrust"
POSITION_VARIANCES = ("kalman.varPX", "kalman.varPY", "kalman.varPZ")
STATUS_VARIABLES = (VBAT, SUPERVISOR_INFO, THRUST_COMMAND, *POSITION_VARIANCES)
"""Log variables of the status block: battery (V), supervisor bits, thrust (16-bit units),
the Kalman filter's position variances (m²). 22 bytes: a log block carries at most 26."""

Wait = Callable[[threading.Event], bool]
"""Waits for an event until the connect deadline; False if it did not happen."""


class SetupError(Exception):
    """The vehicle refused or lacks something the station needs (message for people)."""


def wanted_parameters(
    profile: VehicleProfile, param_toc: Any, extra: Mapping[str, float]
) -> dict[str, float]:
    """The parameters to write: the required ones, the mass if the firmware has it, ``extra``.

    Raises:
        SetupError: naming the first of them (or of those used later, such as the estimator
            reset) the firmware does not have.
    """
    wanted = dict(REQUIRED_PARAMS)
    if in_toc(param_toc, MASS_PARAM):
        wanted[MASS_PARAM] = profile.mass_kg
    wanted.update(extra)
    for name in (*wanted, RESET_ESTIMATION_PARAM):
        if not in_toc(param_toc, name):
            raise SetupError(f"parameter {name} is not in the firmware's TOC")
    return wanted


def write_parameters(param: Any, wanted: Mapping[str, float], wait: Wait) -> None:
    """Write every parameter, then wait for each confirmation (cflib's ``Param`` as ``param``).

    Raises:
        SetupError: a parameter is read-only, unconfirmed, or confirmed with another value.
    """
    confirmations = {name: _Confirmation(value) for name, value in wanted.items()}
    for name, confirmation in confirmations.items():
        group, short = name.split(".", 1)
        param.add_update_callback(group=group, name=short, cb=confirmation.update)
        try:
            param.set_value(name, wanted[name])
        except AttributeError as exc:
            raise SetupError(f"parameter {name} is read-only") from exc
    try:
        for name, confirmation in confirmations.items():
            if not wait(confirmation.done):
                raise SetupError(f"no confirmation of parameter {name}")
            if not confirmation.matches:
                raise SetupError(
                    f"parameter {name}: wrote {wanted[name]}, vehicle has {confirmation.value}"
                )
    finally:
        for name, confirmation in confirmations.items():
            group, short = name.split(".", 1)
            param.remove_update_callback(group=group, name=short, cb=confirmation.update)


def status_log_config(log_toc: Any, period_s: float) -> Any:
    """A cflib ``LogConfig`` of the status variables the firmware has.

    Raises:
        SetupError: it has none of them, or lacks the Kalman filter's variances (the station
            waits for them to settle before take-off).
    """
    from cflib.crazyflie.log import LogConfig

    names = [name for name in STATUS_VARIABLES if in_toc(log_toc, name)]
    missing = [name for name in POSITION_VARIANCES if name not in names]
    if missing:
        raise SetupError(f"log variable {missing[0]} is not in the firmware's TOC")
    config = LogConfig(name="catenary_status", period_in_ms=round(period_s * 1e3))
    for name in names:
        config.add_variable(name)
    return config


def read_float(param: Any, name: str) -> float | None:
    """A parameter's value as cflib last received it, or None if absent or not a number."""
    if not in_toc(param.toc, name):
        return None
    group, short = name.split(".", 1)
    try:
        return float(param.values[group][short])
    except (KeyError, TypeError, ValueError):
        return None


def in_toc(toc: Any, name: str) -> bool:
    """Whether a cflib TOC has the variable or parameter ``group.name``."""
    return toc.get_element_by_complete_name(name) is not None


class _Confirmation:
    """The vehicle's report of a parameter's value after a write (cflib's update callback)."""

    def __init__(self, wanted: float) -> None:
        self.wanted = float(wanted)
        self.value = ""
        self.done = threading.Event()

    def update(self, _name: str, value: str) -> None:
        self.value = value
        self.done.set()

    @property
    def matches(self) -> bool:
        """The reported value equals the written one (to float32 precision)."""
        try:
            reported = float(self.value)
        except ValueError:
            return False
        return math.isclose(reported, self.wanted, rel_tol=1e-6, abs_tol=1e-9)
