"""The real-driver link on loopback: are setpoints lost, and how old is a mocap frame when
the setpoint it caused reaches the vehicle?

The simulated lab is served in this process (`sim.serve.LabHost`, as `catenary sim serve`
does) and the station flies missions/hover.yaml against it in another process with
`--fleet crazyflie` — cflib over CRTP/UDP for both vehicles, libmotioncapture over NatNet, the
station at 120 Hz. Counted: full-state setpoints the station sent (from its flight log) and
those the simulated Crazyflies received. Latency: for each setpoint that arrives, the wall
time since the newest NatNet frame left the server — the frame that caused it as long as the
whole path takes less than a frame period (8.3 ms), which the p99 shows. Median of several
runs. Goals: none lost, p99 <= 5 ms.

Run: python bench/crtp_link.py [--runs N]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import bisect
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.served import serve_in_thread  # noqa: E402
from groundstation.logs.reader import FlightLog  # noqa: E402
from groundstation.mission import load_mission  # noqa: E402
from sim.serve import LabHost  # noqa: E402

MISSION = ROOT / "missions" / "hover.yaml"


class _Arrivals:
    """A vehicle's commands, recording when each full-state setpoint arrives (wall, s)."""

    def __init__(self, vehicle: Any) -> None:
        self._vehicle = vehicle
        self.times: list[float] = []

    def send_full_state(self, setpoint: Any) -> None:
        self.times.append(time.perf_counter())
        self._vehicle.send_full_state(setpoint)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._vehicle, name)


def run_once() -> dict[str, float]:
    mission = load_mission(MISSION).mission
    host = LabHost(mission)
    published: list[float] = []
    publish = host.natnet.publish_frame

    def timed_publish(frame: Any) -> None:
        publish(frame)
        published.append(time.perf_counter())

    host.natnet.publish_frame = timed_publish  # type: ignore[method-assign]
    arrivals = {name: _Arrivals(e.vehicle) for name, e in host.emulators.items()}
    for name, emulator in host.emulators.items():
        emulator.vehicle = arrivals[name]
    stop = serve_in_thread(host)
    log = Path(tempfile.mkdtemp()) / "hover.mcap"
    command = [sys.executable, "-m", "groundstation.cli", "fly", str(MISSION)]
    flown = subprocess.run(
        [*command, "--fleet", "crazyflie", "--headless", "--quiet", "--log", str(log)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    stop()
    if flown.returncode != 0:
        raise SystemExit(f"the flight failed: {flown.stdout[-1500:]}{flown.stderr}")
    with FlightLog(log) as flight:
        sent = sum(1 for _ in flight.messages(["/cf1/setpoint", "/cf2/setpoint"]))
    received = sum(len(a.times) for a in arrivals.values())
    latencies = []
    for recorder in arrivals.values():
        for arrived in recorder.times:
            newest = bisect.bisect_right(published, arrived) - 1
            if newest >= 0:
                latencies.append(arrived - published[newest])
    ms = np.array(latencies) * 1e3
    return {
        "sent": float(sent),
        "received": float(received),
        "p50": float(np.percentile(ms, 50)),
        "p99": float(np.percentile(ms, 99)),
        "frames": float(len(published)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    print(
        f"{'run':>4} {'frames':>7} {'sent':>7} {'received':>9} {'lost':>6} "
        f"{'latency p50':>12} {'latency p99':>12}"
    )
    runs = []
    for index in range(args.runs):
        r = run_once()
        runs.append(r)
        print(
            f"{index + 1:>4} {r['frames']:>7.0f} {r['sent']:>7.0f} {r['received']:>9.0f} "
            f"{r['sent'] - r['received']:>6.0f} {r['p50']:>9.2f} ms {r['p99']:>9.2f} ms",
            flush=True,
        )
    print(
        f"{'med':>4} {'':>7} {'':>7} {'':>9} "
        f"{statistics.median(r['sent'] - r['received'] for r in runs):>6.0f} "
        f"{statistics.median(r['p50'] for r in runs):>9.2f} ms "
        f"{statistics.median(r['p99'] for r in runs):>9.2f} ms"
    )


if __name__ == "__main__":
    main()
