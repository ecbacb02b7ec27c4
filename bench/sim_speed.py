"""Real-time factor of whole missions and of the simulated lab alone, with the time split.

Whole missions: each shipped mission flown as ``catenary fly MISSION --headless --speed max``
does (the station, the simulated lab, the progress printer, the flight log on or off), in
this process so that its wall time can be split: physics (PyBullet's ``stepSimulation``),
the station's ticks (their compute time), the log (the difference the log makes, flight by
flight), and the rest (the lab's Python: onboard firmware, mocap, drivers; the loop). Beside
it, the whole command as a user runs it, start to end (imports and world building included).

The lab alone: two quads with their onboard firmware at 500 Hz, the cable, the box, mocap at
120 Hz with noise, and full-state setpoints streamed every frame as the station does; hovering
with the cable hanging free, and lifting off with the cable lying on the floor.

Last, the physics of one mission (``--contacts``, drag_semicircle by default) by what the cable
touches after each step: the floor with the quads standing, the floor alone (lifting off,
landing), the box (pressed on it while dragging or rolling, the floor perhaps too), nothing;
and the steps not solved because the world was at rest (one run's count).
Run: python bench/sim_speed.py [--runs N] [--seconds S] [--missions a,b] [--contacts NAME].
Prints tables; not a test.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet

import sim.lab
from drivers.sim import SimBackend
from groundstation.flight import FlightRecorder, ProgressPrinter, open_log
from groundstation.mission import load_mission
from groundstation.reports import TickReport
from groundstation.station import Station
from sim.lab import SimLab
from sim.onboard import FullState
from sim.world import WorldSettings

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "missions" / "drag_semicircle.yaml"
MISSIONS = ("hover", "drag_semicircle", "roll", "drag_then_roll")


class PhysicsTimer:
    """Wraps pybullet.stepSimulation as the lab sees it, adding up the time spent in it."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._step = pybullet.stepSimulation

    def __call__(self, *args: object) -> None:
        start = time.perf_counter()
        self._step(*args)
        self.seconds += time.perf_counter() - start


class ContactPhaseTimer(PhysicsTimer):
    """:class:`PhysicsTimer` that also files each step under what the cable touched after it
    (the contact query is outside the timing)."""

    PHASES = ("floor, quads down", "floor", "box", "free")

    def __init__(self, lab: SimLab) -> None:
        super().__init__()
        self._world = lab.world
        self.steps = dict.fromkeys(self.PHASES, 0)
        self.phase_seconds = dict.fromkeys(self.PHASES, 0.0)
        self.contacts = dict.fromkeys(self.PHASES, 0)

    def __call__(self, *args: object) -> None:
        before = self.seconds
        super().__call__(*args)
        world = self._world
        points = pybullet.getContactPoints(bodyA=world.robot, physicsClientId=world.client)
        cable = [p for p in points if 0 <= p[3] < world.segments]
        if any(p[2] == world.box for p in cable):
            phase = "box"
        elif cable and any(p[3] in (-1, world.segments) for p in points):
            phase = "floor, quads down"
        else:
            phase = "floor" if cable else "free"
        self.steps[phase] += 1
        self.phase_seconds[phase] += self.seconds - before
        self.contacts[phase] += len(points)


