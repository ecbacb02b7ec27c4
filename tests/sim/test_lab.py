"""The simulated lab's API: firmware semantics in the physics, mocap emulation, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.lab import SimLab
from sim.onboard import FullState, SupervisorState
from sim.world import WorldSettings
from tests.sim.conftest import make_mission

pytestmark = pytest.mark.slow


def flying_lab(build_lab, settings: WorldSettings | None = None, **mission) -> SimLab:
    """Both quads hovering at 0.6 m under low-level setpoints, cable hanging."""
    starts = (np.array([-0.3, 0.0, 0.6]), np.array([0.3, 0.0, 0.6]))
    lab = build_lab(
        make_mission(**mission), start_positions=starts, box_pose=(1.5, 1.5, 0.0), settings=settings
    )
    for name in ("cf1", "cf2"):
        lab.vehicle(name).arm()
    stream(lab, starts, 1.0)
    return lab


def stream(lab: SimLab, targets, duration_s: float) -> None:
    end = lab.time_s + duration_s
    while lab.time_s < end - 1e-9:
        for name, target in zip(("cf1", "cf2"), targets, strict=True):
            lab.vehicle(name).send_full_state(FullState(tuple(float(v) for v in target)))
        lab.step_to_next_frame()


def test_high_level_takeoff_and_land_from_the_floor(build_lab) -> None:
    lab = build_lab(make_mission())
    start = lab.truth().vehicles["cf1"].position
    assert start[2] == pytest.approx(0.015, abs=0.002)  # standing on the floor
    for name in ("cf1", "cf2"):
        assert not lab.vehicle(name).takeoff(0.5, 2.0)  # disarmed: refused
        lab.vehicle(name).arm()
    for name in ("cf1", "cf2"):
        assert lab.vehicle(name).takeoff(0.5, 2.0)
    lab.run_for(3.0)
    truth = lab.truth()
    for name in ("cf1", "cf2"):
        assert truth.vehicles[name].position[2] == pytest.approx(0.5, abs=0.03)
        assert lab.vehicle(name).land(0.0, 2.0)
    lab.run_for(3.0)
    truth = lab.truth()
    for name in ("cf1", "cf2"):
        assert truth.vehicles[name].position[2] < 0.03
        assert truth.vehicles[name].thrust_n == 0.0  # the planner stopped the motors
        assert not lab.vehicle(name).status.flying


def test_watchdog_levels_out_then_locks(build_lab) -> None:
    lab = flying_lab(build_lab)
    lab.run_for(0.7)  # no setpoints for 0.7 s
    cf1 = lab.vehicle("cf1")
    assert cf1.status.state is SupervisorState.WARNING_LEVEL_OUT
    truth = lab.truth().vehicles["cf1"]
    assert truth.position[2] == pytest.approx(0.6, abs=0.05)  # height held
    assert truth.thrust_n > 0.0
    lab.run_for(1.5)  # 2.2 s without setpoints
    assert cf1.status.state is SupervisorState.LOCKED
    assert lab.truth().vehicles["cf1"].thrust_n == 0.0
    stream(lab, [(-0.3, 0, 0.6), (0.3, 0, 0.6)], 0.5)
    assert cf1.status.state is SupervisorState.LOCKED  # only a reboot unlocks
    lab.run_for(1.0)
    assert lab.truth().vehicles["cf1"].position[2] < 0.05  # it fell


def test_fresh_setpoints_end_the_level_out(build_lab) -> None:
    lab = flying_lab(build_lab)
    lab.run_for(0.7)
    assert lab.vehicle("cf2").status.state is SupervisorState.WARNING_LEVEL_OUT
    stream(lab, [(-0.3, 0, 0.6), (0.3, 0, 0.6)], 0.2)
    assert lab.vehicle("cf2").status.state is SupervisorState.FLYING


def test_emergency_stop_cuts_the_motors_until_reset(build_lab) -> None:
    lab = flying_lab(build_lab)
    lab.vehicle("cf2").emergency_stop()
    stream(lab, [(-0.3, 0, 0.6), (0.3, 0, 0.6)], 0.2)
    truth = lab.truth()
    assert lab.vehicle("cf2").status.locked
    assert truth.vehicles["cf2"].thrust_n == 0.0
    assert truth.vehicles["cf2"].position[2] < 0.5  # falling
    assert truth.vehicles["cf1"].thrust_n > 0.0  # the other one still flies
    lab.vehicle("cf1").emergency_stop()
    lab.run_for(1.0)
    truth = lab.truth()
    assert all(truth.vehicles[name].position[2] < 0.05 for name in ("cf1", "cf2"))
    lab.vehicle("cf2").reset()
    assert not lab.vehicle("cf2").status.locked
    assert lab.vehicle("cf1").status.locked


def test_mocap_frames_come_at_the_mission_rate_with_exact_times(build_lab) -> None:
    lab = build_lab(make_mission())
    frames = [lab.step_to_next_frame() for _ in range(240)]
    times = np.array([frame.time_s for frame in frames])
    assert np.allclose(np.diff(times), 1 / 120)
    assert [frame.index for frame in frames] == list(range(240))
    assert set(frames[-1].poses) == {"cf1", "cf2", "box"}
    assert lab.time_s == pytest.approx(times[-1], abs=1 / 500)


def test_mocap_noise_has_the_configured_spread(build_lab) -> None:
    lab = build_lab(make_mission(noise=0.002))
    truth = lab.truth().box.position
    samples = np.array([lab.step_to_next_frame().poses["box"].position for _ in range(600)])
    error = samples - truth
    assert np.abs(error.mean(axis=0)).max() < 0.0005
    assert error.std(axis=0) == pytest.approx([0.002] * 3, rel=0.15)


def test_mocap_latency_reports_the_past(build_lab) -> None:
    lab = build_lab(make_mission(latency=0.05))
    # A quad in free fall: its reported height is its true height 50 ms earlier.
    start = np.array([0.0, 0.0, 1.5])
    lab_fall = build_lab(
        make_mission(latency=0.05), start_positions=(start, start + np.array([0.5, 0, 0]))
    )
    heights = {}
    for _ in range(60):
        frame = lab_fall.step_to_next_frame()
        heights[round(frame.time_s, 6)] = lab_fall.truth().vehicles["cf1"].position[2]
        reported = frame.poses["cf1"].position[2]
    earlier = heights[round(frame.time_s - 0.05, 6)]
    # Truth is read at the physics step just after each frame (≤ 2 ms late, ~0.8 m/s fall).
    assert reported == pytest.approx(earlier, abs=3e-3)
    assert reported > lab_fall.truth().vehicles["cf1"].position[2] + 0.01
    assert lab.step_to_next_frame().time_s == 0.0


@pytest.mark.parametrize("latency", [0.0, 0.003, 0.01, 0.05])
def test_mocap_records_only_the_steps_its_frames_read(
    build_lab, monkeypatch: pytest.MonkeyPatch, latency: float
) -> None:
    """Frames of a take-off (every body moving, noise on) are bit for bit those of a lab that
    records the poses after every step, with about two records in each frame's 4.2 steps."""

    def take_off(lab: SimLab) -> tuple[list, int]:
        records = 0
        record = lab.mocap.record

        def counted(time_s: float, poses: dict) -> None:
            nonlocal records
            records += 1
            record(time_s, poses)

        monkeypatch.setattr(lab.mocap, "record", counted)
        for name in ("cf1", "cf2"):
            lab.vehicle(name).arm()
            lab.vehicle(name).takeoff(0.5, 1.0)
        frames = [lab.step_to_next_frame() for _ in range(150)]
        return [(frame.time_s, frame.poses) for frame in frames], records

    mission = make_mission(latency=latency, noise=0.001)
    sparse, sparse_records = take_off(build_lab(mission, seed=2))
    every = build_lab(mission, seed=2)
    monkeypatch.setattr(every.mocap, "wants_poses_after", lambda step, step_s: True)
    dense, dense_records = take_off(every)
    assert sparse == dense
    steps = every.time_s * every.settings.physics_rate_hz
    assert dense_records == pytest.approx(steps, abs=1)
    assert sparse_records == pytest.approx(2 * len(sparse), abs=2)


