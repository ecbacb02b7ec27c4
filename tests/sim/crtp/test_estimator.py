"""The modelled Kalman position variance against the filter's closed forms."""

from __future__ import annotations

import pytest

from sim.crtp.estimator import (
    INITIAL_VELOCITY_STD_M_S,
    MAX_COVARIANCE,
    PREDICTION_STEP_S,
    PROCESS_NOISE_ACC,
    PositionVariance,
)

MOCAP_STD_M = 0.01


def test_boot_uncertainty_is_the_firmwares_bounded():
    # 100 m std dev in x, y is 1e4 m², bounded to the firmware's MAX_COVARIANCE; z: 1 m.
    assert PositionVariance(0.0).variances(0.0) == (MAX_COVARIANCE, MAX_COVARIANCE, 1.0)


def test_one_measurement_is_the_scalar_kalman_update():
    variance = PositionVariance(0.0)
    variance.measure_position(0.0, MOCAP_STD_M)
    r = MOCAP_STD_M**2
    x, y, z = variance.variances(0.0)
    assert x == y == pytest.approx(MAX_COVARIANCE * r / (MAX_COVARIANCE + r), rel=1e-12)
    assert z == pytest.approx(1.0 * r / (1.0 + r), rel=1e-12)


def test_pure_prediction_matches_the_closed_form():
    # From a reset, with no measurement: velocity variance grows by (a dt)² per step and the
    # position variance by 2 dt pv + dt² vv + (a dt²)² (F P F^T + Q, F = [[1, dt], [0, 1]]).
    steps, dt, a = 50, PREDICTION_STEP_S, PROCESS_NOISE_ACC[2]
    pp, pv, vv = 1.0, 0.0, INITIAL_VELOCITY_STD_M_S**2
    for _ in range(steps):
        pp, pv, vv = pp + 2 * dt * pv + dt * dt * vv + (a * dt * dt) ** 2, pv + dt * vv, vv
        vv += (a * dt) ** 2
    variance = PositionVariance(0.0)
    assert variance.variances(steps * dt + 1e-9)[2] == pytest.approx(pp, rel=1e-9)


def test_settles_under_mocap_and_grows_without_it():
    variance = PositionVariance(0.0)
    rate_hz = 120.0
    for i in range(120):
        variance.measure_position(i / rate_hz, MOCAP_STD_M)
    settled = variance.variances(119 / rate_hz)
    assert max(settled) < MOCAP_STD_M**2  # many measurements beat one
    later = variance.variances(119 / rate_hz + 1.0)
    assert all(b > 10 * a for a, b in zip(settled, later, strict=True))


def test_reset_restores_the_boot_uncertainty():
    variance = PositionVariance(0.0)
    for i in range(10):
        variance.measure_position(i / 100, MOCAP_STD_M)
    variance.reset(0.1)
    assert variance.variances(0.1) == (MAX_COVARIANCE, MAX_COVARIANCE, 1.0)
