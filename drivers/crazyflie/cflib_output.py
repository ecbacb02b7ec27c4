"""cflib's own output — log records carrying tracebacks, deaths of its threads — as one line.

When a link dies (a served lab killed, a radio unplugged) cflib logs a warning whose message
holds the whole traceback of its receiver thread, and a cflib thread that raises prints a
``Exception in thread`` traceback. The vehicle already reports the loss in one line naming
itself (``cf1 (udp://…): link lost: …``, from cflib's ``connection_lost`` callback, or the
connect error from ``connection_failed``), so cflib's link-error warning is dropped; any other
cflib warning or error becomes ``cflib: <first line>``, and a cflib thread's death becomes
``cflib thread <name> died: <exception>``, both on this module's logger.
"""

from __future__ import annotations

import logging
import threading
from types import TracebackType

logger = logging.getLogger(__name__)

LINK_ERROR_PREFIX = "Got link error callback"
"""How cflib's link-error warning starts (cflib.crazyflie.Crazyflie._link_error_cb)."""


def first_line(text: str) -> str:
    """cflib's multi-line error (message, exception, traceback) as one line without traceback."""
    parts = []
    for line in str(text).splitlines():
        line = line.strip()
        if line.startswith("Traceback"):
            break
        if line:
            parts.append(line.removeprefix("Exception:").strip())
    return ": ".join(parts) if parts else "unknown error"


class _OneLine(logging.Handler):
    """cflib's records of WARNING and above, re-logged here as one line each."""

    def emit(self, record: logging.LogRecord) -> None:
        if str(record.msg).startswith(LINK_ERROR_PREFIX):
            return  # the vehicle reports it, naming itself
        logger.log(record.levelno, "cflib: %s", first_line(record.getMessage()))


def _from_cflib(tb: TracebackType | None) -> bool:
    while tb is not None:
        if str(tb.tb_frame.f_globals.get("__name__", "")).startswith("cflib."):
            return True
        tb = tb.tb_next
    return False


def install() -> None:
    """Route cflib's logger and its threads' uncaught exceptions here; a second call does
    nothing (call it under a lock: it swaps ``threading.excepthook``)."""
    cflib_logger = logging.getLogger("cflib")
    if any(isinstance(handler, _OneLine) for handler in cflib_logger.handlers):
        return
    cflib_logger.addHandler(_OneLine(logging.WARNING))
    cflib_logger.propagate = False
    previous = threading.excepthook

    def excepthook(args: threading.ExceptHookArgs) -> None:
        if not _from_cflib(args.exc_traceback):
            previous(args)
            return
        name = args.thread.name if args.thread is not None else "?"
        what = first_line(f"{args.exc_type.__name__}: {args.exc_value}")
        logger.error("cflib thread %s died: %s", name, what)

    threading.excepthook = excepthook
