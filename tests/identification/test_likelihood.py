"""Pooled identification by the likelihood over tau: closed forms, edges, and Wilks coverage.

The Monte-Carlo check uses the exact Gaussian likelihood of a Gauss-Markov process seen in
white noise (a dense Toeplitz covariance, scipy's multivariate normal): no filter is involved,
so it tests the grid, the spline, the pooling and the interval rule on their own.
"""

import math

import numpy as np
import pytest
from scipy.linalg import cho_factor, cho_solve, toeplitz

from navhealth.identification import (
    TauLikelihood,
    accept,
    flight_curve,
    identify_by_likelihood,
    identify_from_likelihood,
    identify_pooled,
    merge_curves,
    pool_likelihoods,
    refinement_taus,
    tau_grid,
    tune_by_likelihood,
)
from navhealth.identification.likelihood import DROP_95, MODEL_SD_LN_TAU


def _quadratic_curve(tau0: float, sd_u: float, prior: float, T: float = 3600.0):
    taus = tau_grid(prior)
    ll = -0.5 * ((np.log(taus) - math.log(tau0)) / sd_u) ** 2
    return flight_curve(taus, ll + 1234.5, tau_prior_s=prior, T_s=T)


def test_quadratic_in_ln_tau_gives_its_maximum_and_wilks_interval():
    # a cubic spline reproduces a quadratic exactly: the only error is the dense search grid
    tau0, sd_u = 830.0, 0.21
    curve = _quadratic_curve(tau0, sd_u, prior=300.0, T=36000.0)
    idn = identify_from_likelihood(curve, sigma=1e-5, model_sd=0.0)
    z = math.sqrt(2 * DROP_95)  # 1.95996...
    assert z == pytest.approx(1.959964, abs=1e-6)
    assert idn.tau_s == pytest.approx(tau0, rel=1e-3)
    lo, hi = idn.tau_ci_s
    assert lo == pytest.approx(tau0 * math.exp(-z * sd_u), rel=1e-4)
    assert hi == pytest.approx(tau0 * math.exp(z * sd_u), rel=1e-4)
    assert idn.alpha_sd == pytest.approx(sd_u / tau0, rel=1e-2)  # delta method
    assert idn.sigma == 1e-5 and idn.quality == "good" and idn.method.startswith("innovation")
    assert idn.likelihood["taus_s"][2] == 300.0
    ok, why = accept(idn, tau_prior_s=300.0)
    assert ok, why  # 300 s is ln(830/300)/0.21 = 4.8 sd away
    # the default adds the approximation floor in quadrature, at both ends
    wide = identify_from_likelihood(curve)
    sd_tot = math.hypot(sd_u, MODEL_SD_LN_TAU)
    assert wide.tau_s == idn.tau_s and wide.alpha_sd == pytest.approx(sd_tot / tau0, rel=1e-2)
    assert wide.tau_ci_s[0] == pytest.approx(tau0 * math.exp(-z * sd_tot), rel=1e-3)
    assert wide.tau_ci_s[1] == pytest.approx(tau0 * math.exp(z * sd_tot), rel=1e-3)


def test_a_small_sharp_departure_stays_within_the_floor():
    # 30 h of an accelerometer: sd 0.043, tau 14 % low; 3.5 Wilks sd but not adopted
    curve = _quadratic_curve(258.0, 0.043, prior=300.0, T=108000.0)
    assert accept(identify_from_likelihood(curve, model_sd=0.0), tau_prior_s=300.0)[0]
    idn = identify_from_likelihood(curve)
    assert not accept(idn, tau_prior_s=300.0)[0]
    assert idn.tau_ci_s[0] < 300.0 < idn.tau_ci_s[1]


def test_prior_inside_the_interval_is_kept():
    idn = identify_from_likelihood(_quadratic_curve(350.0, 0.2, prior=300.0))
    ok, why = accept(idn, tau_prior_s=300.0)
    assert not ok and "consistent with the prior" in why


def test_edges_flat_and_rising_curves():
    prior = 100.0
    taus = tau_grid(prior)
    flat = flight_curve(taus, np.zeros(taus.size), tau_prior_s=prior, T_s=600.0)
    idn = identify_from_likelihood(flat)
    assert not idn.identified and "flat" in idn.reason
    rising = flight_curve(taus, 3.0 * np.log(taus), tau_prior_s=prior, T_s=600.0)
    up = identify_from_likelihood(rising)
    assert up.identified and up.tau_ci_s[1] is None and up.quality == "poor"
    assert up.tau_s == pytest.approx(taus[-1]) and "longest tau" in up.reason
    assert not accept(up, tau_prior_s=prior)[0] or up.tau_ci_s[0] > prior
    falling = flight_curve(taus, -3.0 * np.log(taus), tau_prior_s=prior, T_s=600.0)
    down = identify_from_likelihood(falling)
    assert not down.identified and "shortest tau" in down.reason


