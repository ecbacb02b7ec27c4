"""The motion-capture worker: libmotioncapture in a process of its own.

``motioncapture.connect()`` holds the GIL while it blocks (forever for an absent OptiTrack or
Vicon server), which would freeze every thread of the station; so the station runs this file
as a child process (``python _worker.py '<json>'``, see ``motioncapture_source.py``) and reads
its messages. Only the standard library and ``motioncapture`` are imported: the file runs by
path, without the station's packages on ``sys.path``.

Argument: JSON ``{"kind": str, "config": {str: str}, "bodies": [mocap names]}``.

Messages, one JSON object a line on the original stdout (libmotioncapture prints to stdout
itself, so that file descriptor is kept for the messages and fd 1 is pointed at stderr):

* ``{"ready": true}`` once ``connect()`` returned;
* ``{"t": perf_counter s, "b": {name: [x, y, z, qx, qy, qz, qw]}, "n": [names]}`` per frame:
  ``t`` is taken as soon as ``waitForNextFrame()`` returns; ``b`` holds the wanted bodies the
  frame has (a lost body is absent); ``n``, every body name of the frame, comes with the first
  frame and whenever the names change;
* ``{"warning": "one line"}`` when it connects again (OptiTrack frames with nameless bodies);
* ``{"error": "one line"}`` before exiting with status 2 when ``connect()`` or a frame fails.

The worker exits when its stdin closes (the station went away), ignores SIGINT (a Ctrl-C in
the terminal is the station's to handle: it lands the vehicles and needs mocap to do so) and,
on Linux, dies with its parent.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time

MAX_RECONNECTS = 3
"""OptiTrack: connections tried again when rigid bodies come without names."""


def _die_with_parent() -> None:
    """Linux: SIGKILL when the parent exits, even while ``connect()`` holds the GIL."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _exit_on_stdin_eof() -> None:
    try:
        while sys.stdin.buffer.read(1024):
            pass
    finally:
        os._exit(0)


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    out = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    os.dup2(2, 1)  # libmotioncapture's own prints go to stderr
    sys.stdout = sys.stderr

    def send(message: dict[str, object]) -> None:
        try:
            out.write(json.dumps(message, separators=(",", ":")) + "\n")
        except (BrokenPipeError, OSError):
            os._exit(0)

    if len(argv) != 2:
        send({"error": "usage: _worker.py '<json arguments>'"})
        return 2
    try:
        args = json.loads(argv[1])
        kind, config, wanted = str(args["kind"]), dict(args["config"]), set(args["bodies"])
    except (ValueError, KeyError, TypeError) as error:
        send({"error": f"bad worker arguments: {error}"})
        return 2
    threading.Thread(target=_exit_on_stdin_eof, daemon=True).start()
    try:
        # The first ``rigidBodies`` access imports numpy (~0.1 s): do it before frames flow.
        import motioncapture
        import numpy  # noqa: F401
    except ImportError as error:
        send({"error": f"cannot import motioncapture: {error}"})
        return 2
    settings = {str(k): str(v) for k, v in config.items()}
    try:
        mocap = motioncapture.connect(kind, settings)
    except Exception as error:
        send({"error": f"{type(error).__name__}: {error}".replace("\n", " ")})
        return 2
    send({"ready": True})
    names: list[str] | None = None
    reconnects = 0
    while True:
        try:
            mocap.waitForNextFrame()
            stamp = time.perf_counter()
            bodies = mocap.rigidBodies
            if kind == "optitrack" and "" in bodies and reconnects < MAX_RECONNECTS:
                # A nameless rigid body: libmotioncapture missed the model definitions (a frame
                # came first on its command socket) or a body is newer than them. Again.
                reconnects += 1
                send({"warning": f"rigid bodies without names: connecting again ({reconnects})"})
                del mocap, bodies
                mocap = motioncapture.connect(kind, settings)
                continue
        except Exception as error:
            send({"error": f"{type(error).__name__}: {error}".replace("\n", " ")})
            return 2
        message: dict[str, object] = {"t": stamp}
        poses = {}
        for name, body in bodies.items():
            if name in wanted:
                p, q = body.position, body.rotation
                poses[name] = [float(p[0]), float(p[1]), float(p[2]), q.x, q.y, q.z, q.w]
        message["b"] = poses
        seen = sorted(bodies)
        if seen != names:
            names = seen
            message["n"] = seen
        send(message)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