def test_mocap_dropouts_and_blocking(build_lab) -> None:
    lab = build_lab(make_mission(dropout=0.2), seed=3)
    frames = [lab.step_to_next_frame() for _ in range(1000)]
    seen = np.mean([["box" in frame.poses] for frame in frames])
    assert seen == pytest.approx(0.8, abs=0.04)
    lab.mocap.block("cf1", until_s=lab.time_s + 0.5)
    hidden = [lab.step_to_next_frame() for _ in range(30)]
    assert all("cf1" not in frame.poses for frame in hidden)
    with pytest.raises(ValueError, match="unknown body"):
        lab.mocap.block("cf3", 1.0)


def test_same_seed_same_run_other_seed_other_noise(build_lab) -> None:
    def run(seed: int) -> np.ndarray:
        lab = build_lab(make_mission(noise=0.001, dropout=0.05), seed=seed)
        for name in ("cf1", "cf2"):
            lab.vehicle(name).arm()
        lab.step_to_next_frame()
        for name in ("cf1", "cf2"):
            lab.vehicle(name).takeoff(0.4, 1.5)
        poses = []
        for _ in range(300):
            frame = lab.step_to_next_frame()
            poses.append([frame.poses.get("cf1", None) and frame.poses["cf1"].position[2]])
        truth = lab.truth()
        return np.array(
            [
                *truth.vehicles["cf1"].position,
                *truth.box.position,
                *map(lambda p: float(p[0] or math.nan), poses),
            ]
        )

    first, again, other = run(7), run(7), run(8)
    assert np.array_equal(first, again, equal_nan=True)
    assert not np.array_equal(first, other, equal_nan=True)


