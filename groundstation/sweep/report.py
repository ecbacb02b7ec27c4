"""``catenary sweep report DIR -o OUT``: the figures a paper shows of a sweep, and its summary.

- ``success_rate.png`` and ``box_error.png``: heat maps over the first two axes with more
  than one value, one panel per value of a third (further axes are folded in);
- ``lines.png``: success rate and box RMS error along each axis, the band one standard
  deviation of the points' errors at that value (over seeds and the other axes);
- ``points.md``: the best and worst points as a table;
- ``summary.json``: the totals, the best and worst points and every point.

Figures are drawn as ``catenary report`` draws its own: matplotlib's Agg canvas, constrained
layout, 120 dpi.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from groundstation.sweep.summary import (
    PointSummary,
    SweepReportError,
    SweepSummary,
    ranked,
    read_summary,
)

__all__ = ["SweepReportError", "write_sweep_report"]

DPI = 120  # as catenary report
TABLE_POINTS = 5
"""Points in each of the best and worst tables."""


def write_sweep_report(results: Path, out: Path) -> list[Path]:
    """Write the report of the sweep in ``results`` into ``out``; returns the files written.

    Raises:
        SweepReportError: the results cannot be read, or ``out`` cannot be written.
    """
    summary = read_summary(results)
    figures = {"lines.png": _lines(summary)}
    varied = [i for i, levels in enumerate(summary.levels) if len(levels) > 1]
    if len(varied) >= 2:
        figures["success_rate.png"] = _heat_maps(summary, varied, "success")
        figures["box_error.png"] = _heat_maps(summary, varied, "error")
    written = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, figure in figures.items():
            figure.savefig(out / name, dpi=DPI)
            written.append(out / name)
        (out / "points.md").write_text(points_table(summary), encoding="utf-8")
        text = json.dumps(summary_json(summary), indent=2, allow_nan=False) + "\n"
        (out / "summary.json").write_text(text, encoding="utf-8")
    except OSError as exc:
        raise SweepReportError(f"{exc.filename or out}: cannot write ({exc.strerror})") from None
    return [*written, out / "points.md", out / "summary.json"]


def summary_json(summary: SweepSummary) -> dict[str, object]:
    """Totals, the best and worst points, every point."""
    order = ranked(summary.points)
    succeeded = sum(p.success_rate * p.flights for p in summary.points)
    return {
        "axes": list(summary.axes),
        "flights": summary.flights,
        "errors": summary.errors,
        "success_rate": succeeded / summary.flights,
        "best": [_point_json(summary, p) for p in order[:TABLE_POINTS]],
        "worst": [_point_json(summary, p) for p in order[::-1][:TABLE_POINTS]],
        "points": [_point_json(summary, p) for p in summary.points],
    }


def points_table(summary: SweepSummary) -> str:
    """The best and worst points as Markdown tables."""
    order = ranked(summary.points)
    head = "| " + " | ".join([*summary.axes, "flights", "success", "box RMS error (m)"]) + " |"
    rule = "|" + "---|" * (len(summary.axes) + 3)

    def table(points: list[PointSummary]) -> list[str]:
        return [head, rule, *(_table_row(p) for p in points)]

    best, worst = order[:TABLE_POINTS], order[::-1][:TABLE_POINTS]
    return "\n".join(["## Best points", "", *table(best), "", "## Worst points", "",
                      *table(worst), ""])  # fmt: skip


def _table_row(point: PointSummary) -> str:
    error = (
        "—" if point.error_rms_m is None else f"{point.error_rms_m:.4f} ± {point.error_std_m:.4f}"
    )
    cells = [*point.values, str(point.flights), f"{point.success_rate:.0%}", error]
    return "| " + " | ".join(cells) + " |"


def _point_json(summary: SweepSummary, point: PointSummary) -> dict[str, object]:
    return {
        **dict(zip(summary.axes, point.values, strict=True)),
        "flights": point.flights,
        "success_rate": point.success_rate,
        "box_position_error_rms_m": point.error_rms_m,
        "box_position_error_rms_std_m": point.error_std_m,
        "failure_reasons": list(point.reasons),
    }


def _value(points: list[PointSummary], kind: str) -> float:
    """Success rate or mean box error over ``points`` (NaN: nothing to show)."""
    if kind == "success":
        flights = sum(p.flights for p in points)
        return (
            sum(p.success_rate * p.flights for p in points) / flights if flights else float("nan")
        )
    errors = [p.error_rms_m for p in points if p.error_rms_m is not None]
    return statistics.fmean(errors) if errors else float("nan")


def _heat_maps(summary: SweepSummary, varied: list[int], kind: str) -> Figure:
    """One heat map per value of the third varied axis (one panel if there is none)."""
    x_axis, y_axis = varied[0], varied[1]
    panel_axis = varied[2] if len(varied) > 2 else None
    panels = summary.levels[panel_axis] if panel_axis is not None else ("",)
    figure = Figure(figsize=(4.6 * len(panels), 4.0), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(1, len(panels), squeeze=False)[0]
    xs, ys = summary.levels[x_axis], summary.levels[y_axis]
    label = "success rate" if kind == "success" else "box RMS position error [m]"
    image = None
    for ax, panel in zip(axes, panels, strict=True):
        grid = [
            [
                _value(
                    [
                        p for p in summary.points
                        if p.values[x_axis] == x and p.values[y_axis] == y
                        and (panel_axis is None or p.values[panel_axis] == panel)
                    ],
                    kind,
                )
                for x in xs
            ]
            for y in ys
        ]  # fmt: skip
        limits = {"vmin": 0.0, "vmax": 1.0} if kind == "success" else {}
        cmap = "RdYlGn" if kind == "success" else "viridis"
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap, **limits)
        _annotate(ax, grid, kind)
        ax.set_xticks(range(len(xs)), xs, rotation=45)
        ax.set_yticks(range(len(ys)), ys)
        ax.set_xlabel(summary.axes[x_axis])
        ax.set_ylabel(summary.axes[y_axis])
        if panel_axis is not None:
            ax.set_title(f"{summary.axes[panel_axis]} = {panel}")
    figure.colorbar(image, ax=list(axes), label=label)
    return figure


def _annotate(ax: Axes, grid: list[list[float]], kind: str) -> None:
    for row, values in enumerate(grid):
        for column, value in enumerate(values):
            if value == value:  # not NaN
                text = f"{value:.0%}" if kind == "success" else f"{value:.3f}"
                ax.text(column, row, text, ha="center", va="center", fontsize=8)


def _lines(summary: SweepSummary) -> Figure:
    """Success rate and box error along each axis, with the spread over the other points."""
    count = len(summary.axes)
    figure = Figure(figsize=(4.6 * count, 6.0), layout="constrained")
    FigureCanvasAgg(figure)
    grid = figure.subplots(2, count, squeeze=False)
    for column, (key, levels) in enumerate(zip(summary.axes, summary.levels, strict=True)):
        at = [[p for p in summary.points if p.values[column] == level] for level in levels]
        positions = range(len(levels))
        success_ax, error_ax = grid[0][column], grid[1][column]
        success_ax.plot(positions, [_value(points, "success") for points in at], marker="o")
        success_ax.set_ylim(-0.05, 1.05)
        success_ax.set_ylabel("success rate")
        means = [_value(points, "error") for points in at]
        spreads = [_spread(points) for points in at]
        error_ax.plot(positions, means, marker="o", color="tab:green")
        low = [m - s for m, s in zip(means, spreads, strict=True)]
        high = [m + s for m, s in zip(means, spreads, strict=True)]
        error_ax.fill_between(positions, low, high, color="tab:green", alpha=0.25)
        error_ax.set_ylabel("box RMS position error [m]")
        for ax in (success_ax, error_ax):
            ax.set_xticks(positions, levels, rotation=45)
            ax.grid(alpha=0.3)
        error_ax.set_xlabel(key)
    return figure


def _spread(points: list[PointSummary]) -> float:
    """Standard deviation of the box error over the flights of ``points`` (pooled)."""
    errors = [p for p in points if p.error_rms_m is not None]
    if not errors:
        return float("nan")
    mean = statistics.fmean(p.error_rms_m for p in errors)  # type: ignore[misc]
    flights = sum(p.flights for p in errors)
    pooled = sum(
        p.flights * ((p.error_std_m or 0.0) ** 2 + (p.error_rms_m - mean) ** 2)  # type: ignore[operator]
        for p in errors
    )
    return (pooled / flights) ** 0.5
