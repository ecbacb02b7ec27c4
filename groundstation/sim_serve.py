"""`catenary sim serve`: the command-line side of the simulated lab on the network.

Loads the mission, builds :class:`sim.serve.LabHost`, prints where each endpoint listens and
how to fly it, serves until Ctrl-C or SIGTERM (exit 0), and prints what it did. Bad input (the
mission, a busy port, a malformed drill) is one line on stderr and exit 2. Served on an address
other than loopback it warns, as the dashboard does, that anyone on that network can fly the
simulated vehicles. A signal before the lab is served is exit 130 (``groundstation.cli``).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from typing import TYPE_CHECKING

from groundstation import interrupts
from groundstation.exposure import exposure_warning
from groundstation.mission import MissionError, load_mission

if TYPE_CHECKING:
    from sim.serve import LabHost


def sim_serve(args: argparse.Namespace) -> int:
    """Run `catenary sim serve` with parsed arguments; returns the exit code."""
    try:
        mission = load_mission(args.mission).mission
    except MissionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from sim.serve import LabHost, parse_cut, parse_drop

    try:
        cut = parse_cut(args.close_link) if args.close_link else None
    except ValueError as exc:
        print(f"error: --close-link: {exc}", file=sys.stderr)
        return 2
    drops: dict[str, frozenset[str]] = {}
    try:
        for text in args.drop:
            name, kinds = parse_drop(text)
            drops[name] = drops.get(name, frozenset()) | kinds
    except ValueError as exc:
        print(f"error: --drop: {exc}", file=sys.stderr)
        return 2
    host = LabHost(
        mission,
        seed=args.seed,
        host=args.host,
        crtp_first_port=args.crtp_port,
        natnet_ports=(args.natnet_command_port, args.natnet_data_port),
        cut=cut,
        protocol=args.protocol,
        mavlink_first_port=args.mavlink_port,
        drops=drops,
    )
    host.on_events = _print_events
    try:
        asyncio.run(_serve_until_signalled(host))
    except OSError as exc:
        first = host.ports["cf1"]
        ports = f"{first}-{first + 1}, {args.natnet_command_port}"
        print(
            f"error: cannot serve the simulated lab on {args.host} (UDP ports {ports}): "
            f"{exc.strerror or exc}",
            file=sys.stderr,
        )
        return 2
    with interrupts.deferred():  # served: a late signal only waits for the report
        _print_stats(host)
    return 0


def _print_events(events: list[tuple[str, str]]) -> None:
    """What the simulated vehicles say (a PX4's STATUSTEXTs), one line each, as they say it."""
    for name, text in events:
        print(f"{name}: {text}", flush=True)


def _print_stats(host: LabHost) -> None:
    """What each emulated vehicle received and where it ended; the frames served."""
    stats = host.stats
    truth = host.final_truth
    for name, emulator in host.emulators.items():
        s = emulator.stats
        words = f"{name}: {s.datagrams_in} datagrams in, {s.ignored} ignored as unusable"
        if name in stats.links_cut:
            words += ", link cut by the drill"
        commander = getattr(emulator, "commander", None)
        if commander is not None:  # a PX4: say whether it is still armed
            words += ", armed" if commander.armed else ", disarmed"
        if truth is not None:
            vehicle = truth.vehicles[name]
            words += f"; ended at z {vehicle.position[2]:.2f} m, thrust {vehicle.thrust_n:.2f} N"
        print(words)
    print(
        f"served {stats.frames} frames ({stats.frames / host.mission.mocap.rate_hz:.1f} s), "
        f"{stats.late_frames} late, worst {stats.worst_lateness_s * 1e3:.1f} ms"
    )


async def _serve_until_signalled(host: LabHost) -> None:
    """Serve until SIGINT or SIGTERM (routed to the loop by a thread-safe call)."""
    from sim.serve import serve

    interrupts.raise_lost()  # not serving after a Ctrl-C that an import swallowed
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    with interrupts.redirected(lambda _signum: loop.call_soon_threadsafe(stop.set)):
        await serve(host, _ready, stop)


def _ready(host: LabHost) -> None:
    """The banner: where each endpoint listens and how to fly it."""
    mission = host.mission
    print(f"simulated lab for {mission.name} on {host.host} (Ctrl-C to stop):")
    for name, port in host.ports.items():
        if host.protocol == "mavlink":
            words = f"udpout:{host.host}:{port}  (PX4, MAVLink 2 over UDP, system id "
            words += f"{host.emulators[name].system_id})"  # type: ignore[union-attr]
        else:
            words = f"udp://{host.host}:{port}  (Crazyflie, CRTP over UDP)"
        print(f"  {name}    {words}")
    bodies = ", ".join(f"{name}={body}" for name, body in mission.mocap.bodies.items())
    print(
        f"  mocap  optitrack (NatNet 4.1) at {host.host}, command port "
        f"{host.natnet.command_port}, {mission.mocap.rate_hz:g} Hz; bodies {bodies}"
    )
    if host.cut is not None:
        cut = host.cut
        print(f"  drill  {cut.vehicle}'s link closes {cut.after_flying_s:g} s after take-off")
    for name, emulator in host.emulators.items():
        for kind in sorted(getattr(emulator, "drop", ())):
            print(f"  drill  {name}'s link loses every {kind}")
    warning = exposure_warning(
        host.host, "fly the simulated vehicles and read its mocap", "the simulated lab"
    )
    if warning:
        print(warning, file=sys.stderr, flush=True)
    fleet = "mavlink" if host.protocol == "mavlink" else "crazyflie"
    print(f"fly it: catenary fly MISSION.yaml --fleet {fleet}", flush=True)
