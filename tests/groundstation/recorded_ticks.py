"""Recorded ticks: what the station's per-tick math took and gave on whole simulated flights.

The fixtures in ``data/`` were written by this module from the code before the tick's math went
float-only (issue 14, item 2), so that ``test_recorded_ticks.py`` can hold today's code to the
results of that code on the same inputs. Each fixture is gzipped JSON (floats round-trip
exactly): per mission, the estimator's inputs and outputs frame by frame, and each box
controller's and placer's calls in order.

Regenerate (only when the math is meant to change):
``python -m tests.groundstation.recorded_ticks``.
"""

from __future__ import annotations

import asyncio
import gzip
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.control.box_control import BoxController, Placer, placement_setpoints
from groundstation.estimation import Estimator
from groundstation.types import Pose

DATA = Path(__file__).resolve().parent / "data"
MISSIONS = Path(__file__).resolve().parents[2] / "missions"
RECORDED = ("hover", "drag_semicircle", "roll")
FRAMES_KEPT = 1000
"""Estimator frames kept per mission (from take-off on), to keep the fixtures small."""
CALLS_KEPT = 600
"""Controller and placer calls kept per mission."""


def fixture_path(mission: str) -> Path:
    return DATA / f"ticks_{mission}.json.gz"


def load(mission: str) -> dict[str, Any]:
    with gzip.open(fixture_path(mission), "rt") as file:
        return json.load(file)


def floats(values: object) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float).ravel()]


def pose_record(pose: Pose) -> list[float]:
    return floats(pose.position) + floats(pose.quaternion_xyzw)


def estimator_outputs(estimator: Estimator, time_s: float) -> dict[str, list[float]]:
    """Everything the tick reads from the estimator after a frame."""
    out: dict[str, list[float]] = {}
    for name in ("cf1", "cf2"):
        state = estimator.vehicle(name, time_s)
        if state is not None:
            out[name] = floats(
                [*state.position, *state.velocity, *state.acceleration, state.yaw_rad, state.age_s]
            )
        force = estimator.cable_force(name)
        if force is not None:
            out[f"{name}_force"] = floats(force)
    box = estimator.box(time_s)
    if box is not None:
        out["box"] = box_record(box)
    out["steady_tilt"] = [float(estimator.steady_box_tilt_rad)]
    return out


def reference_record(reference: Any) -> list[float]:
    return floats(
        [
            *reference.position,
            *reference.velocity,
            *reference.acceleration,
            reference.yaw_rad,
            reference.yaw_rate_rad_s,
            reference.yaw_acceleration_rad_s2,
            reference.tip_rad,
            reference.tip_rate_rad_s,
            reference.tip_acceleration_rad_s2,
        ]
    )


def box_record(box: Any) -> list[float]:
    return floats(
        [*box.position, *box.velocity, box.yaw_rad, box.yaw_rate_rad_s, box.tilt_rad, box.age_s]
    )


def setpoints_record(setpoints: dict[str, Any]) -> list[float]:
    return floats(
        [[*s.position, *s.velocity, *s.acceleration, s.yaw_rad] for s in setpoints.values()]
    )


def places_record(places: Any) -> list[float]:
    return floats([[*p.position, *p.velocity, *p.acceleration] for p in places])


