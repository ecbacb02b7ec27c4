"""Frames from a real lab's motion capture (OptiTrack, Vicon, Qualisys, VRPN) via libmotioncapture.

``motioncapture.connect()`` holds the GIL while it blocks — forever when an OptiTrack or Vicon
server is absent — so it would freeze the station's event loop whatever thread ran it. The
source therefore runs libmotioncapture in a worker process (``_worker.py``) and reads its
frames from a pipe with asyncio; the loop never waits on the library.

Starting (:meth:`MotionCaptureSource.start`), within ``connect_timeout_s`` in all:

1. a probe with a time-out: OptiTrack gets a NatNet ``NAT_CONNECT`` → ``NAT_SERVERINFO``
   exchange on the command port (which also refuses NatNet ≥ 4.2, whose model definitions
   libmotioncapture 1.1 misreads); Vicon and Qualisys a TCP connection to their port; VRPN none;
2. the worker connects;
3. the first frame arrives (VRPN: the first with a rigid body, as its backend "connects"
   without a server).

Any failure raises :class:`MocapError` with one line naming the kind and the host.

Frames (:meth:`MotionCaptureSource.next_frame`):

* ``time_s`` is when the worker got the frame from libmotioncapture (``waitForNextFrame``
  returned), on the station's ``clock``, minus ``latency_s`` (default 0: libmotioncapture's own
  latency figures are not exposed to Python). ``received_s`` is when the station read it.
  ``time_s`` never goes backwards.
* ``poses`` are keyed by station name (cf1, cf2, box), mapped from the mission's mocap names; a
  body the frame lacks (libmotioncapture leaves out untracked bodies) is absent.
* If the station falls behind, the newest frame is returned and the older ones are counted in
  ``missed_frames``, as are gaps in the stream (frame times more than one period apart, at the
  nominal ``rate_hz``; libmotioncapture does not expose frame numbers). ``index`` is the frame
  number estimated from the time since the first frame at ``rate_hz``: it jumps over missed
  frames.
* **Lost stream**: when no frame has come for ``lost_after_s`` (or the worker died), the source
  returns frames with **no poses** every ``1 / rate_hz`` s, stamped on that grid of the clock
  (with the clock's time when the station asks more than a period late), until real frames
  come back. The station keeps ticking on them and its safety monitor sees
  every body go stale: it holds, then lands, as for any occlusion. ``lost`` and ``error`` say
  what happened (``"optitrack at 10.0.0.5:1510: no frames for 0.05 s"``); the worker's death is
  final, a stalled stream recovers by itself.

:meth:`MotionCaptureSource.close` kills the worker.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from groundstation.mocap._probe import NatNetInfo, probe_natnet, probe_tcp
from groundstation.mocap.source import MocapSource
from groundstation.types import MocapFrame, Pose, vector

if TYPE_CHECKING:
    from groundstation.mission.schema import MocapSpec

log = logging.getLogger(__name__)

KINDS = ("optitrack", "vicon", "qualisys", "vrpn")
DEFAULT_PORTS = {"optitrack": 1510, "vicon": 801, "qualisys": 22222, "vrpn": 3883}
"""Ports of each kind's server (OptiTrack: the NatNet command port)."""
NATNET_PARSED = (4, 1)
"""Newest NatNet version libmotioncapture 1.1 parses (4.2 added fields it does not read)."""
_WORKER = Path(__file__).with_name("_worker.py")
_RATE_WINDOW_S = 1.0
_QUEUE_LIMIT = 256
_STDERR_LINES = 20
_DRAIN_PASSES = 3


class MocapError(RuntimeError):
    """The motion capture cannot be used; the message is one line naming kind and host."""


def _split_host(host: str) -> tuple[str, int | None]:
    """``"name"`` or ``"name:port"`` → (name, port or None)."""
    name, sep, port = host.rpartition(":")
    if sep and name and port.isdigit() and ":" not in name:
        return name, int(port)
    return host, None


