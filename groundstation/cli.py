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


def _log_info(args: argparse.Namespace) -> int:
    """Summarise a flight log (works on a crashed one too)."""
    from groundstation.logs.info import format_info, log_info
    from groundstation.logs.recover import LogError

    try:
        print(format_info(log_info(args.file)))
    except LogError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _log_recover(args: argparse.Namespace) -> int:
    """Salvage every complete chunk of a torn log into a valid file."""
    from groundstation.logs.recover import LogError, recover

    try:
        result = recover(args.broken, args.out)
    except LogError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    tail = f"; the file ended with: {result.tail_error}" if result.tail_error else ""
    print(
        f"recovered {result.messages} messages on {result.channels} channels "
        f"({result.duration_s:.1f} s of flight) into {args.out}{tail}"
    )
    return EXIT_OK


def _replay(args: argparse.Namespace) -> int:
    """Serve the dashboard over a flight log until Ctrl-C."""
    from groundstation.dashboard.replay import replay

    return replay(args)


def _sim_serve(args: argparse.Namespace) -> int:
    """Serve the simulated lab in real time: Crazyflies over CRTP/UDP, mocap over NatNet."""
    from groundstation.sim_serve import sim_serve

    return sim_serve(args)


def _report(args: argparse.Namespace) -> int:
    """Figures (PNG) and metrics (JSON) of a flight."""
    from groundstation.logs.reader import LogReadError
    from groundstation.logs.report import ReportError, write_report

    try:
        written = write_report(args.file, args.output)
    except (LogReadError, ReportError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for path in written:
        print(path)
    return EXIT_OK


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
    fly.add_argument(
        "--dashboard-host",
        default="127.0.0.1",
        metavar="HOST",
        help="address the dashboard listens on (default 127.0.0.1: this machine only)",
    )
    fly.add_argument("--dashboard-port", type=int, default=8080, metavar="PORT")
    fly.add_argument(
        "--autostart",
        action="store_true",
        help="with the dashboard: fly at once instead of waiting for its Start button, "
        "and exit when the flight ends",
    )
    fly.add_argument("--quiet", action="store_true", help="print only the final table")
    fly.set_defaults(handler=_fly)

    log = commands.add_parser("log", help="flight logs: info, recover")
    log_commands = log.add_subparsers(dest="log_command", required=True, metavar="LOG_COMMAND")
    info = log_commands.add_parser("info", help="duration, channels, phases, metrics of a log")
    info.add_argument("file", metavar="FILE.mcap")
    info.set_defaults(handler=_log_info)
    salvage = log_commands.add_parser("recover", help="salvage a log cut by a crash")
    salvage.add_argument("broken", metavar="BROKEN.mcap")
    salvage.add_argument("out", metavar="OUT.mcap")
    salvage.set_defaults(handler=_log_recover)

    replay = commands.add_parser("replay", help="the dashboard, driven by a recorded flight")
    replay.add_argument("file", metavar="FILE.mcap")
    replay.add_argument("--dashboard-host", default="127.0.0.1", metavar="HOST")
    replay.add_argument("--dashboard-port", type=int, default=8080, metavar="PORT")
    replay.set_defaults(handler=_replay)

    sim = commands.add_parser("sim", help="the simulated lab: serve")
    sim_commands = sim.add_subparsers(dest="sim_command", required=True, metavar="SIM_COMMAND")
    serve = sim_commands.add_parser(
        "serve",
        help="the simulated lab in real time: Crazyflies on CRTP over UDP, mocap on NatNet",
    )
    serve.add_argument("mission", metavar="MISSION.yaml")
    serve.add_argument("--seed", type=int, default=0, help="seed of the simulated mocap noise")
    serve.add_argument("--host", default="127.0.0.1", help="address to serve on")
    serve.add_argument("--crtp-port", type=int, default=19850, help="cf1's UDP port (cf2: +1)")
    serve.add_argument("--natnet-command-port", type=int, default=1510)
    serve.add_argument("--natnet-data-port", type=int, default=1511)
    serve.add_argument(
        "--close-link",
        metavar="NAME@SECONDS",
        help="failure drill: close that vehicle's socket after it has flown SECONDS",
    )
    serve.set_defaults(handler=_sim_serve)

    report = commands.add_parser("report", help="figures (PNG) and metrics (JSON) of a flight")
    report.add_argument("file", metavar="FILE.mcap")
    report.add_argument("-o", "--output", required=True, metavar="DIR")
    report.set_defaults(handler=_report)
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
