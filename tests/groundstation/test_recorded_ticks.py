"""The tick's math gives what it gave before it went float-only, on recorded flights.

The fixtures hold the inputs and results of the estimator, the box controller, the placer and
the placement setpoints over whole simulated flights, written by the code before issue 14's
float-only tick (``recorded_ticks.py``). Replayed through today's code, every figure must
match to rounding: the float path computes the same formulas in another order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.box import BoxGeometry, BoxReference, ContactGeometry
from groundstation.control.box_control import (
    BoxController,
    Placement,
    Placer,
    placement_setpoints,
)
from groundstation.estimation import Estimator
from groundstation.mission import load_mission
from groundstation.types import BoxState, Pose, vector
from tests.groundstation.recorded_ticks import (
    MISSIONS,
    RECORDED,
    estimator_outputs,
    load,
    places_record,
    reference_record,
    setpoints_record,
)

# Relative and absolute slack for the same formulas evaluated in another order: a few ulps
# of the figures, far below any physical meaning (1 nm, 1 nm/s).
RTOL, ATOL = 1e-12, 1e-12


def reference_from(values: list[float]) -> BoxReference:
    return BoxReference(
        vector(values[0:3]), vector(values[3:6]), vector(values[6:9]), *values[9:15]
    )


def box_from(values: list[float]) -> BoxState:
    return BoxState(vector(values[0:3]), vector(values[3:6]), *values[6:10])


@pytest.mark.parametrize("mission", RECORDED)
def test_estimator_matches_the_recorded_flight(mission: str) -> None:
    record = load(mission)
    estimator = Estimator(record["masses_kg"], record["initial_box_yaw_rad"])
    compared = 0
    for frame in record["frames"]:
        poses = {
            name: Pose(vector(values[:3]), vector(values[3:], 4))
            for name, values in frame["poses"].items()
        }
        estimator.update(frame["time_s"], poses, frame["thrusts"])
        got = estimator_outputs(estimator, frame["time_s"])
        assert got.keys() == frame["out"].keys(), frame["time_s"]
        for key, want in frame["out"].items():
            if math.isnan(want[0]):
                assert math.isnan(got[key][0]), (frame["time_s"], key)
                continue
            np.testing.assert_allclose(
                got[key], want, rtol=RTOL, atol=ATOL, err_msg=f"{key} at {frame['time_s']}"
            )
            compared += 1
    assert compared > 5 * len(record["frames"])  # every output of every frame, nearly


def test_box_controller_matches_the_recorded_drag() -> None:
    record = load("drag_semicircle")
    gains = load_mission(MISSIONS / "drag_semicircle.yaml").mission.controller
    mass = load_mission(MISSIONS / "drag_semicircle.yaml").mission.box.mass_kg
    assert record["controllers"]
    for calls in record["controllers"]:
        controller = BoxController(gains, 3.0, mass)
        for call in calls:
            out = controller.correct(
                call["dt_s"], reference_from(call["desired"]), box_from(call["box"])
            )
            np.testing.assert_allclose(reference_record(out), call["out"], rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("mission", ["drag_semicircle", "roll"])
def test_placer_matches_the_recorded_flight(mission: str) -> None:
    record = load(mission)
    assert record["placers"]
    tipped = 0
    for placer_record in record["placers"]:
        placer = Placer(
            BoxGeometry(*placer_record["box"]), ContactGeometry(*placer_record["contact"])
        )
        for call in placer_record["calls"]:
            reference = reference_from(call["reference"])
            tipped += reference.tip_rad != 0.0
            out = placer.places(reference)
            np.testing.assert_allclose(places_record(out), call["out"], rtol=RTOL, atol=ATOL)
    if mission == "roll":
        assert tipped > 50  # the tip's terms of eq. 9-11 are exercised


@pytest.mark.parametrize("mission", ["drag_semicircle", "roll"])
def test_placement_setpoints_match_the_recorded_flight(mission: str) -> None:
    record = load(mission)
    assert record["setpoints"]
    for call in record["setpoints"]:
        rows = np.reshape(call["places"], (2, 9))
        places = tuple(Placement(vector(r[0:3]), vector(r[3:6]), vector(r[6:9])) for r in rows)
        forces = tuple(None if f is None else vector(f) for f in call["forces"])
        out = placement_setpoints(
            places,  # type: ignore[arg-type]
            forces,  # type: ignore[arg-type]
            tuple(call["masses"]),  # type: ignore[arg-type]
            call["share"],
            call["yaw"],
        )
        np.testing.assert_allclose(setpoints_record(out), call["out"], rtol=RTOL, atol=ATOL)
