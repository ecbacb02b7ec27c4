"""A NatNet server of a generated trajectory, in an asyncio loop thread of its own (tests only).

Every pose is a function of the frame number ``k``, so a client can tell which frame it got:
cf1's x is ``0.5 + 0.001 k``. libmotioncapture must not run in this process while the server
does (``connect()`` holds the GIL): read it from a child process.
"""

from __future__ import annotations

import asyncio
import math
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

from sim.natnet import NatNetServer

RATE_HZ = 120.0
STATIONS = ("cf1", "cf2", "box")
Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]


def free_udp_port() -> int:
    """A UDP port nothing is bound to now (on any address)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("0.0.0.0", 0))
        return int(probe.getsockname()[1])


def quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def pose_at(station: str, k: int) -> Pose:
    """The generated pose of ``station`` in frame ``k`` (z-up world, metres)."""
    if station == "cf1":
        return (0.5 + 0.001 * k, -0.3, 1.0 + 0.1 * math.sin(k / 20)), quaternion(0, 0, k / 50)
    if station == "cf2":
        position = (-0.5 + 0.2 * math.sin(k / 30), 0.3 * math.cos(k / 30), 0.8 + 0.0005 * k)
        return position, quaternion(0.1, -0.05, -k / 70)
    return (0.1 * math.cos(k / 40), 0.2, 0.0775), quaternion(0.3, 0.2, k / 80)


def frame_of(cf1_x: float) -> int:
    """The frame number whose cf1 pose has this x."""
    return round((cf1_x - 0.5) / 0.001)


class LabServer:
    """A :class:`NatNetServer` streaming :func:`pose_at` at ``RATE_HZ`` from a loop thread.

    Args:
        bodies: station → mocap name.
        hidden: (station, k) → True when the body is missing from frame k.
        publishing: stream from the start (else call :meth:`resume`).
        clock: the server's clock.
    """

    def __init__(
        self,
        bodies: dict[str, str] | None = None,
        *,
        hidden: Callable[[str, int], bool] = lambda station, k: False,
        publishing: bool = True,
        clock: Callable[[], float] = time.perf_counter,
        client_timeout_s: float = 10.0,
    ) -> None:
        self.bodies = bodies or {name: name for name in STATIONS}
        self.hidden = hidden
        self.data_port = free_udp_port()
        self.published: dict[int, dict[str, Pose]] = {}
        self.publishing = threading.Event()
        if publishing:
            self.publishing.set()
        self._clock = clock
        self._client_timeout_s = client_timeout_s
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self._task: asyncio.Task[None] | None = None
        self.server: NatNetServer | None = None

    def start(self, stream: bool = True) -> LabServer:
        self._thread.start()
        self.call(self._start(stream))
        return self

    @property
    def command_port(self) -> int:
        assert self.server is not None
        return self.call_soon(lambda: self.server.command_port)

    @property
    def stats(self) -> Any:
        assert self.server is not None
        return self.call_soon(lambda: self.server.stats)

    def call(self, coroutine: Any, timeout: float = 5.0) -> Any:
        """Run a coroutine on the server's loop and return its result."""
        return asyncio.run_coroutine_threadsafe(coroutine, self._loop).result(timeout)

    def call_soon(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn`` on the server's loop and return its result."""

        async def run() -> Any:
            return fn()

        return self.call(run())

    def publish(self, k: int, poses: dict[str, Pose]) -> None:
        """Publish one frame now (from the test thread)."""
        assert self.server is not None
        self.call_soon(lambda: self.server.publish(k, k / RATE_HZ, poses))

    def pause(self) -> None:
        self.publishing.clear()

    def resume(self) -> None:
        self.publishing.set()

    def stop_server(self) -> None:
        """Close the NatNet server (the stream stops; the loop thread goes on)."""
        self.pause()
        self.call_soon(self._close_server)

    def close(self) -> None:
        if self._thread.is_alive():
            self.call_soon(self._close_server)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(5.0)
        self._loop.close()

    async def _start(self, stream: bool) -> None:
        self.server = NatNetServer(
            self.bodies,
            command_port=0,
            data_port=self.data_port,
            clock=self._clock,
            client_timeout_s=self._client_timeout_s,
        )
        await self.server.start()
        if stream:
            self._task = asyncio.create_task(self._stream())

    def _close_server(self) -> None:
        if self._task is not None:
            self._task.cancel()
            self._task = None
        if self.server is not None:
            self.server.close()

    async def _stream(self) -> None:
        start = time.perf_counter()
        k = 0
        while True:
            k += 1
            await asyncio.sleep(max(0.0, start + k / RATE_HZ - time.perf_counter()))
            if not self.publishing.is_set():
                continue
            poses = {s: pose_at(s, k) for s in self.bodies if not self.hidden(s, k)}
            self.published[k] = poses
            assert self.server is not None
            self.server.publish(k, k / RATE_HZ, poses)
