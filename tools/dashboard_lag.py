"""Measure how far behind each other the live dashboard's scene elements are drawn.

    python tools/dashboard_lag.py [SECONDS]      (default 20)

Flies drag_semicircle in real time with the live dashboard in this process and one headless
Chromium (Debian's, software WebGL as in the browser tests) watching. The station side keeps
every frame the scene drew (its flight time, the quads' positions and the cable's ends); the
page side is read through three.js (the page registers its scenes with three.js' devtools
hook, which the page's init script provides): about 10 times a second the quads' drawn
positions and the drawn cable's ends are each matched to the frame they came from. Prints,
in flight seconds, how old the drawn quads and the drawn cable are against the station's
latest tick then, and the cable's lag behind the quads (p50, p90, max), and how many frames
a second the station drew and the page could draw (its animation frames).
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np
from playwright import sync_api

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from groundstation.cable_shape import CABLE_SAMPLES  # noqa: E402
from groundstation.dashboard.model import DashboardFrame  # noqa: E402
from tests.groundstation.dashboard.browser_support import (  # noqa: E402
    CHROMIUM_FLAGS,
    VIEWPORT,
    LiveFlight,
    chromium_path,
)

INIT = """
window.__THREE_DEVTOOLS__ = new EventTarget();
window.__scenes = [];
window.__frames = 0;
(function count() { window.__frames++; requestAnimationFrame(count); })();
__THREE_DEVTOOLS__.addEventListener("observe", (e) => {
  if (e.detail && e.detail.isScene) window.__scenes.push(e.detail);
});
"""
READ = """window.__read = () => {
  const CABLE_BONES = CABLE_SAMPLES;
  const scene = window.__scenes.reduce((a, b) => (a.children.length >= b.children.length ? a : b));
  scene.updateMatrixWorld(true);
  const quads = [], cables = [];
  let cable = null;
  scene.traverse((o) => {
    const size = o.isMesh && o.geometry.type === "BoxGeometry"
      ? o.getWorldScale(o.scale.clone()).multiply(o.geometry.parameters.depth === undefined
        ? o.scale.clone().set(1, 1, 1)
        : o.scale.clone().set(o.geometry.parameters.width, o.geometry.parameters.height,
                              o.geometry.parameters.depth))
      : null;
    if (size && Math.abs(size.z - 0.03) < 1e-4 && Math.abs(size.x - 0.12) < 1e-4) {
      quads.push(o.getWorldPosition(o.position.clone()));
    }
    if (o.type === "LineSegments2" && o.material.worldUnits && o.visible) {
      const s = o.geometry.attributes.instanceStart, e = o.geometry.attributes.instanceEnd;
      const last = s.count - 1;
      cable = o;
      cables.push([[s.getX(0), s.getY(0), s.getZ(0)], [e.getX(last), e.getY(last), e.getZ(last)]]);
    }
    // The cable: the one skinned tube whose bones are not parked far below the floor.
    if (o.isSkinnedMesh && o.visible && o.skeleton.bones.length === CABLE_BONES) {
      const bones = o.skeleton.bones;
      const first = bones[0].getWorldPosition(bones[0].position.clone());
      const last = bones[bones.length - 1].getWorldPosition(bones[0].position.clone());
      const world = o.parent;
      const a = world.worldToLocal(first), b = world.worldToLocal(last);
      if (a.z > -100) { cable = o; cables.push([a.toArray(), b.toArray()]); }
    }
  });
  // In the frame of the cable's node (viser's world: three.js' is turned to be y-up).
  const world = cable ? cable.parent : scene;
  return { quads: quads.map((p) => world.worldToLocal(p).toArray()), cables };
};
// What each picture draws, read as the renderer starts drawing it.
const scene = window.__scenes.reduce((a, b) => (a.children.length >= b.children.length ? a : b));
scene.onBeforeRender = () => { window.__drawn = window.__read(); };
""".replace("CABLE_SAMPLES", str(CABLE_SAMPLES))


class Recorder:
    """Keeps every frame the scene drew, with the order it drew them in (thread-safe)."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, np.ndarray, np.ndarray | None]] = []
        self._lock = threading.Lock()

    def record(self, frame: DashboardFrame) -> None:
        quads = np.array([frame.quads[n].position for n in sorted(frame.quads)])
        ends = None if frame.cable is None else frame.cable.points[[0, -1]]
        with self._lock:
            self.frames.append((frame.time_s, quads, ends))

    def snapshot(self) -> list[tuple[float, np.ndarray, np.ndarray | None]]:
        with self._lock:
            return list(self.frames)


def _match(frames: list, drawn: np.ndarray, which: int) -> float | None:
    """The flight time of the drawn frame nearest to ``drawn`` (None if nothing is near)."""
    best, best_d = None, 0.01
    for time_s, quads, ends in frames:
        ref = quads if which == 0 else ends
        if ref is None or ref.shape != drawn.shape:
            continue
        d = float(np.abs(ref - drawn).max())
        if d < best_d:
            best, best_d = time_s, d
    return best


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    flight = LiveFlight("drag_semicircle", wait_for_start=False)
    recorder = Recorder()
    show = flight.dashboard.scene.show

    def recording_show(frame: DashboardFrame) -> None:
        show(frame)
        recorder.record(frame)

    flight.dashboard.scene.show = recording_show  # type: ignore[method-assign]
    latest = [0.0]
    flight.station.tick_subscribers.append(
        lambda report: latest.__setitem__(0, report.frame.time_s)
    )
    quad_age, cable_age, cable_lag = [], [], []
    try:
        with sync_api.sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=chromium_path(), headless=True, args=CHROMIUM_FLAGS
            )
            page = browser.new_page(viewport=VIEWPORT)
            page.add_init_script(INIT)
            page.goto(flight.url)
            page.get_by_text("live").first.wait_for(timeout=30_000)
            page.evaluate(READ)
            end = time.monotonic() + seconds
            drawn_before = flight.dashboard.frames_drawn
            page_before = page.evaluate("window.__frames")
            while time.monotonic() < end:
                time.sleep(0.1)
                drawn = page.evaluate("window.__drawn || null")
                frames = recorder.snapshot()
                if not drawn or not frames or len(drawn["quads"]) != 2 or not drawn["cables"]:
                    continue
                newest = latest[0]
                quads = np.array(sorted(drawn["quads"]))
                t_quads = _match(frames, quads, 0)
                t_cable = _match(frames, np.array(drawn["cables"][-1]), 1)
                if t_quads is not None:
                    quad_age.append(newest - t_quads)
                if t_cable is not None:
                    cable_age.append(newest - t_cable)
                if t_quads is not None and t_cable is not None:
                    cable_lag.append(t_quads - t_cable)
            rate = (flight.dashboard.frames_drawn - drawn_before) / seconds
            page_rate = (page.evaluate("window.__frames") - page_before) / seconds
            browser.close()
    finally:
        flight.close()
    print(f"frames drawn by the station: {rate:.1f} a second; the page's: {page_rate:.1f} a second")
    for name, values in (
        ("quads drawn behind the flight (s)", quad_age),
        ("cable drawn behind the flight (s)", cable_age),
        ("cable drawn behind the quads (s)", cable_lag),
    ):
        if values:
            p50, p90 = np.percentile(values, [50, 90])
            print(f"{name}: n {len(values)} p50 {p50:.3f} p90 {p90:.3f} max {max(values):.3f}")
        else:
            print(f"{name}: no matched samples")


if __name__ == "__main__":
    main()
