"""catenary sweep report: summary numbers from the rows, the figures and tables written."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from tests.groundstation.cli_support import _signal_handlers_back, run  # noqa: F401

HEADER = ["surface.friction", "box.mass_kg", "mocap.latency_s", "seed", "success", "reason",
          "box_position_error_rms_m", "exit_code", "wall_s", "worker"]  # fmt: skip


def _results(folder: Path) -> list[list[object]]:
    rows: list[list[object]] = []
    for friction in (0.2, 0.8):
        for mass in (0.08, 0.16):
            for latency in (0.01, 0.03):
                for seed in range(2):
                    ok = not (friction == 0.8 and seed == 1)
                    error = friction / 10 + mass + seed / 100
                    rows.append([friction, mass, latency, seed, "true" if ok else "false",
                                 "completed: done" if ok else "failed: slipped", error,
                                 0 if ok else 1, 1.0, "w"])  # fmt: skip
    folder.mkdir(parents=True, exist_ok=True)
    with (folder / "results.csv").open("w", newline="") as file:
        csv.writer(file).writerows([HEADER, *rows])
    return rows


def test_report_writes_figures_tables_and_the_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rows = _results(tmp_path / "sweep")
    out = tmp_path / "report"
    code, stdout, err = run(["sweep", "report", str(tmp_path / "sweep"), "-o", str(out)], capsys)
    assert code == 0, err
    for name in ("lines.png", "success_rate.png", "box_error.png", "points.md", "summary.json"):
        assert (out / name).stat().st_size > 0 and name in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["flights"] == len(rows) and summary["errors"] == 0
    assert summary["success_rate"] == pytest.approx(sum(r[4] == "true" for r in rows) / len(rows))
    best, worst = summary["best"][0], summary["worst"][0]
    assert (best["surface.friction"], best["box.mass_kg"], best["success_rate"]) == (
        "0.2",
        "0.08",
        1.0,
    )
    assert best["box_position_error_rms_m"] == pytest.approx(0.02 + 0.08 + 0.005)
    assert best["box_position_error_rms_std_m"] == pytest.approx(0.005)
    assert (worst["surface.friction"], worst["success_rate"]) == ("0.8", 0.5)
    assert worst["failure_reasons"] == ["failed: slipped"]
    assert len(summary["points"]) == 8
    assert "| 0.2 | 0.08 | 0.01 | 2 | 100% |" in (out / "points.md").read_text()


def test_report_of_a_folder_without_results_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(["sweep", "report", str(tmp_path), "-o", str(tmp_path / "r")], capsys)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1
