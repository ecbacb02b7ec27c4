"""The dashboard obeys only its operator: raw websocket clients against a live dashboard.

Each test serves the hover mission's live dashboard with an operator token (as
``catenary fly`` does), the station waiting on the ground in real time, and talks to it with
:class:`~.raw_client.RawClient` — viser's protocol by hand, the way a hostile page or
program would. "Nothing happened" is checked after the station has run a number of ticks
past the messages (a start is taken at the next tick).
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator

import pytest

from drivers.sim import SimBackend
from groundstation.dashboard.access import new_token, token_of
from groundstation.dashboard.live import LiveDashboard
from groundstation.dashboard.server import start_server, stop_server
from groundstation.station import Outcome, Station
from tests.groundstation.dashboard.browser_support import LiveFlight, free_port, wait_until
from tests.groundstation.dashboard.raw_client import CAMERA, RawClient, click, uuid_of
from tests.groundstation.dashboard.test_live import _mission, _recording, _report

pytestmark = pytest.mark.slow

SETTLE_TICKS = 60
"""Ticks (0.5 s of the station's clock) to let a request that got through take effect."""


@pytest.fixture
def flight() -> Iterator[LiveFlight]:
    flight = LiveFlight("hover", wait_for_start=True)
    wait_until(lambda: flight.states == ["waiting"], 20.0, "the station to wait for start")
    yield flight
    flight.close()


def _page_origin(flight: LiveFlight) -> str:
    return f"http://127.0.0.1:{flight.port}"


def _operator(flight: LiveFlight) -> RawClient:
    client = RawClient(flight.port, origin=_page_origin(flight), path=f"/?token={flight.token}")
    client.send(CAMERA)
    return client


def _settle(flight: LiveFlight) -> None:
    ticks = flight.ticks
    wait_until(lambda: flight.ticks >= ticks + SETTLE_TICKS, 20.0, "the station to tick on")


def test_a_page_of_another_site_is_refused_before_any_message(flight: LiveFlight) -> None:
    evil = RawClient(
        flight.port, origin="http://evil.example", path=f"/?token={flight.token}"
    )  # even with the token: the origin decides first
    evil.send(CAMERA)
    evil.send(click(uuid_of(flight.dashboard._start)))
    wait_until(evil.closed, 10.0, "the foreign page's socket to be closed")
    assert evil.close_code == 1008
    assert flight.server.get_clients() == {}, "its camera message was handled"
    assert not any(m.get("type") == "GuiButtonMessage" for m in evil.messages), "it saw the page"
    _settle(flight)
    assert flight.states == ["waiting"]
    evil.close()


@pytest.mark.parametrize(
    "origin",
    [
        "http://localhost",  # no port: another server on this machine
        "http://127.0.0.1:{port}.evil.example",
        "http://127.0.0.1.evil.example:{port}",
        "https://127.0.0.1:{port}",
        "http://evil.example:{port}",  # a DNS name rebound to this machine
        "null",  # a sandboxed frame or a file
    ],
)
def test_a_lookalike_origin_is_refused(flight: LiveFlight, origin: str) -> None:
    client = RawClient(flight.port, origin=origin.format(port=flight.port))
    wait_until(client.closed, 10.0, "the socket to be closed")
    assert client.close_code == 1008
    client.close()


def test_without_the_token_the_page_is_view_only(flight: LiveFlight) -> None:
    viewer = RawClient(flight.port, origin=_page_origin(flight))
    viewer.send(CAMERA)
    viewer.find(
        lambda m: m.get("type") == "GuiMarkdownMessage" and "View only" in str(m["props"]),
        "the view-only notice",
    )
    for handle in (flight.dashboard._start, flight.dashboard._land, flight.dashboard._estop):
        viewer.send(click(uuid_of(handle)))
    viewer.send({"type": "CommandTriggerMessage", "uuid": uuid_of(flight.dashboard._escape)})
    viewer.find(
        lambda m: m.get("type") == "NotificationShowMessage" and m["props"]["title"] == "View only",
        "a view-only notification",
    )
    _settle(flight)
    assert flight.states == ["waiting"]
    assert flight.result is None, "a press without the token ended the flight"
    assert not any(m.get("type") == "GuiModalMessage" for m in viewer.messages)
    viewer.close()


def test_with_the_token_start_asks_first_then_takes_off(flight: LiveFlight) -> None:
    operator = _operator(flight)
    operator.send(click(uuid_of(flight.dashboard._start)))
    operator.find(lambda m: m.get("type") == "GuiModalMessage", "the confirmation dialog")
    take_off = operator.button("Take off")
    _settle(flight)
    assert flight.states == ["waiting"], "Start took off without confirmation"
    operator.send(click(take_off))
    wait_until(lambda: "taking_off" in flight.states, 20.0, "the take-off")
    operator.close()


def test_cancel_closes_the_dialog_and_does_not_start(flight: LiveFlight) -> None:
    operator = _operator(flight)
    operator.send(click(uuid_of(flight.dashboard._start)))
    take_off, cancel = operator.button("Take off"), operator.button("Cancel")
    operator.send(click(cancel))
    operator.find(lambda m: m.get("type") == "GuiCloseModalMessage", "the dialog to close")
    operator.send(click(take_off))  # the closed dialog's button: gone
    _settle(flight)
    assert flight.states == ["waiting"]
    operator.close()


CRAFTED = (
    {"update_cb": []},
    {"removed": True},
    {"disabled": True},
    {"visible": False},
    {"value": True, "label": "pwned"},
    {"value": "yes"},
    {},
)


def _attack(client: RawClient, flight: LiveFlight) -> None:
    """Every crafted message of the red team's report, and some more, from one client."""
    d = flight.dashboard
    for handle in (d._estop, d._land, d._start):
        for updates in CRAFTED:
            client.send({"type": "GuiUpdateMessage", "uuid": uuid_of(handle), "updates": updates})
    client.send({"type": "GuiUpdateMessage", "uuid": "no-such-control", "updates": {"value": 1}})
    client.send({"type": "GuiUpdateMessage", "uuid": uuid_of(d._estop), "updates": [1, 2]})
    client.send({"type": "GuiUpdateMessage", "uuid": 7, "updates": {"value": True}})
    client.send({"type": "CommandTriggerMessage", "uuid": "no-such-command"})
    client.send({"type": "GuiRemoveMessage", "uuid": uuid_of(d._estop)})
    client.send({"type": "ShareUrlRequest"})
    client.send({"type": "NoSuchMessage"})
    client.send({**CAMERA, "fov": "wide"})
    client.send({**CAMERA, "extra": 1})
    client.send(b"\xc1 garbage, not msgpack")
    client.send(b"")
    client.send("a text frame")
    client.send([1, 2, 3])


def test_crafted_messages_leave_the_controls_and_the_drawing_alone(
    flight: LiveFlight, capsys: pytest.CaptureFixture[str]
) -> None:
    d = flight.dashboard
    operator = _operator(flight)  # the worst case: even the operator's page may not
    _attack(operator, flight)
    _settle(flight)
    assert flight.states == ["waiting"]
    for handle in (d._start, d._land, d._estop):
        assert handle._impl.update_cb, f"{handle.label} lost its click callback"
        assert not handle._impl.removed and not handle.disabled and handle.visible
        assert handle.label in ("Start", "Land", "EMERGENCY STOP")
    assert flight.server.gui._gui_input_handle_from_uuid[uuid_of(d._estop)] is d._estop
    drawn = d.frames_drawn
    wait_until(lambda: d.frames_drawn > drawn + 5, 10.0, "the dashboard to keep drawing")
    assert d._thread.is_alive()
    assert not operator.closed(), "garbage ended the operator's connection"
    # The controls still work, from the same connection.
    operator.send(click(uuid_of(d._estop)))
    result = flight.join(20.0)
    assert result.outcome is Outcome.INTERRUPTED
    assert "emergency stop" in result.reason
    warned = capsys.readouterr().err
    assert warned.count("warning: dashboard: refused") == 1, "one warning per browser"
    assert "Traceback" not in warned


def test_land_works_after_the_attack(flight: LiveFlight) -> None:
    attacker = _operator(flight)
    _attack(attacker, flight)
    operator = _operator(flight)
    operator.send(click(uuid_of(flight.dashboard._land)))
    result = flight.join(20.0)
    assert result.outcome is Outcome.INTERRUPTED
    assert "land requested from the dashboard" in result.reason
    attacker.close()
    operator.close()


def test_the_operator_url_carries_the_token_to_the_websocket(flight: LiveFlight) -> None:
    query = flight.url.split("?websocket=", 1)[1]
    assert query.startswith(f"ws://127.0.0.1:{flight.port}/")
    assert token_of(query.removeprefix(f"ws://127.0.0.1:{flight.port}")) == flight.token


def test_switch_asks_first_and_not_once_the_step_changed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A drag step drawn from hand-made reports (the station does not fly): Switch opens a
    dialog; its answer switches only while the step it asked about is still on."""
    mission = _mission("hover")
    backend = SimBackend(mission, seed=0, speed=None)
    token, port = new_token(), free_port()
    server = start_server("127.0.0.1", port, token)
    loop = asyncio.new_event_loop()
    runner = threading.Thread(target=loop.run_forever, daemon=True)
    runner.start()
    station = Station(mission, backend.fleet, backend.mocap, wait_for_start=True)
    calls = _recording(monkeypatch, station, ("request_switch",))
    dashboard = LiveDashboard(server, station, mission)
    operator = RawClient(port, origin=f"http://127.0.0.1:{port}", path=f"/?token={token}")
    try:
        dashboard.start(loop)
        dashboard._on_tick(_report(action="drag", state="action"))
        wait_until(lambda: not dashboard._switch.disabled, 5.0, "the switch to be offered")
        operator.send(CAMERA)
        operator.send(click(uuid_of(dashboard._switch)))
        operator.find(
            lambda m: m.get("type") == "GuiModalMessage" and m["title"] == "Switch step 2 to roll?",
            "the switch dialog",
        )
        assert calls == [], "Switch acted without confirmation"
        operator.send(click(operator.button("Switch to roll")))
        wait_until(lambda: calls == [("request_switch", ())], 5.0, "the switch request")

        operator.messages.clear()
        operator.send(click(uuid_of(dashboard._switch)))
        again = operator.button("Switch to roll")
        dashboard._on_tick(_report(action="roll", state="action", time_s=6.0))
        operator.send(click(again))
        operator.find(
            lambda m: (
                m.get("type") == "NotificationShowMessage" and m["props"]["title"] == "Not switched"
            ),
            "the refusal of a stale switch",
        )
        assert calls == [("request_switch", ())]
    finally:
        operator.close()
        dashboard.close()
        loop.call_soon_threadsafe(loop.stop)
        runner.join(5.0)
        loop.close()
        stop_server(server)
        backend.close()
