"""Tests for groundstation.dashboard.server: the dashboard's web server binds exactly where asked.

viser on its own binds every interface and moves silently to the next port when one is busy;
these check that ours serves on exactly the asked loopback port, refuses a busy one with an
error naming it, and frees the port when stopped. Ports are found free by binding port 0 and
closing (the OS then rarely hands the same one out again soon).
"""

from __future__ import annotations

import contextlib
import re
import socket
import sys
import urllib.request
from collections.abc import Iterator

import pytest

from groundstation.dashboard import server as server_module
from groundstation.dashboard.server import (
    DashboardError,
    exposure_warning,
    is_loopback,
    start_server,
    stop_server,
    url_of,
)

LOOPBACK = "127.0.0.1"


def _bindable(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, port))
        except OSError:
            return False
    return True


def _free_port(pairs: bool = False) -> int:
    """A port free on loopback now (and, with ``pairs``, the next one free too)."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.bind((LOOPBACK, 0))
            port = probe.getsockname()[1]
        if port < 65535 and (not pairs or _bindable(LOOPBACK, port + 1)):
            return port
    raise AssertionError("no free port pair found")


def _listening(host: str, port: int) -> bool:
    """Whether something accepts TCP connections there (closed at once, politely)."""
    try:
        with socket.create_connection((host, port), timeout=1.0):
            return True
    except OSError:
        return False


def _page(port: int) -> tuple[int, bytes]:
    with urllib.request.urlopen(f"http://{LOOPBACK}:{port}/", timeout=5.0) as response:
        return response.status, response.read()


@contextlib.contextmanager
def _listener(port: int) -> Iterator[socket.socket]:
    """Another program holding the port: a socket listening on it."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind((LOOPBACK, port))
        holder.listen()
        yield holder


def test_serves_the_page_on_exactly_the_asked_loopback_port() -> None:
    port = _free_port()
    server = start_server(LOOPBACK, port)
    try:
        assert server.get_port() == port
        assert server.get_host() == LOOPBACK
        status, body = _page(port)
        assert status == 200
        assert b"<html" in body.lower()
    finally:
        stop_server(server)


@pytest.mark.skipif(sys.platform != "linux", reason="all of 127.0.0.0/8 is loopback on Linux")
def test_binds_loopback_only_not_every_interface() -> None:
    # Bound to the wildcard address, the server would take the port on 127.0.0.2 too.
    port = _free_port()
    server = start_server(LOOPBACK, port)
    try:
        assert _listening(LOOPBACK, port)
        assert not _listening("127.0.0.2", port)
        assert _bindable("127.0.0.2", port)
    finally:
        stop_server(server)


def test_a_busy_port_is_an_error_naming_it_and_nothing_moves_to_the_next() -> None:
    port = _free_port(pairs=True)
    with _listener(port):
        with pytest.raises(DashboardError, match=rf"\b{port}\b") as caught:
            start_server(LOOPBACK, port)
        assert "busy" in str(caught.value)
        assert "\n" not in str(caught.value)
        assert not _listening(LOOPBACK, port + 1)
        assert _bindable(LOOPBACK, port + 1)


def test_a_port_taken_between_the_check_and_the_bind_is_refused_too(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The race the free-port check cannot close: the port is taken just after it. viser then
    # moves to the next port; the server must notice, stop it and say so.
    monkeypatch.setattr(server_module, "_check_free", lambda host, port: None)
    port = _free_port(pairs=True)
    with _listener(port):
        with pytest.raises(DashboardError, match=rf"\b{port}\b"):
            start_server(LOOPBACK, port)
        assert not _listening(LOOPBACK, port + 1)
    assert _bindable(LOOPBACK, port + 1)


@pytest.mark.parametrize("port", [0, -1, 65536, 70000])
def test_a_port_outside_tcp_is_refused(port: int) -> None:
    with pytest.raises(DashboardError, match=str(port)):
        start_server(LOOPBACK, port)


def test_an_address_not_on_this_machine_is_refused() -> None:
    # TEST-NET-1 (RFC 5737) is never assigned to a local interface.
    with pytest.raises(DashboardError, match=re.escape("192.0.2.1")):
        start_server("192.0.2.1", _free_port())


def test_after_stopping_the_port_is_free_again() -> None:
    port = _free_port()
    server = start_server(LOOPBACK, port)
    _page(port)  # a client came and went: the port may be left in TIME_WAIT
    stop_server(server)
    assert not _listening(LOOPBACK, port)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as again:
        again.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        again.bind((LOOPBACK, port))
        again.listen()
    # ... and the dashboard itself can serve there again.
    second = start_server(LOOPBACK, port)
    try:
        assert second.get_port() == port
        assert _page(port)[0] == 200
    finally:
        stop_server(second)


# --- addresses ---------------------------------------------------------------------------------


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.20", "::", "example.org"])
def test_a_dashboard_reachable_from_a_network_is_warned_about(host: str) -> None:
    warning = exposure_warning(host)
    assert warning is not None
    assert host in warning
    assert "command the vehicles" in warning
    assert "watch this flight" in (exposure_warning(host, "watch this flight") or "")


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "::1", "127.0.0.2"])
def test_a_loopback_dashboard_is_not_warned_about(host: str) -> None:
    assert is_loopback(host)
    assert exposure_warning(host) is None


def test_url_of() -> None:
    assert url_of("127.0.0.1", 8080) == "http://127.0.0.1:8080"
    assert url_of("localhost", 9000) == "http://localhost:9000"
    assert url_of("0.0.0.0", 8080) == "http://127.0.0.1:8080"
    assert url_of("", 8080) == "http://127.0.0.1:8080"
    assert url_of("::", 8080) == "http://127.0.0.1:8080"
    assert url_of("::1", 8081) == "http://[::1]:8081"
    assert url_of("192.168.1.20", 80) == "http://192.168.1.20:80"