def test_pooling_adds_curves_and_refuses_other_grids():
    a, b = _quadratic_curve(500.0, 0.5, 300.0, T=3600.0), _quadratic_curve(700.0, 0.5, 300.0)
    p = pool_likelihoods([a, b])
    assert p.n_records == 2 and p.T_s == 7200.0
    np.testing.assert_allclose(p.loglik, a.loglik + b.loglik)
    assert p.loglik[2] == 0.0  # relative to the prior
    # two equal-width quadratics pool to the one centred on their geometric mean
    assert identify_from_likelihood(p).tau_s == pytest.approx(math.sqrt(500 * 700), rel=2e-3)
    other = _quadratic_curve(500.0, 0.5, 400.0)
    with pytest.raises(ValueError, match="another tau grid"):
        pool_likelihoods([a, other])
    ids = identify_pooled({"gyro_x": [a, b], "gyro_y": []}, {"gyro_x": 2e-6})
    assert set(ids) == {"gyro_x"} and ids["gyro_x"].n_records == 2


def test_json_round_trip_and_malformed_input():
    c = _quadratic_curve(500.0, 0.4, 300.0)
    back = TauLikelihood.from_json(c.to_json())
    np.testing.assert_array_equal(back.loglik, c.loglik)
    assert back.tau_prior_s == 300.0 and back.n_records == 1
    with pytest.raises(ValueError, match="schema"):
        TauLikelihood.from_json({**c.to_json(), "schema": "x/2"})
    with pytest.raises(ValueError, match="missing or malformed"):
        TauLikelihood.from_json({"taus_s": [1, 2, 3]})
    bad = c.to_json()
    bad["loglik"][3] = float("nan")
    with pytest.raises(ValueError, match="non-finite log-likelihood at tau"):
        TauLikelihood.from_json(bad)
    with pytest.raises(ValueError, match="increasing"):
        TauLikelihood(300.0, np.array([3.0, 2.0, 1.0]), np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="including 1"):
        tau_grid(300.0, (0.5, 2.0, 4.0))
    with pytest.raises(ValueError, match="prior"):
        flight_curve([1.0, 2.0, 4.0], [0.0, 0.0, 0.0], tau_prior_s=3.0, T_s=1.0)


def _exact_loglik(n: int, tau: float, sigma: float, r: float):
    """Exact Gaussian log-likelihood of y_k = b_k + v_k (b Gauss-Markov, v white) as a
    function of y: the dense Toeplitz covariance, Cholesky-factored once per tau."""
    cov = toeplitz(sigma**2 * np.exp(-np.arange(n) / tau)) + r * np.eye(n)
    c = cho_factor(cov, lower=True)
    const = -0.5 * (n * math.log(2 * math.pi) + 2 * np.sum(np.log(np.diag(c[0]))))
    return lambda y: float(const - 0.5 * y @ cho_solve(c, y))


def test_wilks_interval_covers_the_truth_at_its_nominal_rate():
    """Monte Carlo: pools of 3 records of a GM process (true tau 20 samples, prior 12) seen
    in white noise; the 95 % interval from the gridded, pooled exact likelihood must cover
    the truth at 95 %: 200 pools give 0.95 +- 0.015, and [0.91, 0.99] holds for a correct
    interval with probability > 99 % (binomial)."""
    rng = np.random.default_rng(20261213)
    tau, sigma, r, n, prior = 20.0, 1.0, 0.5, 300, 12.0
    phi = math.exp(-1.0 / tau)
    taus = tau_grid(prior)
    logliks = [_exact_loglik(n, t, sigma, r) for t in taus]
    covered, ests, sds = 0, [], []
    for _ in range(200):
        curves = []
        for _ in range(3):
            b = np.empty(n)
            b[0] = sigma * rng.standard_normal()
            w = sigma * math.sqrt(1 - phi**2) * rng.standard_normal(n)
            for k in range(1, n):
                b[k] = phi * b[k - 1] + w[k]
            y = b + math.sqrt(r) * rng.standard_normal(n)
            ll = [f(y) for f in logliks]
            curves.append(flight_curve(taus, ll, tau_prior_s=prior, T_s=float(n)))
        idn = identify_from_likelihood(pool_likelihoods(curves), model_sd=0.0)
        assert idn.identified
        lo, hi = idn.tau_ci_s
        covered += lo <= tau and (hi is None or tau <= hi)
        ests.append(math.log(idn.tau_s / tau))
        sds.append(idn.alpha_sd * idn.tau_s)  # reported sd of ln tau
    assert 0.91 <= covered / 200 <= 0.99, covered
    # the reported sd is the spread of the estimates (curvature vs Monte Carlo, within 25 %)
    assert abs(np.median(ests)) < 0.1
    assert np.median(sds) == pytest.approx(np.std(ests), rel=0.25), (np.median(sds), np.std(ests))


