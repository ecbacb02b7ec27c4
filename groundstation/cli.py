"""The `catenary` command line.

Exit codes (DESIGN.md): 0 success, 1 mission failed or aborted by safety, 2 bad input,
130 interrupted by the user. Errors a user can cause print one line, ``error: where: what``,
never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from groundstation import __version__
from groundstation.mission import MissionError, load_mission
from groundstation.mission.semantics import physics_warnings
from groundstation.mission.summary import describe_mission

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _check(args: argparse.Namespace) -> int:
    """Validate a mission, print what it will do and what physics says about it."""
    try:
        loaded = load_mission(args.mission)
    except MissionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for line in describe_mission(loaded.mission):
        print(line)
    warnings = physics_warnings(loaded)
    for warning in warnings:
        print(f"warning: {warning}")
    count = f"{len(warnings)} warning" + ("" if len(warnings) == 1 else "s")
    print(f"ok: {args.mission} is valid ({count})")
    return EXIT_OK


def _speed(text: str) -> float | None:
    """--speed: realtime (1.0), max (None), or a positive factor."""
    if text == "realtime":
        return 1.0
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not realtime, max or a number") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"speed must be positive, got {text}")
    return value


def _fly(args: argparse.Namespace) -> int:
    """Fly a mission; see groundstation.flight for the loop."""
    from groundstation.flight import fly  # heavy imports (PyBullet) only when flying

    return fly(args)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(
        prog="catenary",
        description="Fly a catenary robot (two quadrotors and a cable) to drag and roll boxes.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    check = commands.add_parser("check", help="validate a mission and print what it will do")
    check.add_argument("mission", metavar="MISSION.yaml")
    check.set_defaults(handler=_check)

    fly = commands.add_parser("fly", help="fly a mission (the simulated lab by default)")
    fly.add_argument("mission", metavar="MISSION.yaml")
    fly.add_argument(
        "--fleet", choices=("sim", "crazyflie", "mavlink"), help="override the mission's driver"
    )
    fly.add_argument(
        "--speed",
        type=_speed,
        default=1.0,
        metavar="realtime|max|FACTOR",
        help="pace of the simulated lab (default realtime)",
    )
    fly.add_argument("--headless", action="store_true", help="no dashboard")
    fly.add_argument("--seed", type=int, default=0, help="seed of the simulated mocap noise")
    fly.add_argument("--log", metavar="FILE.mcap", help="flight log file")
    fly.add_argument("--no-log", action="store_true", help="do not record a flight log")
    fly.add_argument("--metrics", metavar="FILE.json", help="write the flight's metrics")
    fly.add_argument("--dashboard-host", default="127.0.0.1")
    fly.add_argument("--dashboard-port", type=int, default=8080)
    fly.add_argument("--quiet", action="store_true", help="print only the final table")
    fly.set_defaults(handler=_fly)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
