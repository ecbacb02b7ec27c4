"""The `catenary` command line.

Exit codes (DESIGN.md): 0 success, 1 mission failed or aborted by safety, 2 bad input,
130 interrupted by the user, 141 stdout's reader went away (``| head``; quiet, as a command
killed by SIGPIPE: :mod:`groundstation.output`). Errors a user can cause print one line,
``error: where: what``, never a traceback: argparse's own errors too (:class:`Parser`), and
every flag is checked while parsing (:mod:`groundstation.flags`), before anything starts — a
flight log given where a mission is expected included. A command without its sub-command
lists them on stderr, exit 2.

SIGINT and SIGTERM are caught from the first line of :func:`main` on, before the heavy imports
(pydantic, PyBullet, viser: they happen inside the handlers), so an early Ctrl-C or SIGTERM is
exit 130 and one line ``interrupted by SIGINT before take-off``, not a traceback or a death
by signal. Flying and serving route the signals to a landing or a stop instead.
"""

from __future__ import annotations

import argparse
import gc
import os
import re
import sys
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import NoReturn

from groundstation import __version__, flags, interrupts
from groundstation.flags import FlagError
from groundstation.output import EXIT_BROKEN_PIPE, discard_stdout

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
BLAS_THREADS = "OPENBLAS_NUM_THREADS"
"""numpy's OpenBLAS reads its thread count from this variable when numpy is first imported."""
MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The first bytes of an MCAP file (a flight log), finished or cut by a crash."""


def _list_commands(parser: argparse.ArgumentParser, _args: argparse.Namespace) -> int:
    """A command without its sub-command: the sub-commands on stderr, and exit 2 (bad input,
    as argparse's own usage errors; ``--help`` prints the same on stdout with exit 0)."""
    print(parser.format_help(), end="", file=sys.stderr)
    return EXIT_BAD_INPUT


def _is_flight_log(path: Path) -> bool:
    """A file named ``*.mcap`` or a regular file starting with MCAP's magic bytes (unreadable:
    no). Only a regular file is opened: a FIFO would block (the loader refuses it in words)."""
    if path.suffix == ".mcap":
        return True
    try:
        if not path.is_file():
            return False
        with path.open("rb") as file:
            return file.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def _check_mission_file(args: argparse.Namespace) -> None:
    """A flight log where a mission is expected gets told how to replay it, before any import.

    Raises:
        FlagError: ``args.mission`` is a flight log.
    """
    if _is_flight_log(Path(args.mission)):
        raise FlagError(
            args.mission,
            f"this is a flight log, not a mission: replay it with 'catenary replay {args.mission}'",
        )


def _check(args: argparse.Namespace) -> int:
    """Validate a mission, print what it will do and what physics says about it."""
    from groundstation.mission import MissionError, load_mission
    from groundstation.mission.semantics import physics_warnings
    from groundstation.mission.summary import describe_mission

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


def _fly(args: argparse.Namespace) -> int:
    """Fly a mission; see groundstation.fly_command (its first line) and groundstation.flight."""
    from groundstation.fly_command import fly  # the mission's imports; PyBullet after its line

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


def _check_sim_serve(args: argparse.Namespace) -> None:
    """One port per vehicle from --crtp-port (or --mavlink-port) on, clear of the NatNet port;
    --drop only with the MAVLink protocol."""
    from groundstation.types import VEHICLES

    _check_mission_file(args)
    flag = "--crtp-port" if args.protocol == "crtp" else "--mavlink-port"
    first = args.crtp_port if args.protocol == "crtp" else args.mavlink_port
    block = flags.check_port_block(flag, first, len(VEHICLES))
    flags.check_distinct("--natnet-command-port", args.natnet_command_port, flag, block)
    if args.drop and args.protocol != "mavlink":
        raise FlagError("--drop", "drills a MAVLink link: use it with --protocol mavlink")


def _sim_serve(args: argparse.Namespace) -> int:
    """Serve the simulated lab in real time: Crazyflies over CRTP/UDP, mocap over NatNet."""
    from groundstation.sim_serve import sim_serve

    return sim_serve(args)


def _report(args: argparse.Namespace) -> int:
    """Figures (PNG) and metrics (JSON) of a flight."""
    from groundstation.logs.reader import LogReadError
    from groundstation.logs.report import ReportError, default_report_dir, write_report

    out = args.output or default_report_dir(args.file)
    try:
        written = write_report(args.file, out)
    except (LogReadError, ReportError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"report of {args.file} in {out}:")
    for path in written:
        print(f"  {path}")
    return EXIT_OK


def _check_sweep(args: argparse.Namespace) -> None:
    """``sweep report DIR -o OUT`` or ``sweep FILE [...]``, each with only its own flags."""
    if args.file == "report":
        if args.results is None or args.output is None:
            raise FlagError("sweep report", "give the sweep's folder and -o OUT")
        args.handler = _sweep_report
        return
    if args.results is not None:
        raise FlagError("sweep", f"one sweep file or mission at a time, not {args.results!r}")
    _check_mission_file(argparse.Namespace(mission=args.file))
    if args.vary and (args.seeds is None or args.output is None):
        raise FlagError("--vary", "a mission sweep needs --seeds N and -o DIR")
    if args.seeds is not None and not args.vary:
        raise FlagError("--seeds", "only with --vary (a sweep file says its seeds)")
    if args.cluster is not None and args.workers is not None:
        raise FlagError("--workers", "the cluster has its own workers; not with --cluster")


def _sweep(args: argparse.Namespace) -> int:
    """Fly a sweep; see groundstation.sweep."""
    from groundstation.sweep.command import sweep

    return sweep(args)


def _sweep_report(args: argparse.Namespace) -> int:
    """Figures and summary of a sweep's results."""
    from groundstation.sweep.command import report

    return report(args)


class Parser(argparse.ArgumentParser):
    """argparse, with its errors as one line ``error: --flag: what is wrong`` and exit 2
    (argparse prints the usage and ``prog: error: argument --flag: ...``)."""

    def error(self, message: str) -> NoReturn:
        match = re.fullmatch(r"argument ([^:]+): (.*)", message, re.DOTALL)
        where, what = match.groups() if match else (self.prog, message)
        self.exit(EXIT_BAD_INPUT, f"error: {where}: {what}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command (each checks its flags' values)."""
    parser = Parser(
        prog="catenary",
        description="Fly a catenary robot (two quadrotors and a cable) to drag and roll boxes.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.set_defaults(handler=partial(_list_commands, parser))
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    check = commands.add_parser("check", help="validate a mission and print what it will do")
    check.add_argument("mission", metavar="MISSION.yaml")
    check.set_defaults(handler=_check, check_flags=_check_mission_file)

    fly = commands.add_parser("fly", help="fly a mission (the simulated lab by default)")
    fly.add_argument("mission", metavar="MISSION.yaml")
    fly.add_argument(
        "--fleet", choices=("sim", "crazyflie", "mavlink"), help="override the mission's driver"
    )
    fly.add_argument(
        "--speed",
        type=flags.speed,
        default=1.0,
        metavar="realtime|max|FACTOR",
        help="pace of the simulated lab: realtime, max or a factor 0.01-1000 (default realtime)",
    )
    fly.add_argument("--headless", action="store_true", help="no dashboard")
    fly.add_argument("--seed", type=flags.seed, default=0, help="seed of the simulated mocap noise")
    log_or_not = fly.add_mutually_exclusive_group()
    log_or_not.add_argument(
        "--log", type=flags.output_file, metavar="FILE.mcap", help="flight log file"
    )
    log_or_not.add_argument("--no-log", action="store_true", help="do not record a flight log")
    fly.add_argument(
        "--metrics", type=flags.output_file, metavar="FILE.json", help="write the flight's metrics"
    )
    fly.add_argument(
        "--dashboard-host",
        default="127.0.0.1",
        metavar="HOST",
        help="address the dashboard listens on (default 127.0.0.1: this machine only)",
    )
    fly.add_argument("--dashboard-port", type=flags.port, default=8080, metavar="PORT")
    fly.add_argument(
        "--autostart",
        action="store_true",
        help="with the dashboard: fly at once instead of waiting for its Start button, "
        "and exit when the flight ends",
    )
    fly.add_argument(
        "--quiet",
        action="store_true",
        help="no progress: print only the dashboard's address, the log's path, the final "
        "table and the outcome",
    )
    fly.set_defaults(handler=_fly, check_flags=_check_mission_file, interrupted="before take-off")

    log = commands.add_parser("log", help="flight logs: info, recover")
    log.set_defaults(handler=partial(_list_commands, log))
    log_commands = log.add_subparsers(dest="log_command", metavar="LOG_COMMAND")
    info = log_commands.add_parser("info", help="duration, channels, phases, metrics of a log")
    info.add_argument("file", metavar="FILE.mcap")
    info.set_defaults(handler=_log_info)
    salvage = log_commands.add_parser("recover", help="salvage a log cut by a crash")
    salvage.add_argument("broken", metavar="BROKEN.mcap")
    salvage.add_argument("out", type=flags.output_file, metavar="OUT.mcap")
    salvage.set_defaults(handler=_log_recover)

    replay = commands.add_parser("replay", help="the dashboard, driven by a recorded flight")
    replay.add_argument("file", metavar="FILE.mcap")
    replay.add_argument("--dashboard-host", default="127.0.0.1", metavar="HOST")
    replay.add_argument("--dashboard-port", type=flags.port, default=8080, metavar="PORT")
    replay.set_defaults(handler=_replay)

    sim = commands.add_parser("sim", help="the simulated lab: serve")
    sim.set_defaults(handler=partial(_list_commands, sim))
    sim_commands = sim.add_subparsers(dest="sim_command", metavar="SIM_COMMAND")
    serve = sim_commands.add_parser(
        "serve",
        help="the simulated lab in real time: Crazyflies on CRTP (or PX4 on MAVLink) over "
        "UDP, mocap on NatNet",
    )
    serve.add_argument("mission", metavar="MISSION.yaml")
    serve.add_argument(
        "--seed", type=flags.seed, default=0, help="seed of the simulated mocap noise"
    )
    serve.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to serve on (default 127.0.0.1: this machine only)",
    )
    serve.add_argument(
        "--protocol",
        choices=("crtp", "mavlink"),
        default="crtp",
        help="the vehicles' protocol: crtp (Crazyflies, for cflib) or mavlink (PX4, for "
        "pymavlink); default crtp",
    )
    serve.add_argument(
        "--crtp-port", type=flags.port, default=19850, help="cf1's UDP port (cf2: +1)"
    )
    serve.add_argument(
        "--mavlink-port",
        type=flags.port,
        default=14540,
        help="with --protocol mavlink: cf1's UDP port, system id 1 (cf2: +1, system id 2)",
    )
    serve.add_argument("--natnet-command-port", type=flags.port, default=1510)
    serve.add_argument(
        "--natnet-data-port",
        type=flags.port,
        default=1511,
        help="the client's port the frames go to",
    )
    serve.add_argument(
        "--close-link",
        metavar="NAME@SECONDS",
        help="failure drill: close that vehicle's socket after it has flown SECONDS",
    )
    serve.add_argument(
        "--drop",
        metavar="NAME:WHAT",
        action="append",
        default=[],
        help="failure drill (mavlink): that vehicle's link loses every message of WHAT: "
        "setpoints or mocap; may be repeated",
    )
    serve.set_defaults(
        handler=_sim_serve, check_flags=_check_sim_serve, interrupted="before the lab was served"
    )

    sweep = commands.add_parser(
        "sweep",
        help="fly a mission over a grid of parameters and seeds (or: sweep report DIR -o OUT)",
        usage="%(prog)s SWEEP.yaml [-o DIR] [--workers N | --cluster ADDRESS] [--resume] "
        "[--logs]\n       %(prog)s MISSION.yaml --vary KEY=V1,V2,... [--vary ...] --seeds N "
        "-o DIR\n       %(prog)s report DIR -o OUT",
    )
    sweep.add_argument("file", metavar="SWEEP.yaml|MISSION.yaml|report")
    sweep.add_argument("results", nargs="?", metavar="DIR", help="with report: the sweep's folder")
    sweep.add_argument(
        "-o", "--output", metavar="DIR", help="results folder (with report: the report's)"
    )
    sweep.add_argument(
        "--workers", type=flags.count, metavar="N", help="flights at once (default: every core)"
    )
    sweep.add_argument("--cluster", metavar="ADDRESS", help="a Dask scheduler, as tcp://HOST:PORT")
    sweep.add_argument(
        "--resume", action="store_true", help="skip the flights already in DIR/results.csv"
    )
    sweep.add_argument("--logs", action="store_true", help="keep each flight's log in DIR/logs")
    sweep.add_argument(
        "--vary",
        action="append",
        metavar="KEY=V1,V2,...",
        help="with a mission: a mission key and its values (a grid over every --vary)",
    )
    sweep.add_argument(
        "--seeds", type=flags.count, metavar="N", help="with --vary: seeds 0..N-1 at every point"
    )
    sweep.set_defaults(handler=_sweep, check_flags=_check_sweep, interrupted="during the sweep")

    report = commands.add_parser("report", help="figures (PNG) and metrics (JSON) of a flight")
    report.add_argument("file", metavar="FILE.mcap")
    report.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        help="folder to write into (default: FILE-report beside FILE.mcap)",
    )
    report.set_defaults(handler=_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    interrupts.install()  # first: the imports below take seconds
    # The station's linear algebra is 3-vectors and small fits: OpenBLAS's extra threads never
    # get work, but each one spins ~0.1 s of CPU after numpy loads, taken from the log process
    # or the other flights of a sweep. A user's own setting is kept.
    os.environ.setdefault(BLAS_THREADS, "1")
    args: argparse.Namespace | None = None
    try:
        args = build_parser().parse_args(argv)
        if hasattr(args, "check_flags"):
            args.check_flags(args)
        code = args.handler(args)
        interrupts.raise_lost()  # a signal whose exception a finalizer or a library swallowed
        sys.stdout.flush()  # here, not at exit: a reader gone (`| head`) is caught below
        return code
    except BrokenPipeError:  # stdout's reader went away; Python's documented handling
        discard_stdout()
        return EXIT_BROKEN_PIPE
    except FlagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        by = exc.signal_name if isinstance(exc, interrupts.Interrupted) else "SIGINT"
        when = getattr(args, "interrupted", None)
        print(f"interrupted by {by}" + (f" {when}" if when else ""), file=sys.stderr)
        return EXIT_INTERRUPTED


def run() -> NoReturn:
    """The console script: :func:`main`, then exit with its code, leaving the heap as it is.

    The interpreter's last garbage collections at exit walk every object numpy, pydantic,
    PyBullet and the flight left behind: 0.1–0.15 s after the last line, a twentieth of a
    hover flown at full speed, and paid by every flight of a sweep. Frozen, the objects are
    not walked; the exit handlers still run and the standard streams are still flushed.
    Not in :func:`main`, which tests call in their own process.
    """
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    run()
