"""Sweep files and --vary: axes, sampling, overrides validated as missions, located errors."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from groundstation.mission import MissionError, parse_mission
from groundstation.sweep.keys import KeyPathError, parse_key, with_overrides
from groundstation.sweep.loader import METRICS, load_sweep, vary_sweep
from groundstation.sweep.progress import format_duration, progress_line

MISSION = Path(__file__).with_name("short_hover.yaml")


def _sweep_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(f"version: 1\nname: s\nmission: {MISSION}\n{body}")
    return path


def test_grid_of_a_list_a_linspace_and_a_logspace_with_seeds(tmp_path: Path) -> None:
    sweep = load_sweep(
        _sweep_file(
            tmp_path,
            "axes:\n"
            "  surface.friction: [0.2, 0.8]\n"
            "  plan[0].height_m: {linspace: [0.4, 0.6, 3]}\n"
            "  mocap.latency_s: {logspace: [0.001, 0.1, 3]}\n"
            "seeds: 2\n",
        )
    )
    assert [axis.key for axis in sweep.axes] == [
        "surface.friction", "plan[0].height_m", "mocap.latency_s",
    ]  # fmt: skip
    assert sweep.axes[1].values == pytest.approx((0.4, 0.5, 0.6))
    assert sweep.axes[2].values == pytest.approx((0.001, 0.01, 0.1))
    assert len(sweep.flights) == 2 * 3 * 3 * 2
    assert [f.seed for f in sweep.flights[:4]] == [0, 1, 0, 1]
    first = yaml.safe_load(sweep.flights[0].mission_yaml)
    assert first["surface"]["friction"] == 0.2
    assert first["plan"][0]["height_m"] == pytest.approx(0.4)
    last = parse_mission(sweep.flights[-1].mission_yaml).mission
    assert last.surface.friction == 0.8
    assert last.mocap.latency_s == pytest.approx(0.1)
    assert sweep.metrics == METRICS and sweep.speed is None


def test_random_sampling_is_seeded_and_stays_in_range(tmp_path: Path) -> None:
    body = (
        "axes:\n  surface.friction: {linspace: [0.2, 0.8, 2]}\n"
        "  mocap.latency_s: {logspace: [0.001, 0.1, 2]}\n"
        "sampling: {random: 6, seed: 3}\n"
    )
    one, two = load_sweep(_sweep_file(tmp_path, body)), load_sweep(_sweep_file(tmp_path, body))
    points = [flight.point for flight in one.flights]
    assert points == [flight.point for flight in two.flights]
    assert len(set(points)) == 6
    assert all(0.2 <= f <= 0.8 and 0.001 <= lat <= 0.1 for f, lat in points)
    other = load_sweep(_sweep_file(tmp_path, body.replace("seed: 3", "seed: 4")))
    assert points != [flight.point for flight in other.flights]


@pytest.mark.parametrize(
    ("body", "line", "words"),
    [
        ("axes:\n  surface.friction: [0.2]\nspeeed: max\n", 6, "speeed: unknown key"),
        ("axes:\n  surface..friction: [0.2]\n", 5, "is not a mission key"),
        ("axes:\n  surface.friction: {linspace: [0.2, 0.8]}\n", 5, "[first, last, count]"),
        ("axes:\n  mocap.latency_s: {logspace: [0, 0.1, 3]}\n", 5, "above 0"),
        ("axes:\n  surface.friction: [0.2]\nseeds: 0\n", 6, "seeds: must be a count"),
        ("axes:\n  surface.friction: [0.2]\nmetrics: [rms]\n", 6, "not a --metrics key"),
        ("axes:\n  plan[7].height_m: [0.2]\n", 4, "plan[7]: the mission has no such value"),
        (
            "axes:\n  surface.friction: [0.2]\n  plan[0].height_m: [0.5, -1.0]\n",
            6,
            "point 1 (surface.friction=0.2, plan[0].height_m=-1.0) makes the mission invalid: "
            "plan[0].height_m:",
        ),
    ],
)
def test_errors_are_one_located_line(tmp_path: Path, body: str, line: int, words: str) -> None:
    path = _sweep_file(tmp_path, body)
    with pytest.raises(MissionError) as caught:
        load_sweep(path)
    text = str(caught.value)
    assert text.startswith(f"{path}:{line}: "), text
    assert words in text and "\n" not in text


def test_a_mission_given_as_a_sweep_is_told_to_use_vary() -> None:
    with pytest.raises(MissionError, match="this is a mission, not a sweep"):
        load_sweep(MISSION)


def test_vary_makes_a_grid_with_seeds_and_reads_values_as_a_mission_does() -> None:
    sweep = vary_sweep(str(MISSION), ["surface.friction=0.3,0.6", "plan[1].duration_s=1,2"], 3)
    assert len(sweep.flights) == 2 * 2 * 3
    assert sweep.flights[0].point == (0.3, 1)
    assert isinstance(sweep.flights[0].point[1], int)
    with pytest.raises(MissionError, match=r"^--vary: 'surface.friction' is not KEY=V1"):
        vary_sweep(str(MISSION), ["surface.friction"], 1)
    with pytest.raises(MissionError, match=r"point 0 \(surface.friction=-1\)"):
        vary_sweep(str(MISSION), ["surface.friction=-1"], 1)


def test_keys_and_overrides_leave_the_base_untouched() -> None:
    assert parse_key("plan[1].contact.height_m") == ("plan", 1, "contact", "height_m")
    base = {"plan": [{"a": 1}, {"a": 2}], "surface": {"friction": 0.5}}
    changed = with_overrides(base, {("plan", 1, "a"): 9, ("surface", "friction"): 0.1})
    assert changed == {"plan": [{"a": 1}, {"a": 9}], "surface": {"friction": 0.1}}
    assert base["plan"][1]["a"] == 2
    with pytest.raises(KeyPathError):
        with_overrides(base, {("plan", 2, "a"): 1})
    with pytest.raises(KeyPathError):
        parse_key("plan[x].a")


def test_progress_line_counts_and_estimates() -> None:
    line = progress_line(done=2, failed=1, total=8, elapsed_s=20.0, skipped=2)
    assert line.endswith("4/8 flights, 1 failed, ETA 40s")
    assert progress_line(0, 0, 4, 1.0).endswith("ETA --")
    assert progress_line(4, 0, 4, 9.0).endswith("done")
    assert format_duration(65.2) == "1m05s" and format_duration(3700) == "1h01m"


@pytest.mark.parametrize("name", ["drag_friction", "robustness"])
def test_the_shipped_sweeps_are_valid(name: str) -> None:
    path = Path(__file__).parents[3] / "sweeps" / f"{name}.yaml"
    sweep = load_sweep(path)
    assert sweep.name == name and sweep.flights