class MotionCaptureSource(MocapSource):
    """Mocap frames of a real lab, read by libmotioncapture in a worker process.

    Args:
        kind: optitrack, vicon, qualisys or vrpn.
        host: the mocap server, ``"address"`` or ``"address:port"`` (the port of
            :data:`DEFAULT_PORTS` otherwise); names are resolved here (libmotioncapture's
            OptiTrack backend needs an IP literal).
        bodies: station name (cf1, cf2, box) → the mocap's rigid-body name.
        rate_hz: the mocap's nominal frame rate (paces the lost-stream frames, counts gaps).
        clock: the station's clock (s, advancing in real time).
        connect_timeout_s: the most :meth:`start` may take.
        lost_after_s: a stream silent this long is lost (default: 0.05 s, at least 3 periods).
        latency_s: known latency from capture to the worker, subtracted from frame times.
        config: more libmotioncapture settings (strings), e.g. ``{"interface_ip": ...}`` for
            OptiTrack multicast.
        python: the interpreter that runs the worker.
    """

    def __init__(
        self,
        kind: str,
        host: str,
        bodies: Mapping[str, str],
        rate_hz: float = 120.0,
        *,
        clock: Callable[[], float] = time.perf_counter,
        connect_timeout_s: float = 5.0,
        lost_after_s: float | None = None,
        latency_s: float = 0.0,
        config: Mapping[str, str] | None = None,
        python: str = sys.executable,
    ) -> None:
        if kind not in KINDS:
            raise ValueError(f"unknown mocap kind '{kind}' (kinds: {', '.join(KINDS)})")
        if not host:
            raise ValueError(f"mocap kind '{kind}' needs a host")
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        names = list(bodies.values())
        if not bodies or len(set(names)) != len(names) or not all(names):
            raise ValueError(f"bodies must map stations to distinct mocap names, got {bodies}")
        self.kind = kind
        self.host = host
        self.bodies = dict(bodies)
        self.rate_hz = rate_hz
        self.connect_timeout_s = connect_timeout_s
        self.lost_after_s = (
            max(0.05, 3.0 / rate_hz) if lost_after_s is None else float(lost_after_s)
        )
        self.latency_s = latency_s
        self._clock = clock
        self._extra_config = dict(config or {})
        self._python = python
        self._station_of = {mocap: station for station, mocap in self.bodies.items()}
        self._period = 1.0 / rate_hz
        self._name = f"{kind} at {host}"

        self.error: str | None = None
        """What is wrong now (lost stream, dead worker), None while frames flow."""
        self.lost = False
        """True while :meth:`next_frame` returns pose-less frames for a lost stream."""
        self.available_bodies: tuple[str, ...] = ()
        """Every rigid-body name of the latest frame that changed the set (all, not just ours)."""
        self.server_info: NatNetInfo | None = None
        """OptiTrack: what the NatNet server said of itself when probed."""
        self.frames_received = 0
        self.stream_gaps = 0
        """Frames missing from the stream (time gaps)."""
        self.skipped_frames = 0
        """Frames dropped because the station was still busy with an earlier one."""

        self._proc: asyncio.subprocess.Process | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._queue: deque[tuple[float, float, dict[str, Pose]]] = deque(maxlen=_QUEUE_LIMIT)
        self._wakeup = asyncio.Event()
        self._ready = False
        self._worker_error: str | None = None
        self._dead: str | None = None
        self._stderr: deque[str] = deque(maxlen=_STDERR_LINES)
        self._arrivals: deque[float] = deque()
        self._last_worker_t: float | None = None
        self._last_received_s = 0.0
        self._last_time_s: float | None = None
        self._last_index = -1
        self._first_time_s = 0.0
        self._lost_since_s = 0.0
        self._closed = False

    @classmethod
    def from_spec(cls, spec: MocapSpec, **kwargs: Any) -> MotionCaptureSource:
        """The source of a mission's ``mocap`` section (not kind ``sim``)."""
        if spec.kind == "sim" or spec.host is None:
            raise ValueError(f"mocap kind '{spec.kind}' is not read by libmotioncapture")
        return cls(spec.kind, spec.host, dict(spec.bodies), spec.rate_hz, **kwargs)

    # --- monitoring ------------------------------------------------------------------------

    @property
    def missed_frames(self) -> int:  # type: ignore[override]
        """Frames the station did not get: stream gaps and frames skipped while it was busy."""
        return self.stream_gaps + self.skipped_frames

    @property
    def rate_hz_measured(self) -> float:
        """Frames per second received over the last second (0 without frames)."""
        now = self._clock()
        arrivals = self._arrivals
        while arrivals and arrivals[0] < now - _RATE_WINDOW_S:
            arrivals.popleft()
        if len(arrivals) < 2 or now <= arrivals[0]:
            return 0.0
        return (len(arrivals) - 1) / (now - arrivals[0])

    @property
    def worker_pid(self) -> int | None:
        """The worker process's id while it runs."""
        return self._proc.pid if self._proc is not None else None

    # --- life cycle ------------------------------------------------------------------------

    async def start(self) -> None:
        """Probe, start the worker, wait for the first frame; MocapError if that fails."""
        if self._proc is not None or self._closed:
            raise RuntimeError("the source was started already")
        deadline = self._clock() + self.connect_timeout_s
        try:
            config = await self._probe_and_configure(deadline)
            await self._spawn(config)
            await self._wait_for_stream(deadline)
        except BaseException:
            await self.close()
            raise
        log.info("%s: streaming (%s)", self._name, ", ".join(self.available_bodies) or "no bodies")
        missing = sorted(set(self._station_of) - set(self.available_bodies))
        if missing:
            log.warning(
                "%s: not in the first frame: %s (the mocap streams: %s)",
                self._name,
                ", ".join(f"{name} ({self._station_of[name]})" for name in missing),
                ", ".join(self.available_bodies) or "nothing",
            )

    async def _probe_and_configure(self, deadline: float) -> dict[str, str]:
        name, port = _split_host(self.host)
        kind = self.kind
        port = port if port is not None else DEFAULT_PORTS[kind]
        if kind == "vrpn":
            return {"hostname": self.host, **self._extra_config}
        remaining = max(deadline - self._clock(), 0.0)
        if kind == "optitrack":
            ip = await self._ipv4(name)
            if ip != name:
                self._name = f"{kind} at {self.host} ({ip})"
            try:
                info = await probe_natnet(ip, port, remaining)
            except (ConnectionError, TimeoutError) as error:
                raise self._probe_error(error) from None
            if info.natnet_version[:2] > NATNET_PARSED:
                version = ".".join(str(v) for v in info.natnet_version)
                raise MocapError(
                    f"{self._name}: {info.app_name} streams NatNet {version}, which"
                    " libmotioncapture 1.1 misreads (rigid-body names are lost); set the"
                    " streaming bitstream version to 4.1 or older"
                )
            self.server_info = info
            log.info(
                "%s: %s %s, NatNet %s, %s",
                self._name,
                info.app_name,
                ".".join(str(v) for v in info.app_version),
                ".".join(str(v) for v in info.natnet_version),
                f"multicast {info.multicast_group}:{info.data_port}"
                if info.multicast
                else f"unicast to data port {info.data_port} (libmotioncapture sends no"
                " keep-alives: with real Motive, prefer multicast)",
            )
            return {"hostname": ip, "port_command": str(port), **self._extra_config}
        try:
            await probe_tcp(name, port, remaining)
        except (ConnectionError, TimeoutError) as error:
            raise self._probe_error(error) from None
        if kind == "qualisys":
            return {"hostname": name, "port": str(port), **self._extra_config}
        return {"hostname": self.host, **self._extra_config}  # vicon: "host[:port]"

    def _probe_error(self, error: Exception) -> MocapError:
        if isinstance(error, TimeoutError):
            return MocapError(f"{self._name}: {error} within {self.connect_timeout_s:g} s")
        return MocapError(f"{self._name}: {error}")

    async def _ipv4(self, name: str) -> str:
        try:
            socket.inet_aton(name)
            return name
        except OSError:
            pass
        loop = asyncio.get_running_loop()
        try:
            infos = await loop.getaddrinfo(name, None, family=socket.AF_INET)
        except OSError as error:
            raise MocapError(f"{self._name}: cannot resolve '{name}': {error}") from None
        return str(infos[0][4][0])

    async def _spawn(self, config: dict[str, str]) -> None:
        argument = json.dumps(
            {"kind": self.kind, "config": config, "bodies": sorted(self._station_of)}
        )
        try:
            self._proc = await asyncio.create_subprocess_exec(
                self._python,
                "-P",
                str(_WORKER),
                argument,
                stdin=asyncio.subprocess.PIPE,
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
                start_new_session=True,
            )
        except OSError as error:
            raise MocapError(f"{self._name}: cannot start the mocap worker: {error}") from None
        assert self._proc.stdout is not None and self._proc.stderr is not None
        self._tasks = [
            asyncio.create_task(self._read_messages(self._proc.stdout)),
            asyncio.create_task(self._read_stderr(self._proc.stderr)),
        ]

    async def _wait_for_stream(self, deadline: float) -> None:
        while True:
            if self._worker_error is not None or self._dead is not None:
                why = self._worker_error or self._dead
                raise MocapError(f"{self._name}: {why}")
            if self._queue and (self.kind != "vrpn" or self.available_bodies):
                return
            remaining = deadline - self._clock()
            if remaining <= 0:
                timeout = f"{self.connect_timeout_s:g} s"
                if not self._ready:
                    raise MocapError(f"{self._name}: no answer within {timeout}")
                if self.kind == "vrpn":
                    raise MocapError(
                        f"{self._name}: no rigid bodies within {timeout} (is a VRPN server"
                        " running there?)"
                    )
                raise MocapError(
                    f"{self._name}: connected, but no frames within {timeout} (is it streaming"
                    " to this host?)"
                )
            if self.kind == "vrpn":
                self._queue.clear()  # empty VRPN frames before any body: not a stream yet
            self._wakeup.clear()
            try:
                async with asyncio.timeout(remaining):
                    await self._wakeup.wait()
            except TimeoutError:
                pass

    async def close(self) -> None:
        """Kill the worker; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._wakeup.set()
        proc = self._proc
        if proc is not None:
            if proc.returncode is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()
            await proc.wait()
            if proc.stdin is not None:
                proc.stdin.close()
        if self._tasks:
            _, pending = await asyncio.wait(self._tasks, timeout=1.0)
            for task in pending:
                task.cancel()
            if pending:
                await asyncio.wait(pending)

    # --- the worker's messages ---------------------------------------------------------------

    async def _read_messages(self, stream: asyncio.StreamReader) -> None:
        try:
            while line := await stream.readline():
                try:
                    message = json.loads(line)
                except ValueError:
                    continue
                if isinstance(message, dict):
                    self._on_message(message, self._clock())
        except (OSError, ValueError) as error:  # a line over the stream limit, a broken pipe
            self._worker_error = self._worker_error or f"worker pipe failed: {error}"
        finally:
            await self._on_worker_exit()

    async def _read_stderr(self, stream: asyncio.StreamReader) -> None:
        while line := await stream.readline():
            text = line.decode(errors="replace").rstrip()
            if text:
                self._stderr.append(text)
                log.debug("%s worker: %s", self.kind, text)

    async def _on_worker_exit(self) -> None:
        proc = self._proc
        status = await proc.wait() if proc is not None else None
        if self._closed:
            return
        why = self._worker_error or (self._stderr[-1] if self._stderr else "no message")
        self._dead = f"mocap worker exited (status {status}): {why}"
        self._wakeup.set()

    def _on_message(self, message: dict[str, Any], received_s: float) -> None:
        """Take one decoded worker message, read by the station at ``received_s``."""
        if "error" in message:
            self._worker_error = str(message["error"])
        elif "warning" in message:
            log.warning("%s: %s", self._name, message["warning"])
        elif message.get("ready"):
            self._ready = True
        elif "t" in message:
            self._on_frame(message, received_s)
        self._wakeup.set()

    def _on_frame(self, message: dict[str, Any], received_s: float) -> None:
        worker_t = float(message["t"])
        if "n" in message:
            self.available_bodies = tuple(str(n) for n in message["n"])
        lag = time.perf_counter() - worker_t
        time_s = (received_s - lag if 0.0 <= lag < 1.0 else received_s) - self.latency_s
        if self._last_worker_t is not None:
            periods = round((worker_t - self._last_worker_t) * self.rate_hz)
            if periods > 1:
                self.stream_gaps += periods - 1
        self._last_worker_t = worker_t
        poses = {}
        for name, values in dict(message.get("b") or {}).items():
            station = self._station_of.get(name)
            pose = _pose(values) if station is not None else None
            if pose is not None:
                poses[station] = pose
        if len(self._queue) == self._queue.maxlen:
            self.skipped_frames += 1
        self._queue.append((time_s, received_s, poses))
        self._last_received_s = received_s
        self._arrivals.append(received_s)
        while self._arrivals[0] < received_s - _RATE_WINDOW_S:
            self._arrivals.popleft()
        self.frames_received += 1

    # --- frames --------------------------------------------------------------------------------

    async def next_frame(self) -> MocapFrame:
        """The newest frame; pose-less frames at ``rate_hz`` while the stream is lost."""
        if self._proc is None:
            raise RuntimeError("start() the source first")
        while True:
            if self._closed:
                raise MocapError(f"{self._name}: the source is closed")
            if self._queue:
                return self._real_frame()
            now = self._clock()
            due = self._synthetic_due()
            if now >= due:
                if not self.lost and self._dead is None:
                    # The station may have kept the loop busy itself: let the reader take
                    # what is waiting in the pipe before calling the stream lost.
                    for _ in range(_DRAIN_PASSES):
                        await asyncio.sleep(0)
                    if self._queue:
                        continue
                now = self._clock()
                # On the rate's grid while on time, so late wake-ups do not slow the clock.
                return self._lost_frame(due if now - due < self._period else now, now)
            self._wakeup.clear()
            try:
                async with asyncio.timeout(due - now):
                    await self._wakeup.wait()
            except TimeoutError:
                pass

    def _synthetic_due(self) -> float:
        if self.lost or self._dead is not None:
            last = self._last_time_s if self._last_time_s is not None else -math.inf
            return last + self._period
        return self._last_received_s + self.lost_after_s

    def _real_frame(self) -> MocapFrame:
        time_s, received_s, poses = self._queue[-1]
        if self._last_time_s is not None:  # a backlog before the first call is no fault
            self.skipped_frames += len(self._queue) - 1
        self._queue.clear()
        if self.lost:
            log.warning(
                "%s: frames again after %.2f s", self._name, received_s - self._lost_since_s
            )
            self.lost, self.error = False, None
        return self._frame(time_s, poses, received_s)

    def _lost_frame(self, time_s: float, now: float) -> MocapFrame:
        """A pose-less frame stamped ``time_s``, made at ``now`` (clock, s)."""
        if not self.lost:
            self.lost = True
            self._lost_since_s = self._last_received_s
            silent = now - self._last_received_s
            self.error = f"{self._name}: " + (self._dead or f"no frames for {silent:.2f} s")
            log.error("%s", self.error)
        elif self._dead is not None and self.error is not None and self._dead not in self.error:
            self.error = f"{self._name}: {self._dead}"
            log.error("%s", self.error)
        return self._frame(time_s, {}, now)

    def _frame(self, time_s: float, poses: dict[str, Pose], received_s: float) -> MocapFrame:
        last = self._last_time_s
        if last is None:
            index, self._first_time_s = 0, time_s
        else:
            time_s = max(time_s, last + 1e-6)
            since_first = round((time_s - self._first_time_s) * self.rate_hz)
            index = max(self._last_index + 1, since_first)
        self._last_time_s, self._last_index = time_s, index
        return MocapFrame(index, time_s, poses, received_s)


def _pose(values: Any) -> Pose | None:
    """A Pose from [x, y, z, qx, qy, qz, qw]; None if malformed or not finite."""
    try:
        numbers = [float(v) for v in values]
    except (TypeError, ValueError):
        return None
    if len(numbers) != 7 or not all(math.isfinite(v) for v in numbers):
        return None
    q = numbers[3:]
    norm = math.sqrt(sum(v * v for v in q))
    if norm < 1e-9:
        return None
    return Pose(vector(numbers[:3]), vector([v / norm for v in q], 4))
