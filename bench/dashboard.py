"""What the live dashboard costs the station, and how fast it draws.

drag_semicircle is flown in real time for a while (take-off, approach, contact and part of
the drag), three ways: headless; with the dashboard served but no browser; with the dashboard
and one headless Chromium (Debian's, through Playwright) looking at it — on the same 2-core
machine, so the browser's software WebGL competes with the station for the CPU. Reported:
the tick's compute time (p50/p99), frames the station missed, the dashboard's draw rate and
its time per drawn frame. A control row flies headless while the same Chromium draws a
dashboard served by another process: what the browser's CPU use alone costs the station.
Median of several runs. Goal: draws >= 30 Hz, tick p99 unchanged within the noise, no
missed frames.

Run: python bench/dashboard.py [--runs N] [--seconds S]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivers.sim import SimBackend  # noqa: E402
from groundstation.dashboard.live import LiveDashboard  # noqa: E402
from groundstation.dashboard.server import start_server, stop_server  # noqa: E402
from groundstation.mission import load_mission  # noqa: E402
from groundstation.station import Station  # noqa: E402
from tests.groundstation.dashboard.browser_support import (  # noqa: E402
    CHROMIUM_FLAGS,
    chromium_path,
    free_port,
)

MISSION = ROOT / "missions" / "drag_semicircle.yaml"


def fly(mode: str, seconds: float) -> dict[str, float]:
    """One real-time flight cut after ``seconds``; its figures."""
    mission = load_mission(MISSION).mission
    backend = SimBackend(mission, seed=0, speed=1.0)
    station = Station(mission, backend.fleet, backend.mocap)
    station.tick_subscribers.append(
        lambda report: report.frame.time_s > seconds and station.request_stop("bench over")
    )
    server = dashboard = other = None
    browser_done = threading.Event()
    browser: threading.Thread | None = None
    if mode == "control":  # Chromium drawing another process's dashboard: CPU, not GIL
        port = free_port()
        command = [
            sys.executable,
            "-m",
            "groundstation.cli",
            "fly",
            str(ROOT / "missions/hover.yaml"),
        ]
        command += ["--autostart", "--no-log", "--quiet", "--dashboard-port", str(port)]
        other = subprocess.Popen(
            command,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(2.0)
        browser = threading.Thread(target=_watch, args=(port, browser_done), daemon=True)
        browser.start()
        time.sleep(4.0)
    elif mode != "headless":
        port = free_port()
        server = start_server("127.0.0.1", port)
        dashboard = LiveDashboard(server, station, mission)
        if mode == "browser":
            browser = threading.Thread(target=_watch, args=(port, browser_done), daemon=True)
            browser.start()
            time.sleep(4.0)  # the page is up before the flight starts

    async def run() -> float:
        if dashboard is not None:
            dashboard.start(asyncio.get_running_loop())
        started = time.perf_counter()
        await station.run()
        return time.perf_counter() - started

    try:
        wall = asyncio.run(run())
    finally:
        browser_done.set()
        if browser is not None:
            browser.join(30.0)
        if other is not None:
            other.terminate()
            other.wait(10.0)
        if dashboard is not None:
            dashboard.close()
        if server is not None:
            stop_server(server)
        backend.close()
    p50, p99 = station.recorder.compute_ms.percentiles((50.0, 99.0))
    figures = {
        "p50": math.nan if p50 is None else p50,
        "p99": math.nan if p99 is None else p99,
        "missed": float(station.recorder.missed_ticks),
        "ticks": float(station.recorder.tick_count),
        "draw_hz": float("nan"),
        "draw_p50": float("nan"),
        "draw_p99": float("nan"),
    }
    if dashboard is not None:
        drawn = np.array(dashboard.render_ms)
        figures["draw_hz"] = dashboard.frames_drawn / wall
        figures["draw_p50"] = float(np.percentile(drawn, 50))
        figures["draw_p99"] = float(np.percentile(drawn, 99))
    return figures


def _watch(port: int, done: threading.Event) -> None:
    from playwright import sync_api

    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=CHROMIUM_FLAGS
        )
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(f"http://127.0.0.1:{port}/")
        done.wait()
        browser.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--modes", help="comma-separated: headless,served,browser,control")
    args = parser.parse_args()
    print(
        f"{'mode':<22} {'ticks':>6} {'tick p50':>9} {'tick p99':>9} {'missed':>7} "
        f"{'draw Hz':>8} {'draw p50':>9} {'draw p99':>9}"
    )
    labels = {
        "headless": "headless",
        "served": "dashboard, no browser",
        "browser": "dashboard + Chromium",
        "control": "headless, Chromium busy",
    }
    modes = args.modes.split(",") if args.modes else list(labels)
    for mode in modes:
        label = labels[mode]
        runs = [fly(mode, args.seconds) for _ in range(args.runs)]

        def median(key: str, runs: list[dict[str, float]] = runs) -> float:
            return statistics.median(run[key] for run in runs)

        print(
            f"{label:<22} {median('ticks'):>6.0f} {median('p50'):>6.2f} ms "
            f"{median('p99'):>6.2f} ms {max(run['missed'] for run in runs):>7.0f} "
            f"{median('draw_hz'):>8.1f} "
            f"{median('draw_p50'):>6.2f} ms {median('draw_p99'):>6.2f} ms",
            flush=True,
        )


if __name__ == "__main__":
    main()