def _scale_loglik(u: np.ndarray, u0: float, n: float) -> np.ndarray:
    """Log-likelihood of a scale parameter (n exponential samples of mean e^u0) in u = ln tau:
    sharp and far from quadratic across a ratio-2 grid when n is large."""
    d = np.asarray(u) - u0
    return -n * (np.exp(d) - 1.0 - d)


def test_refinement_places_a_sharp_maximum_the_coarse_grid_cannot():
    from scipy.optimize import brentq

    prior, u0, n = 300.0, math.log(341.0), 500.0  # sd(ln tau) = 1/sqrt(n) = 0.045

    def evaluate(extra):
        taus = tau_grid(prior) if extra is None else np.append(extra["accel_x"], prior)
        taus = np.unique(taus)
        return [{"accel_x": flight_curve(taus, _scale_loglik(np.log(taus), u0, n),
                                         tau_prior_s=prior, T_s=3600.0)}]  # fmt: skip

    coarse = identify_from_likelihood(evaluate(None)[0]["accel_x"], model_sd=0.0)
    assert refinement_taus(evaluate(None)[0]["accel_x"]).size >= 4
    ids, flights = identify_by_likelihood(evaluate, model_sd=0.0)
    fine = ids["accel_x"]
    assert flights[0]["accel_x"].taus_s.size > 6
    # the exact maximum and Wilks interval of the scale log-likelihood
    f = lambda u: _scale_loglik(u, u0, n) + DROP_95  # noqa: E731
    lo, hi = math.exp(brentq(f, u0 - 1, u0)), math.exp(brentq(f, u0, u0 + 1))
    assert fine.tau_s == pytest.approx(341.0, rel=0.005)
    assert fine.tau_ci_s[0] == pytest.approx(lo, rel=0.005)
    assert fine.tau_ci_s[1] == pytest.approx(hi, rel=0.005)
    assert abs(math.log(coarse.tau_s / 341.0)) > abs(math.log(fine.tau_s / 341.0))
    # a wide peak is left alone
    wide = flight_curve(tau_grid(prior), _scale_loglik(np.log(tau_grid(prior)), u0, 3.0),
                        tau_prior_s=prior, T_s=1.0)  # fmt: skip
    assert refinement_taus(wide).size == 0


def test_merge_takes_the_union_and_refuses_other_flights():
    a = _quadratic_curve(500.0, 0.4, 300.0)
    extra = flight_curve([300.0, 410.0, 520.0], [0.0, 1.0, 2.0], tau_prior_s=300.0, T_s=3600.0)
    m = merge_curves(a, extra)
    assert m.taus_s.size == 8 and np.all(np.diff(m.taus_s) > 0)
    assert m.loglik[list(m.taus_s).index(410.0)] == 1.0
    with pytest.raises(ValueError, match="same flights and prior"):
        merge_curves(a, _quadratic_curve(500.0, 0.4, 400.0))


def test_greedy_tuning_adopts_the_cause_and_re_identifies_the_coupled_axis():
    """A toy of coupling: gyro x is 1000 s against a 300 s prior; accel y's own tau is
    right (300 s), but its slice is pulled to 380 s while gyro x is mis-modelled. Adopting
    both at once would retune accel y; one at a time, accel y is re-identified under the
    adopted gyro x and kept."""
    prior = {"gyro_x": 300.0, "accel_y": 300.0}
    calls = []

    def evaluate(taus, extra):
        calls.append((dict(taus), extra is not None))
        peaks = {"gyro_x": 1000.0, "accel_y": 300.0 if taus["gyro_x"] > 600 else 380.0}
        out = {}
        for s, tau_p in taus.items():
            grid = tau_grid(tau_p) if extra is None or s not in extra else np.unique(
                np.append(extra[s], tau_p))  # fmt: skip
            ll = _scale_loglik(np.log(grid), math.log(peaks[s]), 400.0)
            out[s] = flight_curve(grid, ll, tau_prior_s=tau_p, T_s=3600.0)
        return [out]

    ids, taus, order, flights = tune_by_likelihood(evaluate, prior)
    assert order == ["gyro_x"]
    assert taus["gyro_x"] == pytest.approx(1000.0, rel=0.01) and taus["accel_y"] == 300.0
    assert not accept(ids["accel_y"], tau_prior_s=300.0)[0]
    assert accept(ids["gyro_x"], tau_prior_s=300.0)[0]  # against the original prior
    assert calls[0] == (prior, False) and any(t["gyro_x"] > 600 for t, _ in calls)
    assert set(flights[0]) == {"gyro_x", "accel_y"}
