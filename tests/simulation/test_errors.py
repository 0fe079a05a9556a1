"""Gauss-Markov and white-noise generators against closed forms and a slow reference loop.

Tolerances
----------
Sample autocovariance ``R_m = (1/(M-m)) sum x_l x_{l+m}`` of an AR(1) with ``phi = e^{-dt/tau}``
(mean not subtracted): Bartlett's formula gives

    Var R_m ~ sigma^4 / M [ (1+phi^2)/(1-phi^2) + (2m+1) phi^{2m} + 2 phi^{2m+2}/(1-phi^2) ],

which at m = 0 is ``sigma^4 * 2 tau / T`` (T = M dt): the relative spread ``sqrt(2 tau / T)``
of ALGORITHMS.md section 6.2. Each lag is accepted within 4.5 of these standard deviations.
Sample variances of M Gaussian values are checked against chi-square(M) quantiles at a
two-sided 1e-6 level; lag-1 correlations against 5 sd of their normal approximation.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from navhealth.simulation.errors import gauss_markov, white_increments


def _naive_gm(n, dt, sigma, tau_of_k, rng):
    """Textbook loop: mu_0 = sigma xi_0, mu_k = phi_k mu_{k-1} + sigma sqrt(1 - phi_k^2) xi_k."""
    xi = rng.standard_normal(n)
    mu = np.empty(n)
    mu[0] = sigma * xi[0]
    for k in range(1, n):
        phi = np.exp(-dt / tau_of_k(k))
        mu[k] = phi * mu[k - 1] + sigma * np.sqrt(1.0 - phi * phi) * xi[k]
    return mu


def _autocov(x, m):
    return float(np.dot(x[: x.size - m], x[m:]) / (x.size - m))


def _bartlett_sd(sigma, phi, m, M):
    p2 = phi * phi
    var = (
        sigma**4
        / M
        * ((1 + p2) / (1 - p2) + (2 * m + 1) * phi ** (2 * m) + 2 * phi ** (2 * m + 2) / (1 - p2))
    )
    return np.sqrt(var)


def _chi2_bounds(M, alpha=1e-6):
    return stats.chi2.ppf(alpha / 2, M) / M, stats.chi2.ppf(1 - alpha / 2, M) / M


def test_matches_slow_reference_loop_including_tau_change():
    dt, sigma = 0.1, 2.5
    got = gauss_markov(500, dt, sigma, 3.0, np.random.default_rng(7), tau_from=[(200, 0.7)])
    ref = _naive_gm(500, dt, sigma, lambda k: 3.0 if k < 200 else 0.7, np.random.default_rng(7))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_columns_are_independent_copies_of_the_same_recursion():
    got = gauss_markov(50, 0.5, 1.0, 2.0, np.random.default_rng(3), size=4)
    xi = np.random.default_rng(3).standard_normal((50, 4))
    phi = np.exp(-0.25)
    ref = np.empty((50, 4))
    ref[0] = xi[0]
    for k in range(1, 50):
        ref[k] = phi * ref[k - 1] + np.sqrt(1 - phi**2) * xi[k]
    np.testing.assert_allclose(got, ref, atol=1e-12)


def test_autocorrelation_matches_sigma2_exp_within_bartlett_tolerance():
    # T = 4000 s = 8000 tau: relative tolerance of R_0 is 4.5 sqrt(2 tau / T) = 7 %
    dt, sigma, tau, M = 0.01, 3e-3, 0.5, 400_000
    x = gauss_markov(M, dt, sigma, tau, np.random.default_rng(20261201))
    phi = np.exp(-dt / tau)
    for m in (0, 5, 25, 50, 100, 150):
        expected = sigma**2 * np.exp(-m * dt / tau)  # R(m dt) = sigma^2 e^{-|m dt| / tau}
        tol = 4.5 * _bartlett_sd(sigma, phi, m, M)
        assert abs(_autocov(x, m) - expected) < tol, (m, _autocov(x, m), expected, tol)
    # the bound of ALGORITHMS.md 6.2 is what the lag-0 tolerance reduces to
    assert _bartlett_sd(sigma, phi, 0, M) / sigma**2 == pytest.approx(
        np.sqrt(2 * tau / (M * dt)), rel=1e-3
    )


def test_stationary_from_the_first_sample():
    # ensemble of 20000 records: Var mu_k = sigma^2 at every k, Cov(mu_0, mu_k) = sigma^2 phi^k
    M, dt, sigma, tau = 20_000, 0.1, 0.7, 2.0
    x = gauss_markov(40, dt, sigma, tau, np.random.default_rng(11), size=M)
    lo, hi = _chi2_bounds(M)
    for k in (0, 1, 20, 39):
        ratio = np.mean(x[k] ** 2) / sigma**2
        assert lo < ratio < hi, (k, ratio)
    cov = np.mean(x[0] * x[39])
    expected = sigma**2 * np.exp(-39 * dt / tau)
    sd = sigma**2 * np.sqrt((1 + np.exp(-2 * 39 * dt / tau)) / M)  # Var(xy) = s^4 (1 + rho^2)
    assert abs(cov - expected) < 5 * sd


def test_tau_change_keeps_sigma_and_changes_lag1_correlation():
    dt, sigma, M = 0.01, 1.0, 100_000
    x = gauss_markov(2 * M, dt, sigma, 5.0, np.random.default_rng(5), tau_from=[(M, 0.1)])
    for seg, tau in ((x[:M], 5.0), (x[M:], 0.1)):
        phi = np.exp(-dt / tau)
        phi_hat = np.dot(seg[:-1], seg[1:]) / np.dot(seg[:-1], seg[:-1])
        assert abs(phi_hat - phi) < 5 * np.sqrt((1 - phi**2) / M), (tau, phi_hat, phi)
    # variance after the change (fast part: 1000 tau of record) stays sigma^2
    assert abs(np.mean(x[M:] ** 2) - sigma**2) < 4.5 * np.sqrt(2 * 0.1 / (M * dt)) * sigma**2


def test_white_increments_have_the_specified_density():
    M, dt, N = 200_000, 0.01, 1.45e-6
    w = white_increments(M, dt, N, np.random.default_rng(9))
    lo, hi = _chi2_bounds(M)
    ratio = np.mean(w**2) / (N**2 * dt)  # Var = N^2 dt
    assert lo < ratio < hi
    rho1 = np.dot(w[:-1], w[1:]) / np.dot(w, w)
    assert abs(rho1) < 5 / np.sqrt(M)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((0, 0.1, 1.0, 1.0), {}, "n must"),
        ((10, 0.0, 1.0, 1.0), {}, "dt must"),
        ((10, 0.1, -1.0, 1.0), {}, "sigma must"),
        ((10, 0.1, 1.0, 0.0), {}, "correlation time"),
        ((10, 0.1, 1.0, 1.0), {"tau_from": [(5, -1.0)]}, "correlation time"),
        ((10, 0.1, 1.0, 1.0), {"tau_from": [(11, 2.0)]}, "outside"),
        ((10, 0.1, 1.0, 1.0), {"tau_from": [(6, 2.0), (3, 1.0)]}, "must not decrease"),
    ],
)
def test_gauss_markov_rejects_bad_input(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        gauss_markov(*args, np.random.default_rng(0), **kwargs)


def test_white_increments_rejects_negative_density():
    with pytest.raises(ValueError, match="density"):
        white_increments(5, 0.1, -1.0, np.random.default_rng(0))