def test_cable_force_on_each_end_and_contacts_are_reported(build_lab) -> None:
    lab = flying_lab(build_lab, WorldSettings(cable_force_sensors=True), density=0.02)
    truth = lab.truth()
    total = truth.vehicles["cf1"].cable_force_n + truth.vehicles["cf2"].cable_force_n
    assert total[2] == pytest.approx(-0.02 * 9.81, rel=0.05)  # the two ends carry the cable
    assert truth.cable_points.shape == (lab.world.segments + 1, 3)
    assert truth.contacts == ()  # the box is far away
    with pytest.raises(KeyError, match="no vehicle 'cf3'"):
        lab.vehicle("cf3")


def test_a_world_at_rest_is_kept_as_it_is_and_matches_the_solver(build_lab) -> None:
    """Motors off, everything still: the lab stops calling the solver, and where it leaves
    the bodies is where the solver keeps them (within its creep)."""
    resting, solved = build_lab(make_mission()), build_lab(make_mission())
    resting.run_for(2.0)
    for _ in range(resting._steps):
        solved._physics_step()
    assert resting.rest_steps > 0.8 * resting._steps
    assert solved.rest_steps == 0
    assert resting.time_s == solved.time_s
    a, b = resting.truth(), solved.truth()
    # The solver's creep over the 2 s (the box turns at ~2.5e-5 rad/s on its own) is 2e-5 m.
    assert np.abs(a.cable_points - b.cable_points).max() < 1e-4
    assert np.abs(a.box.position - b.box.position).max() < 1e-4
    for name in ("cf1", "cf2"):
        assert np.abs(a.vehicles[name].position - b.vehicles[name].position).max() < 1e-4
    # Frames keep coming at rest, their poses those of the still world.
    frame = resting.step_to_next_frame()
    assert frame.time_s == pytest.approx(resting.time_s, abs=resting._dt)
    assert np.abs(np.subtract(frame.poses["box"].position, a.box.position)).max() < 1e-12


def test_a_world_at_rest_wakes_when_a_motor_starts(build_lab) -> None:
    lab = build_lab(make_mission())
    lab.run_for(1.0)
    resting = lab.rest_steps
    assert resting > 0
    for name in ("cf1", "cf2"):
        lab.vehicle(name).arm()
        assert lab.vehicle(name).takeoff(0.5, 2.0)
    lab.run_for(2.5)
    assert lab.rest_steps == resting  # the solver ran every step the motors were on
    for name in ("cf1", "cf2"):
        assert lab.truth().vehicles[name].position[2] == pytest.approx(0.5, abs=0.03)


def test_the_solver_runs_while_anything_moves(build_lab) -> None:
    """The watchdog cuts the motors in flight: the quads fall, the cable whips and rolls on
    the floor for seconds. The lab rests only once everything has stopped, and a frame it
    rested through shows the world exactly as the frame before."""
    lab = flying_lab(build_lab)
    before, rested, moved_fast, steps = lab.truth(), 0, 0, lab._steps
    while lab.time_s < 12.0:  # no setpoints: level out, lock, fall, settle
        lab.step_to_next_frame()
        truth = lab.truth()
        moved = max(
            np.abs(truth.cable_points - before.cable_points).max(),
            np.abs(truth.box.position - before.box.position).max(),
        )
        if lab.rest_steps - rested == lab._steps - steps:  # rested the whole frame
            assert moved == 0.0
        if moved > 1e-3 and not lab.vehicle("cf1").status.flying:  # > 0.1 m/s, motors off
            moved_fast += 1
            assert lab.rest_steps == rested
        before, rested, steps = truth, lab.rest_steps, lab._steps
    assert moved_fast > 10
    assert lab.rest_steps > 0
    assert max(v.position[2] for v in lab.truth().vehicles.values()) < 0.03
