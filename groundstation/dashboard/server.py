"""Starting and stopping the dashboard's web server (viser) safely.

viser binds every interface by default, moves silently to the next port when one is busy,
and offers a share button that tunnels the page to a public relay. None of that is right for
a page that commands vehicles: we bind where asked (loopback by default), refuse a busy port
with an error naming it, and hide the share button. Every server is guarded
(:mod:`~.viser_guard`): only its own page may connect, only well-formed messages for its live
controls reach viser, and with an operator token only the page opened with it commands.
viser's own banner is not printed; the CLI prints the address.
"""

from __future__ import annotations

import contextlib
import io
import json
import socket

import viser

from groundstation.dashboard.viser_guard import (
    ClientGuard,
    UntestedViserError,
    check_viser,
    run_in_pages,
)
from groundstation.exposure import exposure_warning as _exposure_warning
from groundstation.exposure import is_loopback as is_loopback

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


class DashboardError(Exception):
    """The dashboard cannot be served; the message says why, in one line."""


COMMAND_POWER = (
    "watch the flight, and with the printed address and its token (sent in clear over http) "
    "command the vehicles"
)


def exposure_warning(host: str, power: str = COMMAND_POWER) -> str | None:
    """The warning to print when the dashboard is reachable from a network, else None."""
    return _exposure_warning(host, power)


def url_of(host: str, port: int) -> str:
    """The dashboard's address for people (any-address shown as this machine)."""
    if host in ("0.0.0.0", "::", ""):
        host = "127.0.0.1"
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def _check_free(host: str, port: int) -> None:
    """Raise :class:`DashboardError` if ``host:port`` cannot be bound now."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        # As the web server will bind: a port in TIME_WAIT is free to take.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            if exc.errno in (98, 48, 10048):  # EADDRINUSE on Linux, macOS, Windows
                raise DashboardError(
                    f"dashboard port {port} on {host} is busy (another dashboard?); "
                    "choose one with --dashboard-port"
                ) from None
            raise DashboardError(f"cannot listen on {host}:{port}: {exc.strerror}") from None


def start_server(
    host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, token: str | None = None
) -> viser.ViserServer:
    """A guarded viser server bound exactly to ``host:port``, share button hidden.

    Args:
        host: the address to listen on.
        port: the port.
        token: the operator token (see :mod:`~.access`): only a page opened with it commands.
            None: every page of this dashboard's own origin may (a replay, which commands
            nothing).

    Raises:
        DashboardError: the port is busy, the address cannot be bound, or viser is not a
            version the guard was tested with.
    """
    if not 0 < port < 65536:
        raise DashboardError(f"dashboard port {port} is not a TCP port (1–65535)")
    try:
        check_viser()
    except UntestedViserError as exc:
        raise DashboardError(str(exc)) from None
    _check_free(host, port)
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=port, verbose=False)
    if server.get_port() != port:  # taken between the check and the bind: viser moved on
        stop_server(server)
        raise DashboardError(f"dashboard port {port} on {host} is busy; choose another")
    ClientGuard(server, host, port, token)  # lives as long as the server's callbacks
    server.gui.configure_theme(
        show_share_button=False, show_logo=False, control_width="large", dark_mode=False
    )
    return server


def name_page(server: viser.ViserServer, title: str) -> None:
    """Give every page of the server this title (viser's page is titled "Viser")."""
    run_in_pages(server, f"document.title = {json.dumps(title, ensure_ascii=False)};")


_ARROWS_STEP_TIME = """
if (!window.catenaryArrows) {
  window.catenaryArrows = true;
  document.documentElement.addEventListener("keydown", (event) => {
    const form = event.target instanceof HTMLElement
      && event.target.closest("input, textarea, select, [contenteditable]");
    if ((event.code === "ArrowLeft" || event.code === "ArrowRight") && !form) {
      event.stopPropagation();
    }
  });
}
"""
"""viser's camera turns on the arrow keys (a listener on the document); the page's hotkeys
listen on its root element, one step before: stopped there, ← / → reach the hotkeys only."""


def arrows_step_time(server: viser.ViserServer) -> None:
    """Keep ← / → off viser's camera, for the replay's time steps."""
    run_in_pages(server, _ARROWS_STEP_TIME)


def stop_server(server: viser.ViserServer) -> None:
    """Stop serving and free the port (quietly)."""
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
