"""A stand-in for cflib's ``Crazyflie`` with the surface the driver uses, for fast unit tests.

It records every send (object, method, arguments) in order, can hold its senders on a gate
(the way cflib's radio link blocks until the radio takes a packet), answers parameter writes
like the firmware (or not), and emits status log packets when told to.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from types import SimpleNamespace
from typing import Any

from cflib.utils.callbacks import Caller

STATUS = {
    "pm.vbat": 3.95,
    "supervisor.info": 0,
    "controller.cmd_thrust": 0.0,
    "kalman.varPX": 1e-5,
    "kalman.varPY": 1e-5,
    "kalman.varPZ": 1e-5,
}
PARAMS = {
    "stabilizer.controller": 0,
    "stabilizer.estimator": 0,
    "commander.enHighLevel": 0,
    "ctrlMel.mass": 0.029,
    "kalman.resetEstimation": 0,
}


class FakeToc:
    """Answers ``get_element_by_complete_name`` for a set of names."""

    def __init__(self, names: object) -> None:
        self.names = set(names)

    def get_element_by_complete_name(self, name: str) -> object | None:
        return SimpleNamespace(name=name) if name in self.names else None


class FakeParam:
    """cflib's ``Param``: a TOC, last values, update callbacks, writes answered or not."""

    def __init__(self, values: Mapping[str, float], answer: str) -> None:
        self.toc = FakeToc(values)
        self.values: dict[str, dict[str, str]] = {}
        for name, value in values.items():
            group, short = name.split(".")
            self.values.setdefault(group, {})[short] = str(value)
        self.answer = answer  # "echo", "silent" or "other"
        self.callbacks: dict[str, list[Any]] = {}
        self.writes: list[tuple[str, float]] = []

    def add_update_callback(self, group: str, name: str, cb: Any) -> None:
        self.callbacks.setdefault(f"{group}.{name}", []).append(cb)

    def remove_update_callback(self, group: str, name: str, cb: Any) -> None:
        self.callbacks[f"{group}.{name}"].remove(cb)

    def set_value(self, name: str, value: float) -> None:
        if self.toc.get_element_by_complete_name(name) is None:
            raise KeyError(name)
        self.writes.append((name, value))
        if self.answer == "silent":
            return
        reported = str(value) if self.answer == "echo" else "99"
        group, short = name.split(".")
        self.values[group][short] = reported
        for cb in list(self.callbacks.get(name, [])):
            cb(name, reported)


class FakeLog:
    """cflib's ``Log``: a TOC; an added config's ``start`` makes the fake emit one packet."""

    def __init__(self, names: object, crazyflie: FakeCrazyflie) -> None:
        self.toc = FakeToc(names)
        self.configs: list[Any] = []
        self._cf = crazyflie

    def add_config(self, config: Any) -> None:
        self.configs.append(config)
        config.start = lambda: self._cf.emit() if self._cf.emit_on_start else None


class Recorder:
    """Records calls as ``(object, method, args, kwargs)``; waits on the gate when held."""

    def __init__(self, label: str, crazyflie: FakeCrazyflie) -> None:
        self._label = label
        self._cf = crazyflie

    def __getattr__(self, method: str) -> Any:
        def call(*args: Any, **kwargs: Any) -> None:
            self._cf.entered.set()
            self._cf.gate.wait()
            with self._cf.lock:
                self._cf.sent.append((self._label, method, args, kwargs))

        return call


class FakeCrazyflie:
    """A cflib ``Crazyflie`` look-alike.

    Args:
        rw_cache: recorded, as cflib's TOC cache directory.
        connect: "ok" (fully connected at once), "fail" (connection_failed) or "silent".
        params: the param TOC with values; answer: how writes are answered.
        log_vars: the log TOC.
        emit_on_start: emit one status packet when the log block starts.
    """

    def __init__(
        self,
        rw_cache: str | None = None,
        *,
        connect: str = "ok",
        params: Mapping[str, float] = PARAMS,
        answer: str = "echo",
        log_vars: object = tuple(STATUS),
        emit_on_start: bool = True,
    ) -> None:
        self.rw_cache = rw_cache
        self.connect_mode = connect
        self.emit_on_start = emit_on_start
        self.status_data = dict(STATUS)
        for name in (
            "connected",
            "fully_connected",
            "connection_failed",
            "connection_lost",
            "disconnected",
        ):
            setattr(self, name, Caller())
        self.link_statistics = SimpleNamespace(
            link_quality_updated=Caller(), latency_updated=Caller()
        )
        self.param = FakeParam(params, answer)
        self.log = FakeLog(log_vars, self)
        self.lock = threading.Lock()
        self.sent: list[tuple[str, str, tuple[Any, ...], dict[str, Any]]] = []
        self.gate = threading.Event()
        self.gate.set()
        self.entered = threading.Event()
        for label in ("commander", "high_level_commander", "extpos", "supervisor"):
            setattr(self, label, Recorder(label, self))
        self.uri = ""
        self.closed = False

    def open_link(self, uri: str) -> None:
        self.uri = uri
        if self.connect_mode == "ok":
            self.connected.call(uri)
            self.fully_connected.call(uri)
        elif self.connect_mode == "fail":
            self.connection_failed.call(uri, "Connection refused\nTraceback (most recent call)")

    def close_link(self) -> None:
        self.closed = True
        self.disconnected.call(self.uri)

    def emit(self, **values: float) -> None:
        """One status log packet (the current ``status_data`` updated with ``values``)."""
        self.status_data.update(values)
        for config in self.log.configs:
            data = {k: v for k, v in self.status_data.items() if k in self.log.toc.names}
            config.data_received_cb.call(0, data, config)

    def calls(self) -> list[tuple[str, str]]:
        """The (object, method) of every send so far."""
        with self.lock:
            return [(label, method) for label, method, _, _ in self.sent]
