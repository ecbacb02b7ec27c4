"""The cluster path for real: a Dask scheduler and two workers as processes on loopback, a
sweep flown through ``catenary sweep --cluster``, every row compared with the same flight
flown by ``catenary fly --seed S --metrics`` in this process."""

from __future__ import annotations

import csv
import json
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from groundstation.sweep.loader import vary_sweep
from tests.groundstation.cli_support import _signal_handlers_back, run  # noqa: F401

pytestmark = pytest.mark.slow

MISSION = Path(__file__).with_name("short_hover.yaml")
TIMING = {"tick_compute_p50_ms", "tick_compute_p99_ms", "real_time_factor", "wall_s", "worker"}
"""Columns that measure the machine, not the flight."""
START_TIMEOUT_S = 120.0


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[str]:
    """A scheduler and two one-thread workers, each its own process; yields the address."""
    address = f"tcp://127.0.0.1:{_free_port()}"
    port = address.rsplit(":", 1)[1]
    scheduler = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    worker = [sys.executable, "-m", "distributed.cli.dask_worker", address]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": tmp_path}
    processes = [
        subprocess.Popen(
            [*scheduler, "--host", "127.0.0.1", "--port", port, "--dashboard-address", ":0"],
            **quiet,
        )
    ]
    for _ in range(2):
        processes.append(
            subprocess.Popen(
                [*worker, "--nthreads", "1", "--host", "127.0.0.1", "--dashboard-address", ":0"],
                **quiet,
            )
        )
    try:
        from distributed import Client

        with Client(address, timeout=START_TIMEOUT_S) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield address
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            process.wait(timeout=60)


def test_a_cluster_sweep_flies_each_flight_as_catenary_fly_does(
    cluster: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    vary = ["mocap.noise_std_m=0.001,0.004"]
    argv = ["sweep", str(MISSION), "--vary", *vary, "--seeds", "1", "-o", str(out)]
    code, _, stderr = run([*argv, "--cluster", cluster], capsys)
    assert code == 0, stderr
    with (out / "results.csv").open(newline="") as file:
        rows = list(csv.DictReader(file))
    flights = vary_sweep(str(MISSION), vary, 1).flights
    assert len(rows) == len(flights) == 2
    assert all(row["worker"].startswith("tcp://127.0.0.1:") for row in rows)
    by_noise = {row["mocap.noise_std_m"]: row for row in rows}
    for flight in flights:
        mission = tmp_path / f"point{flight.index}.yaml"
        mission.write_text(flight.mission_yaml)
        metrics_file = tmp_path / f"point{flight.index}.json"
        fly = ["fly", str(mission), "--seed", str(flight.seed), "--speed", "max", "--headless"]
        fly_code, _, fly_err = run([*fly, "--no-log", "--metrics", str(metrics_file)], capsys)
        assert fly_code == 0, fly_err
        local = json.loads(metrics_file.read_text())
        row = by_noise[str(flight.point[0])]
        assert row["seed"] == str(flight.seed)
        assert row["success"] == ("true" if local["success"] else "false")
        assert row["exit_code"] == "0"
        compared = [key for key in local if key not in TIMING and key != "success"]
        assert compared, "no metric compared"
        for key in compared:
            expected = json.dumps(local[key]) if isinstance(local[key], list | dict) else local[key]
            cell = "" if expected is None else str(expected)
            assert row[key] == cell, key
