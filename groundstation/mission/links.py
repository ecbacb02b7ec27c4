"""How a mission says where a MAVLink vehicle is: its connection string, parsed and checked.

The forms are pymavlink's (``mavutil.mavlink_connection``), checked here so that a typo fails
``catenary check`` with the field's line instead of a connect that hangs:

* ``udpin:HOST:PORT`` (also ``udp:``) — listen on HOST:PORT for the vehicle (a companion
  computer or radio bridge that sends to the station);
* ``udpout:HOST:PORT`` — send to the vehicle at HOST:PORT (PX4 SITL, the simulated lab's
  ``catenary sim serve --protocol mavlink``); the vehicle answers the address it hears from;
* ``tcp:HOST:PORT`` — connect to a TCP server (ArduPilot SITL, mavlink-router);
  ``tcpin:HOST:PORT`` — accept one;
* ``serial:DEVICE`` or a bare device path (``/dev/ttyACM0``, ``COM3``) — a USB or telemetry
  radio link, which needs the vehicle's ``baud``.

Pure: no pymavlink, no sockets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

NETWORK_KINDS = ("udpin", "udpout", "tcp", "tcpin")
BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 1500000, 3000000)
"""Serial rates telemetry radios and autopilot USB ports use (bit/s)."""


@dataclass(frozen=True, slots=True)
class MavlinkAddress:
    """A parsed connection string.

    Attributes:
        kind: udpin, udpout, tcp, tcpin or serial.
        host, port: the network address (network kinds); empty and 0 for serial.
        device: the serial device (serial only).
    """

    kind: Literal["udpin", "udpout", "tcp", "tcpin", "serial"]
    host: str = ""
    port: int = 0
    device: str = ""

    @property
    def is_serial(self) -> bool:
        return self.kind == "serial"

    def pymavlink_device(self) -> str:
        """The string ``mavutil.mavlink_connection`` opens."""
        if self.is_serial:
            return self.device
        return f"{self.kind}:{self.host}:{self.port}"

    def __str__(self) -> str:
        return self.pymavlink_device()


def parse_mavlink_address(text: str) -> MavlinkAddress:
    """Parse a vehicle's connection string.

    Raises:
        ValueError: in words, naming what is wrong with it.
    """
    text = text.strip()
    if text.startswith("serial:"):
        device = text.removeprefix("serial:")
        if not device:
            raise ValueError("'serial:' needs a device, e.g. serial:/dev/ttyACM0")
        return MavlinkAddress("serial", device=device)
    if text.startswith("/dev/") or text.upper().startswith("COM"):
        return MavlinkAddress("serial", device=text)
    kind, sep, rest = text.partition(":")
    if kind == "udp":
        kind = "udpin"
    if not sep or kind not in NETWORK_KINDS:
        raise ValueError(
            f"'{text}' is not a MAVLink connection: use udpin:HOST:PORT, udpout:HOST:PORT, "
            "tcp:HOST:PORT, tcpin:HOST:PORT or a serial device"
        )
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise ValueError(f"'{text}' needs HOST:PORT after '{kind}:'")
    if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise ValueError(f"'{text}': the port must be a number 1-65535, not '{port_text}'")
    return MavlinkAddress(kind, host=host, port=int(port_text))  # type: ignore[arg-type]
