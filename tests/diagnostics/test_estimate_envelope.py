"""The estimate-envelope test of a Gauss-Markov sensor state on synthetic estimates."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from navhealth.diagnostics.sensors import envelope_threshold, estimate_envelope

DT, TAU, SIGMA = 0.1, 300.0, 1.0


def _kalman(
    seed: int, *, T: float = 3600.0, r: float = 3000.0, step: tuple[float, float] | None = None
):
    """Scalar Kalman filter of a Gauss-Markov bias seen through white noise of variance r.

    The filter's model is the truth's (a healthy, consistent estimate) until ``step`` =
    (t0, size) adds a constant the filter does not model. r = 3000 sigma^2 at 10 Hz keeps the
    posterior near 0.7 sigma^2, as for a mid-grade gyro on the maneuvering profile.
    """
    rng = np.random.default_rng(seed)
    n = int(T / DT)
    t = np.arange(n) * DT
    a = np.exp(-DT / TAU)
    q = SIGMA**2 * (1.0 - a * a)
    w = np.sqrt(q) * rng.standard_normal(n)
    b = np.empty(n)
    b[0] = SIGMA * rng.standard_normal()
    for i in range(1, n):
        b[i] = a * b[i - 1] + w[i]
    if step is not None:
        b += np.where(t >= step[0], step[1], 0.0)
    y = b + np.sqrt(r) * rng.standard_normal(n)
    est, P = np.empty(n), np.empty(n)
    x, p = 0.0, SIGMA**2
    for i in range(n):
        if i:
            x, p = a * x, a * a * p + q
        k = p / (p + r)
        x, p = x + k * (y[i] - x), (1.0 - k) * p
        est[i], P[i] = x, p
    return t, est, P


def test_threshold_bounds_the_maximum_of_an_ornstein_uhlenbeck_path():
    """Pickands' law errs on the safe side for a sampled path, and not by much."""
    theta, per_tau, n_paths = 12.0, 100, 4000
    rng = np.random.default_rng(7)
    a = np.exp(-1.0 / per_tau)
    z = rng.standard_normal(n_paths)
    peak = np.abs(z)
    for _ in range(int(theta * per_tau)):
        z = a * z + np.sqrt(1.0 - a * a) * rng.standard_normal(n_paths)
        np.maximum(peak, np.abs(z), out=peak)
    u = 3.5
    bound = 2.0 * (norm.sf(u) + theta * u * norm.pdf(u))
    # measured: 0.052 against the bound 0.074 (binomial sd 0.0035)
    assert 0.5 * bound <= np.mean(peak > u) <= bound
    # the threshold inverts the same law: k for a budget p per hour over one hour
    k = envelope_threshold(theta, 1.0, 1e-3)
    assert 2.0 * (norm.sf(k) + theta * k * norm.pdf(k)) == pytest.approx(1e-3, rel=1e-6)
    assert 4.5 < k < 4.8
    # a budget per flight-hour: twice the path over twice the hours keeps k
    assert envelope_threshold(2 * theta, 2.0, 1e-3) == pytest.approx(k, abs=0.01)


@pytest.mark.parametrize("seed", range(5))
def test_no_alarm_on_a_healthy_gauss_markov_estimate(seed):
    t, est, P = _kalman(seed)
    assert 0.6 < P[-1] / SIGMA**2 < 0.8
    res = estimate_envelope(t, est, P, sigma=SIGMA, tau_s=TAU)
    assert res.events == []
    # about 12 correlation times in an hour once P settles, a little more while it does
    assert 4.5 < res.threshold < 4.8
    z = est / np.sqrt(SIGMA**2 - P)
    assert np.mean(z[t > 600] ** 2) == pytest.approx(1.0, abs=0.4)  # the stated variance


@pytest.mark.parametrize("seed", range(3))
def test_a_step_alarms_after_it_and_dates_its_change_point_between(seed):
    t0 = 1800.0
    t, est, P = _kalman(seed, T=2400.0, step=(t0, 10.0 * SIGMA))
    res = estimate_envelope(t, est, P, sigma=SIGMA, tau_s=TAU)
    assert res.events, "no alarm after a 10 sigma step"
    change, alarm = res.events[0]
    assert t0 < alarm <= t0 + 300.0
    assert t0 <= change <= alarm
    # all alarms are of the step: none before it
    assert all(a > t0 for _, a in res.events)


def test_an_inflated_or_unsettled_prior_only_shrinks_the_statistic():
    """P at or above sigma^2 (no information yet, or an inflated prior): no alarm from noise."""
    t = np.arange(0.0, 600.0, DT)
    P = np.full_like(t, SIGMA**2 * 1.5)
    est = 0.01 * SIGMA * np.sin(t)
    assert estimate_envelope(t, est, P, sigma=SIGMA, tau_s=TAU).events == []
    assert estimate_envelope(t[:1], est[:1], P[:1], sigma=SIGMA, tau_s=TAU).events == []
