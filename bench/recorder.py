"""The flight log recorder: throughput, file size per flight-minute, cost on the control tick.

Payloads are realistic: 12 topics of ``{timestamp: {sec, nsec}, position: [3], velocity: [3],
yaw}`` with full-precision floats along smooth noisy trajectories. Figures are the median of
several runs:

- sustained messages/s from ``submit`` to the finished file (the producer retries when the
  queue is full; the time runs until ``close`` returns);
- bytes per flight-minute and the time ``submit`` adds to a tick (12 submits, p50 and p99),
  from a run paced at 120 Hz on the wall clock, as in flight (1 s flushes included).

Goals: >= 50 000 messages/s; <= 0.1 ms per tick at p99.

Run: python bench/recorder.py [--runs N] [--seconds S]. Prints a table; not a test.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.logs.writer import FlightLogWriter

RATE_HZ = 120
TOPICS = {
    f"/{name}/{kind}": "bench.State"
    for name in ("cf1", "cf2", "box")
    for kind in ("state", "desired", "setpoint", "estimate")
}
SCHEMAS = {
    "bench.State": {
        "type": "object",
        "properties": {
            "timestamp": {"type": "object"},
            "position": {"type": "array", "items": {"type": "number"}},
            "velocity": {"type": "array", "items": {"type": "number"}},
            "yaw": {"type": "number"},
        },
    }
}
THROUGHPUT_MESSAGES = 49_000


def tick_payloads(tick: int, rng: random.Random) -> list[tuple[str, dict[str, Any]]]:
    """One tick's messages: every topic moving along a noisy circle."""
    t = tick / RATE_HZ
    messages = []
    for k, topic in enumerate(TOPICS):
        phase = 0.3 * t + k
        messages.append(
            (
                topic,
                {
                    "timestamp": {"sec": int(t), "nsec": int((t % 1) * 1e9)},
                    "position": [
                        math.cos(phase) + rng.gauss(0, 1e-3),
                        math.sin(phase) + rng.gauss(0, 1e-3),
                        1.0 + rng.gauss(0, 1e-3),
                    ],
                    "velocity": [
                        -0.3 * math.sin(phase) + rng.gauss(0, 1e-2),
                        0.3 * math.cos(phase) + rng.gauss(0, 1e-2),
                        rng.gauss(0, 1e-2),
                    ],
                    "yaw": phase % math.tau - math.pi,
                },
            )
        )
    return messages


def payload_pool(ticks: int) -> list[tuple[str, dict[str, Any]]]:
    """Messages of ``ticks`` consecutive ticks, made before any timing starts."""
    rng = random.Random(1)
    return [message for tick in range(ticks) for message in tick_payloads(tick, rng)]


def open_writer(directory: Path, name: str, queue_size: int = 50_000) -> FlightLogWriter:
    return FlightLogWriter(
        str(directory / f"{name}.mcap"),
        schemas=SCHEMAS,
        topics=TOPICS,
        metadata={"flight": {"software_version": "bench"}},
        attachments=[("mission.yaml", "text/yaml", b"name: bench\n")],
        queue_size=queue_size,
    )


def throughput(directory: Path, pool: list[tuple[str, dict[str, Any]]]) -> float:
    """Messages/s from submit to the closed file, the producer retrying when full."""
    writer = open_writer(directory, "throughput")
    start = time.perf_counter()
    for i in range(THROUGHPUT_MESSAGES):
        topic, message = pool[i % len(pool)]
        while not writer.submit(topic, 1_000_000_000 + i * 1000, message):
            time.sleep(0.0005)
    writer.close()
    return THROUGHPUT_MESSAGES / (time.perf_counter() - start)


def paced(directory: Path, seconds: float) -> tuple[float, float, float]:
    """Flight-like run at 120 Hz: bytes per flight-minute, submit time per tick p50/p99 (ms)."""
    ticks = int(seconds * RATE_HZ)
    pool = payload_pool(ticks)
    per_tick = len(TOPICS)
    writer = open_writer(directory, "paced")
    costs_ms = np.empty(ticks)
    next_s = time.monotonic()
    for tick in range(ticks):
        log_time_ns = time.time_ns()
        start = time.perf_counter()
        for topic, message in pool[tick * per_tick : (tick + 1) * per_tick]:
            writer.submit(topic, log_time_ns, message)
        costs_ms[tick] = (time.perf_counter() - start) * 1e3
        next_s += 1 / RATE_HZ
        time.sleep(max(0.0, next_s - time.monotonic()))
    stats = writer.close()
    assert stats.dropped == stats.rejected == 0
    bytes_per_minute = stats.bytes / (ticks / RATE_HZ) * 60
    return bytes_per_minute, float(np.percentile(costs_ms, 50)), float(np.percentile(costs_ms, 99))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=5.0, help="length of each paced run")
    args = parser.parse_args()
    pool = payload_pool(1000)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        total = statistics.median(throughput(directory, pool) for _ in range(args.runs))
        runs = [paced(directory, args.seconds) for _ in range(args.runs)]
    size, p50, p99 = (statistics.median(run[i] for run in runs) for i in range(3))
    rows = [
        ("sustained, submit → file (messages/s)", f"{total:,.0f}", ">= 50,000"),
        (f"bytes per flight-minute, {RATE_HZ} Hz × {len(TOPICS)} topics", f"{size:,.0f}", ""),
        (f"submit per tick ({len(TOPICS)} messages), p50 (ms)", f"{p50:.4f}", ""),
        (f"submit per tick ({len(TOPICS)} messages), p99 (ms)", f"{p99:.4f}", "<= 0.1"),
    ]
    print(f"{'quantity':<48} {'value':>12} {'goal':>10}")
    for name, value, goal in rows:
        print(f"{name:<48} {value:>12} {goal:>10}")
    print(
        f"(median of {args.runs} runs; {os.cpu_count()} CPUs; paced runs {args.seconds:g} s "
        f"at {RATE_HZ} Hz)"
    )


if __name__ == "__main__":
    main()
