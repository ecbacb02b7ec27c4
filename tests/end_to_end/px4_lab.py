"""Free ports and a MAVLink mission for a served PX4 lab (the end-to-end tests, the bench).

Ports are chosen at run time (bound to port 0, released), so several labs run side by side.
"""

from __future__ import annotations

import socket
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def free_udp_port(block: int = 1) -> int:
    """A UDP port such that it and the ``block - 1`` after it are free now."""
    for _ in range(100):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            first = probe.getsockname()[1]
        if first + block - 1 > 65535:
            continue
        try:
            for port in range(first, first + block):
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                    s.bind(("127.0.0.1", port))
        except OSError:
            continue
        return first
    raise RuntimeError("no free UDP ports")


def px4_mission(mission: str, out: Path, vehicle_port: int, command_port: int) -> Path:
    """A shipped mission flown by the mavlink driver at ``vehicle_port`` (cf1; cf2 the next)
    with its OptiTrack at ``command_port``, written to ``out``."""
    data = yaml.safe_load((ROOT / "missions" / f"{mission}.yaml").read_text())
    data["fleet"]["driver"] = "mavlink"
    for index, vehicle in enumerate(data["fleet"]["vehicles"]):
        vehicle["uri"] = f"udpout:127.0.0.1:{vehicle_port + index}"
    data["mocap"].update(kind="optitrack", host=f"127.0.0.1:{command_port}")
    out.write_text(yaml.safe_dump(data))
    return out
