"""`catenary sweep`: fly a sweep file (or a mission with ``--vary``), or report on one.

Exit codes: 0 every flight flew to its end (successful or not), 1 some flight ended in an
error (crashed, hung past its timeout, lost its worker: each is a row), 2 bad input (the
sweep, a varied mission, the results folder, an unreachable cluster), 130 interrupted (every
finished row kept; ``--resume`` goes on).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from groundstation.mission import MissionError
from groundstation.output import say
from groundstation.sweep.loader import load_sweep, vary_sweep
from groundstation.sweep.pools import DaskPool, LocalPool, Pool, PoolError, default_workers
from groundstation.sweep.results import RESULTS, ResultsError
from groundstation.sweep.run import run_sweep
from groundstation.sweep.spec import Sweep

EXIT_OK = 0
EXIT_ERRORS = 1
EXIT_BAD_INPUT = 2


def sweep(args: argparse.Namespace) -> int:
    """Run ``catenary sweep`` with parsed (and checked) arguments; returns the exit code."""
    try:
        if args.vary:
            plan = vary_sweep(args.file, args.vary, args.seeds)
        else:
            plan = load_sweep(args.file)
    except MissionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.output) if args.output else Path("sweeps-results") / plan.name
    try:
        pool: Pool = DaskPool(args.cluster) if args.cluster else LocalPool(_workers(args))
    except PoolError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    say(_banner(plan, args))
    try:
        result = run_sweep(plan, out, pool, resume=args.resume, keep_logs=args.logs)
    except ResultsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        pool.close()
    skipped = f", {result.skipped} already there" if result.skipped else ""
    say(
        f"{result.flown} flights flown ({result.failed} failed, {result.errors} errors)"
        f"{skipped}: {out / RESULTS}"
    )
    return EXIT_ERRORS if result.errors else EXIT_OK


def report(args: argparse.Namespace) -> int:
    """``catenary sweep report DIR -o OUT``: figures, table and summary.json of a sweep."""
    from groundstation.sweep.report import SweepReportError, write_sweep_report

    try:
        written = write_sweep_report(Path(args.results), Path(args.output))
    except SweepReportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    say(f"report of {args.results} in {args.output}:", *(f"  {path}" for path in written))
    return EXIT_OK


def _workers(args: argparse.Namespace) -> int:
    return args.workers if args.workers is not None else default_workers()


def _banner(plan: Sweep, args: argparse.Namespace) -> str:
    where = f"on the cluster at {args.cluster}" if args.cluster else f"on {_workers(args)} workers"
    axes = ", ".join(axis.key for axis in plan.axes)
    return f"sweep {plan.name}: {len(plan.flights)} flights over {axes} {where}"
