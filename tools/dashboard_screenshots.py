"""Take the README's dashboard pictures: a live simulated drag and a replay of its log.

    python tools/dashboard_screenshots.py [OUT_DIR]      (default docs/)

Needs Debian's chromium (as the browser tests do). Flies drag_semicircle in real time with
the dashboard, shoots it during the drag, then replays the flight's log, plays it into the
same moment of the drag and shoots that.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import tempfile
from pathlib import Path

from playwright import sync_api

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.groundstation.dashboard.browser_support import (  # noqa: E402
    CHROMIUM_FLAGS,
    chromium_path,
    free_port,
)

MISSION = ROOT / "missions" / "drag_semicircle.yaml"
SHOOT_AT_S = 17.0
"""Flight time of the pictures: the box half way round the semicircle."""
VIEWPORT = {"width": 1600, "height": 1000}


def _shoot(page: sync_api.Page, path: Path) -> None:
    for button in page.locator(".mantine-Notification-closeButton").all():
        with contextlib.suppress(sync_api.TimeoutError):  # gone by itself meanwhile
            button.click(timeout=1000)
    page.wait_for_timeout(1500)
    page.screenshot(path=str(path))
    print(path)


def _wait_for_flight_time(page: sync_api.Page, time_s: float) -> None:
    """Wait until the page's Flight panel shows ``time_s`` or later (the page, not this
    script's clock: a page loading on a busy machine starts the flight seconds late)."""
    page.wait_for_function(
        "(at) => { const m = document.body.innerText.match(/Time\\s+([0-9.]+) s/);"
        " return m !== null && parseFloat(m[1]) >= at; }",
        arg=time_s,
        timeout=120_000,
    )


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs"
    log = Path(tempfile.mkdtemp()) / "drag.mcap"
    port = free_port()
    catenary = [sys.executable, "-m", "groundstation.cli"]
    # At half speed: a page drawing WebGL in software on a busy machine keeps up.
    command = [*catenary, "fly", str(MISSION), "--autostart", "--log", str(log), "--quiet"]
    command += ["--speed", "0.5"]
    fly = subprocess.Popen(
        [*command, "--dashboard-port", str(port)], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    assert fly.stdout is not None
    # The operator's address (with its token): the page without it shows "view only".
    url = next(line for line in fly.stdout if line.startswith("dashboard: ")).split()[1]
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=CHROMIUM_FLAGS
        )
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(url)
        page.get_by_text("live").first.wait_for(timeout=30_000)
        _wait_for_flight_time(page, SHOOT_AT_S)
        _shoot(page, out / "dashboard-live.png")
        fly.wait(timeout=120)
        replay = subprocess.Popen(
            [*catenary, "replay", str(log), "--dashboard-port", str(port)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert replay.stdout is not None
        next(line for line in replay.stdout if line.startswith("replaying "))  # serving
        page.goto(f"http://127.0.0.1:{port}/")
        page.get_by_text("replay").first.wait_for(timeout=30_000)
        # Played into the moment (a seek clears the trails), then paused there.
        number = page.get_by_role("textbox").first
        number.fill(f"{SHOOT_AT_S - 3.0}")
        number.press("Enter")
        page.mouse.click(400, 450)  # the scene has the keys, not the time box
        page.keyboard.press("Space")  # play
        _wait_for_flight_time(page, SHOOT_AT_S)
        page.keyboard.press("Space")  # pause
        _shoot(page, out / "dashboard-replay.png")
        replay.terminate()
        replay.wait(timeout=10)
        browser.close()


if __name__ == "__main__":
    main()
