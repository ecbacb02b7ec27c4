"""`catenary sim serve`: the command-line side of the simulated lab on the network.

Loads the mission, builds :class:`sim.serve.LabHost`, prints where each endpoint listens and
how to fly it, serves until Ctrl-C, and prints what it did. Bad input (the mission, a busy
port, a malformed drill) is one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import asyncio
import sys

from groundstation.mission import MissionError, load_mission


def sim_serve(args: argparse.Namespace) -> int:
    """Run `catenary sim serve` with parsed arguments; returns the exit code."""
    try:
        mission = load_mission(args.mission).mission
    except MissionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from sim.serve import LabHost, parse_cut, serve

    try:
        cut = parse_cut(args.close_link) if args.close_link else None
    except ValueError as exc:
        print(f"error: --close-link: {exc}", file=sys.stderr)
        return 2
    host = LabHost(
        mission,
        seed=args.seed,
        host=args.host,
        crtp_first_port=args.crtp_port,
        natnet_ports=(args.natnet_command_port, args.natnet_data_port),
        cut=cut,
    )
    try:
        asyncio.run(serve(host, _ready))
    except OSError as exc:
        ports = f"{args.crtp_port}-{args.crtp_port + 1}, {args.natnet_command_port}"
        print(
            f"error: cannot serve the simulated lab on {args.host} (UDP ports {ports}): "
            f"{exc.strerror or exc}",
            file=sys.stderr,
        )
        return 2
    stats = host.stats
    truth = host.final_truth
    for name, emulator in host.emulators.items():
        s = emulator.stats
        words = f"{name}: {s.datagrams_in} datagrams in, {s.ignored} ignored as unusable"
        if name in stats.links_cut:
            words += ", link cut by the drill"
        if truth is not None:
            vehicle = truth.vehicles[name]
            words += f"; ended at z {vehicle.position[2]:.2f} m, thrust {vehicle.thrust_n:.2f} N"
        print(words)
    print(
        f"served {stats.frames} frames ({stats.frames / host.mission.mocap.rate_hz:.1f} s), "
        f"{stats.late_frames} late, worst {stats.worst_lateness_s * 1e3:.1f} ms"
    )
    return 0


def _ready(host: object) -> None:
    from sim.serve import LabHost

    assert isinstance(host, LabHost)
    mission = host.mission
    print(f"simulated lab for {mission.name} on {host.host} (Ctrl-C to stop):")
    for name, port in host.ports.items():
        print(f"  {name}    udp://{host.host}:{port}  (Crazyflie, CRTP over UDP)")
    bodies = ", ".join(f"{name}={body}" for name, body in mission.mocap.bodies.items())
    print(
        f"  mocap  optitrack (NatNet 4.1) at {host.host}, command port "
        f"{host.natnet.command_port}, {mission.mocap.rate_hz:g} Hz; bodies {bodies}"
    )
    if host.cut is not None:
        cut = host.cut
        print(f"  drill  {cut.vehicle}'s link closes {cut.after_flying_s:g} s after take-off")
    print("fly it: catenary fly MISSION.yaml --fleet crazyflie", flush=True)