def contacts_table(name: str, runs: int) -> None:
    """Physics µs per step of one mission, by what the cable touches (median of runs)."""
    path = ROOT / "missions" / f"{name}.yaml"
    timers = []
    for _ in range(runs):
        mission = load_mission(path).mission
        backend = SimBackend(mission, seed=0, speed=None)
        station = Station(mission, backend.fleet, backend.mocap)
        timer = ContactPhaseTimer(backend.lab)
        sim.lab.pybullet.stepSimulation = timer  # type: ignore[attr-defined]
        try:
            asyncio.run(station.run())
        finally:
            sim.lab.pybullet.stepSimulation = timer._step  # type: ignore[attr-defined]
            backend.close()
        timers.append(timer)
        rested = backend.lab.rest_steps
    print(f"{name + ': the cable on':<26} {'steps':>6} {'µs/step':>8} {'contacts':>8} {'share':>6}")
    total = statistics.median(timer.seconds for timer in timers)
    for phase in ContactPhaseTimer.PHASES:
        steps = timers[0].steps[phase]
        if not steps:
            continue
        seconds = statistics.median(timer.phase_seconds[phase] for timer in timers)
        contacts = timers[0].contacts[phase] / steps
        print(
            f"{phase:<26} {steps:>6} {seconds / steps * 1e6:>8.0f} {contacts:>8.1f} "
            f"{100 * seconds / total:>5.0f}%"
        )
    print(f"{'at rest, not solved':<26} {rested:>6}")
    print(f"(median of {runs} runs; contacts: points between the robot and the rest, a step)")


def hover(lab: SimLab, seconds: float) -> None:
    """Stream hover setpoints above the start positions, frame by frame."""
    targets = [
        FullState((float(p[0]), float(p[1]), 0.6)) for p in lab.truth().cable_points[[0, -1]]
    ]
    end = lab.time_s + seconds
    while lab.time_s < end:
        for name, target in zip(("cf1", "cf2"), targets, strict=True):
            lab.vehicle(name).send_full_state(target)
        lab.step_to_next_frame()


def measure(phase: str, seconds: float) -> tuple[float, float, float]:
    """(real-time factor, physics µs per step, Python µs per step) for one run."""
    mission = load_mission(MISSION).mission
    if phase == "hover":
        starts = (np.array([-0.3, 1.0, 0.6]), np.array([0.3, 1.0, 0.6]))
        lab = SimLab(mission, seed=1, start_positions=starts)
    else:
        lab = SimLab(mission, seed=1)
    for name in ("cf1", "cf2"):
        lab.vehicle(name).arm()
    hover(lab, 0.1)  # settle the first frames outside the timing
    timer = PhysicsTimer()
    sim.lab.pybullet.stepSimulation = timer  # type: ignore[attr-defined]
    try:
        start_sim, start = lab.time_s, time.perf_counter()
        hover(lab, seconds)
        wall = time.perf_counter() - start
        steps = (lab.time_s - start_sim) * lab.settings.physics_rate_hz
    finally:
        sim.lab.pybullet.stepSimulation = timer._step  # type: ignore[attr-defined]
        lab.close()
    return (
        (lab.time_s - start_sim) / wall,
        timer.seconds / steps * 1e6,
        (wall - timer.seconds) / steps * 1e6,
    )


def fly_mission(name: str, log: bool) -> dict[str, float]:
    """One mission flown at full speed in this process: its flight time and wall time split."""
    path = ROOT / "missions" / f"{name}.yaml"
    mission = load_mission(path).mission
    backend = SimBackend(mission, seed=0, speed=None)
    station = Station(mission, backend.fleet, backend.mocap)
    printer = ProgressPrinter(len(station.plan), quiet=True)
    station.transition_subscribers.append(printer.transition)
    station.tick_subscribers.append(printer.tick)
    compute_ms = [0.0]

    def add_compute(report: TickReport) -> None:
        compute_ms[0] += report.compute_ms

    station.tick_subscribers.append(add_compute)
    with tempfile.TemporaryDirectory() as folder:
        recorder = None
        if log:
            sink = open_log(Path(folder) / "flight.mcap", mission, station.plan, path)
            recorder = FlightRecorder(sink, station)
        timer = PhysicsTimer()
        sim.lab.pybullet.stepSimulation = timer  # type: ignore[attr-defined]
        try:
            start = time.perf_counter()
            result = asyncio.run(station.run())
            if recorder is not None:
                recorder.sink.close(result.metrics)  # the log is finished before the end
            wall = time.perf_counter() - start
        finally:
            sim.lab.pybullet.stepSimulation = timer._step  # type: ignore[attr-defined]
            backend.close()
    return {
        "flight_s": result.metrics.duration_s,
        "wall_s": wall,
        "physics_s": timer.seconds,
        "tick_s": compute_ms[0] / 1e3,
    }


