"""The MAVLink driver's link on loopback: are setpoints lost, and how old is a mocap frame when
the setpoint it caused reaches the vehicle?

The simulated lab is served in this process (`sim.serve.LabHost` with the MAVLink protocol, as
`catenary sim serve --protocol mavlink` does, on free ports) and the station flies
missions/hover.yaml against it in another process with `driver: mavlink` — pymavlink over UDP
for both vehicles, libmotioncapture over NatNet, the station at 120 Hz.

Counted: the station's setpoints (from its flight log) against the SET_POSITION_TARGET_LOCAL_NED
messages the simulated PX4s received, matched by their converted positions (the driver's own
take-off and landing ramps are not the station's and are left out), and the gaps in the
MAVLink sequence numbers of everything the station sent each vehicle. Latency: for each station
setpoint that arrives, the wall time since the newest NatNet frame left the server — the frame
that caused it as long as the whole path takes less than a frame period (8.3 ms). Median of
several runs. Goals: none lost, p99 <= 5 ms.

Run: python bench/mavlink_link.py [--runs N]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import bisect
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.served import serve_in_thread  # noqa: E402
from groundstation.logs.reader import FlightLog  # noqa: E402
from groundstation.mission import load_mission  # noqa: E402
from sim.serve import LabHost  # noqa: E402
from tests.end_to_end.px4_lab import free_udp_port, px4_mission  # noqa: E402


def _key(north: float, east: float, down: float) -> tuple[float, float, float]:
    """A setpoint position as it travels (float32), for matching sent with received."""
    return tuple(float(np.float32(v)) for v in (north, east, down))  # type: ignore[return-value]


class _Arrivals:
    """Records each SET_POSITION_TARGET_LOCAL_NED a simulated PX4 receives, and seq gaps."""

    def __init__(self, emulator: Any) -> None:
        self.times: list[tuple[float, tuple[float, float, float]]] = []
        self.lost = 0
        self._seq: int | None = None
        handler = emulator._handlers["SET_POSITION_TARGET_LOCAL_NED"]
        decode = emulator.codec.decode

        def on_setpoint(message: Any, now: float) -> None:
            self.times.append((time.perf_counter(), _key(message.x, message.y, message.z)))
            handler(message, now)

        def decoded(datagram: bytes) -> Any:
            messages, rejected = decode(datagram)
            for message in messages:
                if message.get_srcSystem() == 255:  # the station
                    seq = message.get_seq()
                    if self._seq is not None:
                        self.lost += (seq - self._seq - 1) % 256
                    self._seq = seq
            return messages, rejected

        emulator._handlers["SET_POSITION_TARGET_LOCAL_NED"] = on_setpoint
        emulator.codec.decode = decoded


def run_once(workdir: Path) -> dict[str, float]:
    vehicle_port, command_port, data_port = free_udp_port(2), free_udp_port(), free_udp_port()
    mission_file = px4_mission("hover", workdir / "hover-px4.yaml", vehicle_port, command_port)
    host = LabHost(
        load_mission(mission_file).mission,
        protocol="mavlink",
        mavlink_first_port=vehicle_port,
        natnet_ports=(command_port, data_port),
    )
    published: list[float] = []
    publish = host.natnet.publish_frame

    def timed_publish(frame: Any) -> None:
        publish(frame)
        published.append(time.perf_counter())

    host.natnet.publish_frame = timed_publish  # type: ignore[method-assign]
    arrivals = {name: _Arrivals(emulator) for name, emulator in host.emulators.items()}
    stop = serve_in_thread(host)
    log = workdir / "hover.mcap"
    command = [sys.executable, "-m", "groundstation.cli", "fly", str(mission_file)]
    flown = subprocess.run(
        [*command, "--headless", "--quiet", "--log", str(log)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    stop()
    if flown.returncode != 0:
        said = "".join(f"{name}: {text}\n" for name, text in host.events)
        raise SystemExit(f"the flight failed: {flown.stdout[-1500:]}{flown.stderr}{said}")
    sent = {name: Counter() for name in arrivals}
    with FlightLog(log) as flight:
        for message in flight.messages(["/cf1/setpoint", "/cf2/setpoint"]):
            x, y, z = message.data["position"]
            sent[message.topic.split("/")[1]][_key(y, x, -z)] += 1
    received = 0
    latencies = []
    for name, recorder in arrivals.items():
        got = Counter(key for _, key in recorder.times)
        received += sum(min(count, got[key]) for key, count in sent[name].items())
        for arrived, key in recorder.times:
            newest = bisect.bisect_right(published, arrived) - 1
            if key in sent[name] and newest >= 0:
                latencies.append(arrived - published[newest])
    ms = np.array(latencies) * 1e3
    return {
        "sent": float(sum(sum(c.values()) for c in sent.values())),
        "received": float(received),
        "seq_lost": float(sum(a.lost for a in arrivals.values())),
        "p50": float(np.percentile(ms, 50)),
        "p99": float(np.percentile(ms, 99)),
        "frames": float(len(published)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    print(
        f"{'run':>4} {'frames':>7} {'sent':>7} {'received':>9} {'lost':>6} {'seq gaps':>9} "
        f"{'latency p50':>12} {'latency p99':>12}"
    )
    runs = []
    for index in range(args.runs):
        with tempfile.TemporaryDirectory() as workdir:
            r = run_once(Path(workdir))
        runs.append(r)
        print(
            f"{index + 1:>4} {r['frames']:>7.0f} {r['sent']:>7.0f} {r['received']:>9.0f} "
            f"{r['sent'] - r['received']:>6.0f} {r['seq_lost']:>9.0f} "
            f"{r['p50']:>9.2f} ms {r['p99']:>9.2f} ms",
            flush=True,
        )
    print(
        f"{'med':>4} {'':>7} {'':>7} {'':>9} "
        f"{statistics.median(r['sent'] - r['received'] for r in runs):>6.0f} "
        f"{statistics.median(r['seq_lost'] for r in runs):>9.0f} "
        f"{statistics.median(r['p50'] for r in runs):>9.2f} ms "
        f"{statistics.median(r['p99'] for r in runs):>9.2f} ms"
    )


if __name__ == "__main__":
    main()