def _record(mission_name: str) -> dict[str, Any]:
    from drivers.sim import SimBackend
    from groundstation.mission import load_mission
    from groundstation.station import Station

    record: dict[str, Any] = {"frames": [], "controllers": {}, "placers": {}, "setpoints": []}
    patches: list[tuple[type, str, Callable[..., Any]]] = []

    def patch(cls: type, name: str, wrapper: Callable[..., Any]) -> None:
        patches.append((cls, name, getattr(cls, name)))
        setattr(cls, name, wrapper)

    original_update = Estimator.update

    def update(self: Estimator, time_s: float, poses: dict[str, Pose], thrusts: dict) -> None:
        original_update(self, time_s, poses, thrusts)
        frames = record["frames"]
        if len(frames) < FRAMES_KEPT:
            frames.append(
                {
                    "time_s": time_s,
                    "poses": {name: pose_record(p) for name, p in poses.items()},
                    "thrusts": {name: float(t) for name, t in thrusts.items()},
                    "out": estimator_outputs(self, time_s),
                }
            )

    original_correct = BoxController.correct

    def correct(self: BoxController, dt_s: float, desired: Any, box: Any) -> Any:
        out = original_correct(self, dt_s, desired, box)
        calls = record["controllers"].setdefault(str(id(self)), [])
        if sum(map(len, record["controllers"].values())) < CALLS_KEPT:
            calls.append(
                {
                    "dt_s": dt_s,
                    "desired": reference_record(desired),
                    "box": box_record(box),
                    "out": reference_record(out),
                }
            )
        return out

    original_places = Placer.places
    original_init = Placer.__init__

    def placer_init(self: Placer, box: Any, contact: Any) -> None:
        original_init(self, box, contact)
        record["placers"][str(id(self))] = {
            "box": [box.width_m, box.length_m, box.height_m, box.mass_kg],
            "contact": [
                contact.gamma_rad,
                contact.alpha_rad,
                contact.height_m,
                contact.leg_length_m,
            ],
            "calls": [],
        }

    def places(self: Placer, reference: Any) -> Any:
        out = original_places(self, reference)
        calls = record["placers"][str(id(self))]["calls"]
        if len(calls) < CALLS_KEPT:
            calls.append({"reference": reference_record(reference), "out": places_record(out)})
        return out

    def setpoints(places: Any, forces: Any, masses: Any, share: float = 1.0, yaw: float = 0.0):
        out = placement_setpoints(places, forces, masses, share, yaw)
        if len(record["setpoints"]) < CALLS_KEPT:
            record["setpoints"].append(
                {
                    "places": places_record(places),
                    "forces": [None if f is None else floats(f) for f in forces],
                    "masses": list(masses),
                    "share": share,
                    "yaw": yaw,
                    "out": setpoints_record(out),
                }
            )
        return out

    import groundstation.state_machine as state_machine

    patch(Estimator, "update", update)
    patch(BoxController, "correct", correct)
    patch(Placer, "places", places)
    patch(Placer, "__init__", placer_init)
    patches.append((state_machine, "placement_setpoints", state_machine.placement_setpoints))  # type: ignore[arg-type]
    state_machine.placement_setpoints = setpoints  # type: ignore[assignment]
    try:
        mission = load_mission(MISSIONS / f"{mission_name}.yaml").mission
        backend = SimBackend(mission, seed=1, speed=None)
        try:
            station = Station(mission, backend.fleet, backend.mocap)
            asyncio.run(station.run())
        finally:
            backend.close()
        record["masses_kg"] = {
            name: station.estimator.tensions[name]._mass for name in station.estimator.tensions
        }
        record["initial_box_yaw_rad"] = mission.box.initial_yaw_rad
    finally:
        for owner, name, original in reversed(patches):
            setattr(owner, name, original)
    record["controllers"] = [calls for calls in record["controllers"].values() if calls]
    record["placers"] = [p for p in record["placers"].values() if p["calls"]]
    return record


def main() -> None:
    DATA.mkdir(exist_ok=True)
    for name in RECORDED:
        record = _record(name)
        with gzip.open(fixture_path(name), "wt") as file:
            json.dump(record, file, separators=(",", ":"))
        print(
            f"{name}: {len(record['frames'])} frames, "
            f"{sum(map(len, record['controllers']))} controller calls, "
            f"{sum(len(p['calls']) for p in record['placers'])} placer calls, "
            f"{len(record['setpoints'])} setpoint calls -> {fixture_path(name).stat().st_size} B"
        )


if __name__ == "__main__":
    main()
