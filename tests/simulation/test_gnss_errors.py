"""Time-correlated GNSS errors: exact Gauss-Markov law at irregular times, autocorrelation,
multipath jumps, parsing, and what a flight carries."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from navhealth.kinematics.earth import radii
from navhealth.simulation import GnssCorrelated, parse_gnss_correlated, parse_gnss_multipath
from navhealth.simulation.flight import simulate_flight
from navhealth.simulation.gnss_errors import gauss_markov_at, multipath_jumps
from navhealth.simulation.trajectory import reference_flight

TAU_S = 20.0
SIGMA_M = (2.0, 1.5, 4.0)
LAGS = (10, 100, 200)  # fixes at 10 Hz: 1, 10, 20 s


def _acf(x: np.ndarray, lags: tuple[int, ...]) -> np.ndarray:
    """Sample autocorrelation (mean removed, biased normalisation) at ``lags``, per column."""
    x = x - x.mean(axis=0)
    c0 = (x * x).mean(axis=0)
    return np.array([(x[L:] * x[:-L]).sum(axis=0) / x.shape[0] / c0 for L in lags])


@pytest.fixture(scope="module")
def acf_bound() -> np.ndarray:
    """99.9 % quantile of |acf_hat - exp(-lag dt / tau)| per lag, by Monte Carlo.

    400 series of 6000 samples at dt = 0.1 s from an independent generator (the AR(1)
    recursion in scipy's lfilter, stationary start), seeds 7000-7399 (the flight below uses
    seed 5).
    """
    dt, m, reps = 0.1, 6000, 400
    phi = np.exp(-dt / TAU_S)
    dev = np.empty((reps, len(LAGS)))
    for r in range(reps):
        xi = np.random.default_rng(7000 + r).standard_normal(m)
        w = np.sqrt(1.0 - phi * phi) * xi
        w[0] = xi[0]
        x = lfilter([1.0], [1.0, -phi], w)
        dev[r] = _acf(x[:, None], LAGS)[:, 0] - phi ** np.array(LAGS)
    return np.quantile(np.abs(dev), 0.999, axis=0)


def test_gauss_markov_at_matches_the_recursion_at_jittered_times() -> None:
    rng = np.random.default_rng(1)
    t = np.sort(np.arange(0.0, 3000.0, 0.1) + 0.003 * rng.standard_normal(30000))
    sig = np.array([2.0, 0.5])
    x = gauss_markov_at(t, sig, 0.7, np.random.default_rng(2))  # 0.7 s: many blocks
    xi = np.random.default_rng(2).standard_normal((t.size, 2))
    ref = np.empty_like(xi)
    ref[0] = sig * xi[0]
    for j in range(1, t.size):
        phi = np.exp(-(t[j] - t[j - 1]) / 0.7)
        ref[j] = phi * ref[j - 1] + sig * np.sqrt(1.0 - phi * phi) * xi[j]
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-12)


def test_flight_correlated_error_has_the_gauss_markov_autocorrelation(
    acf_bound: np.ndarray,
) -> None:
    """The difference of one flight with and without correlated errors (same seed: every
    other draw is shared) is the correlated error itself; its ACF at 1, 10, 20 s matches
    exp(-lag / tau) on every axis within the Monte-Carlo bound."""
    tr = reference_flight(600.0, seed=5)
    spec = GnssCorrelated(SIGMA_M, TAU_S)
    a = simulate_flight(tr, seed=5, gnss_correlated=spec)
    b = simulate_flight(tr, seed=5)
    assert np.array_equal(a.imu.dv, b.imu.dv) and np.array_equal(a.gnss.v_n, b.gnss.v_n)
    lat = np.radians(b.gnss.lat_deg)
    R_M, R_N = radii(lat)
    dn = np.radians(a.gnss.lat_deg - b.gnss.lat_deg) * (R_M + b.gnss.alt_m)
    de = np.radians(a.gnss.lon_deg - b.gnss.lon_deg) * (R_N + b.gnss.alt_m) * np.cos(lat)
    dd = -(a.gnss.alt_m - b.gnss.alt_m)
    e = np.column_stack([dn, de, dd])
    assert e.shape[0] == 6001
    rho = _acf(e, LAGS)
    expected = np.exp(-np.array(LAGS) * 0.1 / TAU_S)
    dev = np.abs(rho - expected[:, None])
    assert np.all(dev <= acf_bound[:, None]), (rho, expected, acf_bound)
    # the sigmas: sample sd within +-35 % (30 correlation times per flight)
    assert np.all(np.abs(e.std(axis=0) / np.array(SIGMA_M) - 1.0) < 0.35)
    # white lag-1 correlation would be ~0: the bound rejects white noise of the same sigma
    white = np.random.default_rng(9).standard_normal((6001, 3))
    assert np.all(np.abs(_acf(white, LAGS)[0] - expected[0]) > acf_bound[0])


def test_multipath_jumps_are_held_offsets_at_the_stated_rate() -> None:
    t = np.arange(0.0, 36000.0, 1.0)
    x = multipath_jumps(t, 12.0, 5.0, 30.0, np.random.default_rng(3))
    onsets = int(np.count_nonzero(np.any(np.diff(x, axis=0) != 0, axis=1)))
    # 120 jumps expected over 10 h, each with an onset and an end (overlaps merge a few)
    assert 2 * 120 - 4 * np.sqrt(120) < onsets < 2 * 120 + 4 * np.sqrt(120) + 2
    assert 3.0 < np.abs(x[np.any(x != 0, axis=1)]).mean() < 6.0  # E|N(0, 5)| = 4; overlaps add


def test_parsing_and_defaults() -> None:
    c = parse_gnss_correlated("2:60")
    assert c.pos_sigma_m == (2.0, 2.0, 2.0) and c.pos_tau_s == 60.0
    assert c.vel_sigma_mps == pytest.approx((2 / 60,) * 3) and c.vel_tau_s == 60.0
    c = parse_gnss_correlated("1,1,3:100:0.02:30")
    assert c.pos_sigma_m == (1.0, 1.0, 3.0) and c.vel_sigma_mps == (0.02,) * 3
    assert c.vel_tau_s == 30.0
    m = parse_gnss_multipath("6:4", c)
    assert (m.jump_rate_per_h, m.jump_sigma_m, m.jump_mean_s) == (6.0, 4.0, 30.0)
    assert m.pos_sigma_m == c.pos_sigma_m
    for bad in ("2", "a:3", "2:0", "2:-1", "1,2:3"):
        with pytest.raises(ValueError):
            parse_gnss_correlated(bad)