def whole_command_s(name: str) -> float:
    """Wall time of `catenary fly MISSION --headless --speed max --quiet`, start to end."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        subprocess.run(
            [sys.executable, "-m", "groundstation.cli", "fly", f"missions/{name}.yaml",
             "--headless", "--speed", "max", "--quiet", "--log", f"{folder}/flight.mcap"],
            cwd=ROOT, check=True, capture_output=True,
        )  # fmt: skip
    return time.perf_counter() - start


def missions_table(names: list[str], runs: int) -> None:
    """Whole missions, log off and on: real-time factor and where the wall time went."""
    print(
        f"{'mission':<16} {'flight s':>8} {'× no log':>8} {'× log':>6} {'physics':>8} "
        f"{'ticks':>6} {'log':>5} {'rest':>5} {'command s':>10}"
    )
    for name in names:
        # In pairs, each flight with the log right after one without: the machine's drift
        # over a block of runs would otherwise read as the log's cost (or as a gain).
        pairs = [(fly_mission(name, log=False), fly_mission(name, log=True)) for _ in range(runs)]
        off, on = [first for first, _ in pairs], [second for _, second in pairs]
        command = statistics.median(whole_command_s(name) for _ in range(runs))

        def median(runs: list[dict[str, float]], key: str) -> float:
            return statistics.median(run[key] for run in runs)

        flight = median(on, "flight_s")
        wall_off, wall_on = median(off, "wall_s"), median(on, "wall_s")
        # Physics and ticks from the flights without the log: with it, the log's threads take
        # the GIL in the middle of ticks, and that wait is the log's cost, not the tick's.
        physics, ticks = median(off, "physics_s"), median(off, "tick_s")
        logging = statistics.median(second["wall_s"] - first["wall_s"] for first, second in pairs)
        rest = wall_off - physics - ticks
        shares = [100.0 * part / wall_on for part in (physics, ticks, logging, rest)]
        split = " ".join(
            f"{share:>{width}.0f}%" for share, width in zip(shares, (7, 5, 4, 4), strict=True)
        )
        print(
            f"{name:<16} {flight:>8.1f} {flight / wall_off:>8.1f} {flight / wall_on:>6.1f} "
            f"{split} {command:>10.1f}"
        )
    print(
        f"(median of {runs} runs; shares of the wall time with the log on — physics, ticks and "
        "rest as flown without it, log the time it adds, paired run by run; 'command s' is "
        "`catenary fly MISSION --headless --speed max --quiet` start to end, log on)\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--missions", default=",".join(MISSIONS))
    parser.add_argument("--contacts", default="drag_semicircle")
    args = parser.parse_args()
    missions_table([name for name in args.missions.split(",") if name], args.runs)
    print(f"{'lab alone':<34} {'real-time ×':>11} {'physics µs/step':>16} {'python µs/step':>15}")
    for phase, label, seconds in (
        ("hover", "flying, cable hanging free", args.seconds),
        ("liftoff", "lift-off, cable on the floor", 1.0),
    ):
        runs = [measure(phase, seconds) for _ in range(args.runs)]
        rtf, physics, python = (statistics.median(column) for column in zip(*runs, strict=True))
        print(f"{label:<34} {rtf:>11.1f} {physics:>16.0f} {python:>15.0f}")
    segments = WorldSettings().cable_segments
    print(f"(median of {args.runs} runs; physics 500 Hz, {segments} cable segments, mocap 120 Hz)")
    print()
    contacts_table(args.contacts, args.runs)


if __name__ == "__main__":
    main()
