"""`catenary fly` up to its first line: the mission loaded and checked, a real lab's fleet and
mocap set up (not yet connected), and what is about to fly said — then the flight
(:mod:`groundstation.flight`).

The first line comes before the flight is imported and built: the station, its event loop, the
dashboard and the simulated lab (PyBullet and its world) take a second or more, and an
operator should not wait that long to see the command has understood them. This module
therefore imports only the mission files' modules; an error building the lab, the dashboard or
the log after the first line is still one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from groundstation.cli import EXIT_BAD_INPUT
from groundstation.mission import MissionError, load_mission
from groundstation.output import say

if TYPE_CHECKING:
    from groundstation.real_lab import RealLab


def fly(args: argparse.Namespace) -> int:
    """Run `catenary fly` with parsed arguments; returns the exit code."""
    try:
        loaded = load_mission(args.mission)
    except MissionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    mission = loaded.mission
    driver = args.fleet or mission.fleet.driver
    lab = None
    if driver != "sim":
        from drivers.base import DriverError
        from groundstation.real_lab import RealLab

        try:
            lab = RealLab(mission, driver)
        except DriverError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    if not args.quiet:
        say(*banner(mission.name, lab, driver, args))
    from groundstation.flight import fly_mission  # the station, asyncio, PyBullet: see above

    return fly_mission(args, loaded, lab)


def banner(name: str, lab: RealLab | None, driver: str, args: argparse.Namespace) -> list[str]:
    """What is about to fly, where."""
    if lab is None:
        speed = "max" if args.speed is None else f"{args.speed:g}×"
        return [f"flying {name} in the simulated lab (speed {speed}, seed {args.seed})"]
    return [f"flying {name} with the {driver} fleet:", *lab.describe()]
