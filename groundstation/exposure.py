"""Whether an address we listen on is reachable from a network, and the warning to print.

The dashboard (which commands the vehicles) and `catenary sim serve` (which takes commands
for the simulated vehicles and streams its mocap) listen on loopback unless asked; asked for
another address, they say who can then reach them. Standard library only: `sim serve` uses
it without importing the dashboard's web server.
"""

from __future__ import annotations

import ipaddress


def is_loopback(host: str) -> bool:
    """Whether ``host`` is only reachable from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def exposure_warning(
    host: str, power: str = "command the vehicles", service: str = "the dashboard"
) -> str | None:
    """The warning to print when ``service`` listening on ``host`` is reachable from a
    network (anyone there can then ``power``), else None."""
    if is_loopback(host):
        return None
    return (
        f"warning: {service} listens on {host}: anyone who can reach this machine on that "
        f"network can {power}"
    )
