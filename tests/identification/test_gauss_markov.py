"""Gauss-Markov fit: against scipy's bounded Brent, recovery on long records, coverage of the
95 % interval by Monte Carlo, None with reasons, and the sd is not the naive LS s.e.

Records are exact AR(1) made here with scipy.signal.lfilter (independent of the package's
simulator). Bounds are sized to the information bound sqrt(2 tau / T).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.signal import lfilter

from navhealth.identification import fit_gauss_markov, identify, sample_acf
from navhealth.identification._acf_fit import _fit_rows


def gm(n, dt, tau, sigma=1.0, *, size=1, rng):
    phi = math.exp(-dt / tau)
    e = rng.standard_normal((size, n))
    e[:, 1:] *= math.sqrt(1 - phi**2)
    return sigma * lfilter([1.0], [1.0, -phi], e, axis=1)


def test_fit_matches_bounded_brent_on_the_same_objective():
    rng = np.random.default_rng(11)
    for y in gm(3000, 2.0, 150.0, rng=rng, size=5):
        acf = sample_acf(y, 2.0)
        T, dt, L_cap = acf.T_s, acf.dt_s, acf.lags
        a, s2, L, _ = _fit_rows(acf.r[None], dt=dt, Lcap=L_cap, alpha_lo=1 / (10 * T),
                                alpha_hi=1 / dt, sv=0.0, alpha_prior=1 / 300)  # fmt: skip
        L = int(L[0])
        assert L == int(np.clip(round(0.25 * -dt / math.log(acf.r[1] / acf.r[0]) / dt), 5, L_cap))
        t = dt * np.arange(1, L + 1)

        def F(th, r=acf.r, t=t, L=L):
            return np.sum((r[1 : L + 1] - r[0] * np.exp(-math.exp(th) * t)) ** 2)

        ref = minimize_scalar(F, bounds=(math.log(1 / (10 * T)), math.log(1 / dt)),
                              method="bounded", options={"xatol": 1e-10})  # fmt: skip
        assert a[0] == pytest.approx(math.exp(ref.x), rel=1e-6)
        assert s2[0] == pytest.approx(acf.r[0])


def test_long_records_recover_tau_and_sigma():
    # T = 100 tau: relative sd of tau_hat ~ sqrt(2/100) = 0.14; sigma_hat ~ 0.07
    rng = np.random.default_rng(5)
    tau, sigma, dt = 100.0, 3e-4, 1.0
    rel = []
    for y in gm(10_000, dt, tau, sigma, size=8, rng=rng):
        ident, acf = identify(y, dt, tau_prior_s=tau, bootstrap=0)
        assert acf.dt_s == 2.0  # decimated to tau_prior / 50
        assert abs(ident.tau_s / tau - 1) < 0.55  # 3.9 sd each
        assert abs(ident.sigma / sigma - 1) < 0.3  # > 4 sd
        assert ident.quality in ("good", "fair")
        rel.append(ident.tau_s / tau - 1)
    assert abs(np.mean(rel)) < 0.15  # mean of 8: sd 0.05, 3 sd


def _coverage(rng, n, dt, tau, tau_prior, count):
    hits, alphas, sds = 0, [], []
    for i, y in enumerate(gm(n, dt, tau, size=count, rng=rng)):
        ident, _ = identify(y, dt, tau_prior_s=tau_prior, seed=i)
        assert ident.tau_s is not None, ident.reason
        lo, hi = ident.tau_ci_s
        assert lo <= ident.tau_s and (hi is None or ident.tau_s <= hi)
        hits += lo <= tau and (hi is None or tau <= hi)
        alphas.append(ident.alpha)
        sds.append(ident.alpha_sd)
    return hits, np.array(alphas), np.array(sds)


def test_coverage_one_hour_tau_1000():
    # T = 3.6 tau (the hard case). A 95 % interval covers >= 34 of 40 with prob > 99.4 %.
    hits, _, _ = _coverage(np.random.default_rng(101), 3600, 1.0, 1000.0, 300.0, 40)
    assert hits >= 34


def test_coverage_twenty_tau_and_sd_is_honest():
    # T = 20 tau, tau = prior = 300 s on a 6 s grid.
    hits, alphas, sds = _coverage(np.random.default_rng(202), 1000, 6.0, 300.0, 300.0, 40)
    assert hits >= 34
    spread = np.std(alphas, ddof=1)  # Monte-Carlo sd of alpha_hat over 40 records
    ratio = np.median(sds) / spread
    assert 0.6 < ratio < 1.7, ratio  # 40-sample sd: rel sd ~ 0.12-0.2
    assert np.median(sds) * 300 == pytest.approx(math.sqrt(2 / 20), rel=0.5)


def test_reported_sd_is_not_naive_ls_standard_error():
    rng = np.random.default_rng(7)
    y = gm(6000, 6.0, 300.0, rng=rng)[0]
    ident, acf = identify(y, 6.0, tau_prior_s=300.0)
    L, dt, a = ident.lags_used, acf.dt_s, ident.alpha
    t = dt * np.arange(1, L + 1)
    g = ident.sigma**2 * np.exp(-a * t)
    res = acf.r[1 : L + 1] - g
    J = t * g
    naive = math.sqrt(np.sum(res**2) / (L - 1) / np.sum(J**2))  # s^2 (J'J)^-1
    assert ident.alpha_sd > 10 * naive
    assert ident.alpha_sd == pytest.approx(math.sqrt(2 * a / acf.T_s), rel=0.5)


def test_gaps_are_handled():
    rng = np.random.default_rng(9)
    y = gm(12_000, 1.0, 100.0, rng=rng)[0]
    w = np.ones(y.size, bool)
    for s in range(500, 12_000, 2000):
        w[s : s + 300] = False  # 18 % in six gaps
    y_bad = np.where(w, y, 1e6)  # garbage at unusable samples must not matter
    ident, acf = identify(y_bad, 1.0, tau_prior_s=100.0, mask=w, bootstrap=60)
    ref, _ = identify(np.where(w, y, 0.0), 1.0, tau_prior_s=100.0, mask=w, bootstrap=60)
    assert acf.mask_runs is not None
    assert ident.tau_s == ref.tau_s and ident.tau_ci_s == ref.tau_ci_s
    assert abs(ident.tau_s / 100.0 - 1) < 0.6  # T ~ 98 tau, 4 sd
    assert ident.T_s == pytest.approx(w[::2].sum() * 2.0)


@pytest.mark.parametrize(
    ("y", "mask", "words"),
    [
        (np.zeros(4000), None, "identically zero"),
        (np.full(4000, 2.0), None, "constant"),
        (np.ones(4000), np.zeros(4000, bool), "no usable"),
        (np.ones(500), None, "shorter than 2 correlation times"),
    ],
)
def test_not_identified_with_reason(y, mask, words):
    ident, _ = identify(y, 1.0, tau_prior_s=300.0, mask=mask)
    assert ident.tau_s is None and ident.quality == "none"
    assert words in ident.reason
    assert ident.to_json() is None


def test_white_record_is_at_the_bound():
    y = np.random.default_rng(1).standard_normal(3000)
    ident = fit_gauss_markov(sample_acf(y, 10.0), tau_prior_s=300.0)
    assert ident.tau_s is None and "bound" in ident.reason


def test_to_json_block_and_reproducible_seed():
    y = gm(6000, 6.0, 300.0, rng=np.random.default_rng(4))[0]
    a, _ = identify(y, 6.0, tau_prior_s=300.0, seed=3)
    b, _ = identify(y, 6.0, tau_prior_s=300.0, seed=3)
    assert a.tau_ci_s == b.tau_ci_s
    d = a.to_json()
    assert set(d) == {"tau_s", "sigma", "tau_ci_s", "alpha", "alpha_sd", "T_s", "quality",
                      "method", "n_records"}  # fmt: skip
    assert d["tau_ci_s"][0] < d["tau_s"] and d["n_records"] == 1
    assert d["method"] == "ls-acf+bootstrap-belt"


def test_validation_of_arguments():
    with pytest.raises(ValueError):
        identify(np.ones(10), 1.0, tau_prior_s=-1.0)
    with pytest.raises(ValueError):
        identify(np.ones(10), 1.0, tau_prior_s=10.0, bootstrap=5)


def test_point_estimate_inside_its_interval():
    """The median-unbiased point lies inside its belt interval, even on short records."""
    from navhealth.identification import identify, simulate_gauss_markov

    rng = np.random.default_rng(7)
    for i, y in enumerate(simulate_gauss_markov(3600, 1.0, 1000.0, size=6, rng=rng)):
        a, _ = identify(y, 1.0, tau_prior_s=300.0, seed=i, bootstrap=60)
        if a.tau_s is None:
            continue
        lo, hi = a.tau_ci_s
        assert lo <= a.tau_s and (hi is None or a.tau_s <= hi), (a.tau_s, a.tau_ci_s)
        assert a.bootstrap["alpha_ls"] > 0


def test_smoothing_error_correction_recovers_tau():
    """Step-7 correction: an exact ACF R_x(m) - P exp(-m dt/tau_prior) (a smoothed estimate
    missing a smoothing error that decorrelates like the prior) is fitted back to the true tau;
    the uncorrected fit (sigma^2 = R_0 + P only) reads the missing variance as a fast decay."""
    from navhealth.identification import AcfEstimate, fit_gauss_markov

    dt, L, P = 6.0, 60, 0.4
    m = np.arange(L + 1)
    r = np.exp(-m * dt / 1000.0) - P * np.exp(-m * dt / 300.0)
    acf = AcfEstimate(dt, L, r, np.full(L + 1, 600, np.int64), 3600.0, smoothing_var=P)
    a = fit_gauss_markov(acf, tau_prior_s=300.0, bootstrap=0, smoothing_error_tau_s=300.0)
    b = fit_gauss_markov(acf, tau_prior_s=300.0, bootstrap=0)
    assert a.tau_s == pytest.approx(1000.0, rel=0.03)
    assert a.sigma == pytest.approx(1.0, rel=1e-9)
    assert b.tau_s < 300.0


def test_correction_setting_travels_with_the_acf_to_pooling():
    """identify(..., smoothing_error_tau_s) stores the setting; pool applies it by default."""
    from navhealth.identification import AcfEstimate, pool, simulate_gauss_markov

    rng = np.random.default_rng(11)
    acfs = []
    for y in simulate_gauss_markov(3600, 1.0, 1000.0, size=4, rng=rng):
        _, a = identify(y, 1.0, tau_prior_s=300.0, smoothing_var=0.3, bootstrap=0,
                        smoothing_error_tau_s=300.0)  # fmt: skip
        acfs.append(AcfEstimate.from_json(a.to_json()))
    assert all(a.smoothing_error_tau_s == 300.0 for a in acfs)
    auto = pool(acfs, tau_prior_s=300.0, bootstrap=0)
    explicit = pool(acfs, tau_prior_s=300.0, bootstrap=0, smoothing_error_tau_s=300.0)
    plain = pool([AcfEstimate.from_json({**a.to_json(), "smoothing_error_tau_s": None})
                  for a in acfs], tau_prior_s=300.0, bootstrap=0)  # fmt: skip
    assert auto.tau_s == explicit.tau_s
    assert "corrected" in auto.method and "corrected" not in plain.method
    assert plain.tau_s != auto.tau_s
