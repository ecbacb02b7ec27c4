"""cflib's own output as one line: its link-error warning (a whole traceback in the message)
is left to the vehicle, which names itself; other records and its threads' deaths are one
line each.

Each case runs in a fresh interpreter with no logging configured, as `catenary fly` runs, and
looks at what reaches stderr (pytest's own log capture would hide what people see).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

LINK_ERROR = (
    "Error communicating with the Crazyflie\\n"
    "Exception:[Errno 111] Connection refused\\n\\n"
    "Traceback (most recent call last):\\n"
    '  File \\"udpdriver.py\\", line 285, in run\\n'
    "ConnectionRefusedError: [Errno 111] Connection refused\\n"
)


def stderr_of(body: str, install: bool = True) -> str:
    """What ``body`` prints on stderr, after ``cflib_output.install()`` (the fleet's setup)."""
    setup = "from drivers.crazyflie import cflib_output\ncflib_output.install()\n"
    script = (setup if install else "") + textwrap.dedent(body)
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    return done.stderr


def test_the_link_error_warning_is_left_to_the_vehicle() -> None:
    body = f"""
        import logging
        logging.getLogger("cflib.crazyflie").warning(
            "Got link error callback [%s] in state [%s]", "{LINK_ERROR}", 2
        )
    """
    assert "Traceback" in stderr_of(body, install=False)  # what cflib printed
    assert stderr_of(body) == ""


def test_other_cflib_records_become_one_line() -> None:
    body = f"""
        import logging
        logging.getLogger("cflib.crazyflie").error("Couldn't load link driver: %s", "{LINK_ERROR}")
        logging.getLogger("cflib.crazyflie.log").info("chatter below WARNING")
    """
    assert stderr_of(body) == (
        "cflib: Couldn't load link driver: Error communicating with the Crazyflie: "
        "[Errno 111] Connection refused\n"
    )


DYING_RECEIVER = textwrap.dedent("""
    import socket
    from queue import Queue
    from cflib.crtp.udpdriver import _UdpReceiveThread

    # cflib's own UDP receiver on a socket closed under it: it raises in its thread.
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.close()
    receiver = _UdpReceiveThread(sock, Queue(), link_error_callback=None)
    receiver.start()
    receiver.join(timeout=10)
    assert not receiver.is_alive()
""")


def test_a_cflib_thread_that_dies_is_one_line() -> None:
    assert "Traceback" in stderr_of(DYING_RECEIVER, install=False)
    err = stderr_of(DYING_RECEIVER + "cflib_output.install()  # a second call changes nothing\n")
    assert err.startswith("cflib thread UdpReceiveThread died: OSError: ")
    assert err.count("\n") == 1, err


def test_other_threads_deaths_keep_their_traceback() -> None:
    body = """
        import threading
        def boom():
            raise ValueError("ours, not cflib's")
        thread = threading.Thread(target=boom, name="not-cflib")
        thread.start()
        thread.join()
    """
    err = stderr_of(body)
    assert "Exception in thread not-cflib" in err and "ValueError: ours" in err
