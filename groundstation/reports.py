"""What the station says as it flies: a report of each tick and each change of state.

These are what its subscribers receive (the progress printer, the flight log, the dashboard).
They live apart from the station and the state machine so that the log's process can decode
them importing only the types they are made of, not the control stack and the mission
schema (docs/logs.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from groundstation.box import ContactGeometry
from groundstation.types import BoxState, MocapFrame, Setpoint, VehicleStatus


class State(Enum):
    """What a step is doing: the interaction states for box steps, a phase otherwise."""

    WAITING = "waiting"
    """On the ground before the flight, waiting for the operator's start."""
    PREFLIGHT = "preflight"
    """On the ground after the start: the onboard estimators settle on the mocap."""
    TAKING_OFF = "taking_off"
    FLYING = "flying"
    LANDING = "landing"
    STOPPED = "stopped"
    """Motors cut by the emergency stop."""
    FREE = "free"
    INITIAL_CONTACT = "initial_contact"
    ACTION = "action"
    DONE = "done"


@dataclass(frozen=True, slots=True)
class Transition:
    """A change of state, with why."""

    time_s: float
    step: int
    action: str
    state: State
    reason: str
    warning: bool = False
    """Something went wrong on the way (a retry, an abort, stale mocap): tell the operator."""


@dataclass(frozen=True, slots=True)
class TickReport:
    """What one tick did, for subscribers (progress printer, recorder, dashboard)."""

    frame: MocapFrame
    step: int
    action: str
    state: str
    setpoints: dict[str, Setpoint]
    statuses: dict[str, VehicleStatus]
    compute_ms: float
    desired_box: tuple[np.ndarray, float] | None
    box: BoxState | None
    contact: ContactGeometry | None
    in_contact: bool
    cable_tension_n: dict[str, float]
    """Estimated cable tension at each quad (N); nan until the thrust is known and on the floor."""
    held: bool = False
    """The operator holds the vehicles in place."""
    box_tip_rad: float = math.nan
    """How far the box is tipped (rad): during a roll step the tip about its pivot edges since
    the step began, continuous across faces (π/2 a face); otherwise its tilt off the nearest
    face, de-noised (:class:`~groundstation.estimation.SteadyTilt`); nan while unseen."""
    desired_tip_rad: float = math.nan
    """The tip the roll's profile wants now (rad, same origin), nan outside a roll's action."""
    faces_rolled: int = 0
    """Faces the box has been rolled over since the flight began."""
    missed_frames: int = 0
    """Mocap frames missed since the previous tick: frames whose tick could not run before
    the next frame was due (late, or skipped by a real mocap source)."""
    flight_start_s: float | None = None
    """When the flight began (the vehicles armed), on the frames' clock; None on the ground
    before. Times for people (phases, the dashboard, logs, reports) count from here."""
