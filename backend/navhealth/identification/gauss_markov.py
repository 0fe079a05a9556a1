"""First-order Gauss-Markov identification from the ACF of smoothed estimates (ALGORITHMS 6.2).

Notes
-----
Model R(t) = sigma^2 exp(-alpha |t|), tau = 1/alpha. Estimator (steps 4-6): lag-1 start
``alpha0 = -ln(R_1/R_0)/dt``; ``L = clamp(round(0.25/(alpha0 dt)), 5, M/10)``; least squares
``F(alpha) = sum_{m=1..L} (R_m - s2 exp(-alpha m dt))^2`` with ``s2 = R_0 + mean P_kk|E``
(paper's variant, step 7) minimised over ``ln alpha`` on ``[ln(1/(10 T)), ln(1/dt)]``. The
bounded 1-D search is a global grid on ln alpha (64 points, closed-form sums, one matrix
product for a whole batch of records), a parabolic step, then up to three Gauss-Newton steps
``alpha <- alpha - sum r_m t_m g_m / sum (t_m g_m)^2`` kept only where F decreases. It is
vectorised over records so the bootstrap runs the very same estimator (tests compare it with
scipy's bounded Brent on the same F).

Uncertainty (step 8): never the naive LS standard error. The estimator of alpha does not depend
on the scale of y (up to the small P_kk correction), so its law depends on alpha alone, given
dt and the record layout. The 95 % interval is a Neyman confidence belt built by parametric
bootstrap: exact AR(1) records (``phi = exp(-alpha dt)``, stationary start) with the observed
layout (same lengths, same gaps, same pooling) are simulated at 7 values of alpha around the
estimate with common random numbers, the estimator is run on each, and the interval is
``{alpha : q_0.025(alpha) <= alpha_hat <= q_0.975(alpha)}``. Unlike a percentile interval
this stays honest for short records, where alpha_hat is strongly biased high (tau low). When
alpha_hat is inside the central 95 % of the estimates for tau = 4 x the longest record, long
correlation times cannot be excluded and the upper tau end is None. ``alpha_sd`` is the
bootstrap standard deviation of alpha_hat at alpha_hat (close to sqrt(2 alpha/T) for long
records). With ``bootstrap=0`` the interval is alpha_hat +- 1.96 sqrt(2 alpha_hat/T).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navhealth.identification._acf_fit import (
    BELT_POINTS,
    FLOOR_RECORDS,
    GN_STEPS,
    GRID,
    MIN_SAMPLES,
    _belt,
    _Design,
)
from navhealth.identification.acf import AcfEstimate, sample_acf
from navhealth.identification.gm_process import simulate_gauss_markov

Z95 = 1.959963984540054

__all__ = ["BELT_POINTS", "FLOOR_RECORDS", "GN_STEPS", "GRID", "MIN_SAMPLES", "Z95",
           "Identification", "decimation_factor", "fit_gauss_markov", "identify",
           "simulate_gauss_markov"]  # fmt: skip


@dataclass(frozen=True)
class Identification:
    """Result of identifying one Gauss-Markov error (one record or a pool of records).

    Attributes
    ----------
    tau_s, sigma, alpha : float or None
        Correlation time (s), steady-state sigma (unit of y), alpha = 1/tau (1/s); None when
        the record cannot support an estimate (see ``reason``).
    tau_ci_s : (float, float or None) or None
        95 % interval on tau; the upper end is None when long tau cannot be excluded.
    alpha_sd : float or None
        Standard deviation of alpha_hat (bootstrap, or sqrt(2 alpha/T) without bootstrap).
    T_s : float
        Total usable record length, s. n_records: records pooled. lags_used: L of the fit.
    quality : str
        "good" | "fair" | "poor" | "none".
    reason : str or None
        Why it is None or poor.
    method : str
        Estimator and interval, e.g. "ls-acf+bootstrap-belt".
    likelihood : dict or None
        The (pooled) log-likelihood curve over tau behind a likelihood identification
        (``TauLikelihood.to_json``); None for the ACF route.
    """

    tau_s: float | None
    sigma: float | None
    alpha: float | None
    tau_ci_s: tuple[float, float | None] | None
    alpha_sd: float | None
    T_s: float
    n_records: int
    lags_used: int
    quality: str
    reason: str | None
    method: str
    bootstrap: dict[str, Any] | None = field(default=None, compare=False)
    likelihood: dict[str, Any] | None = field(default=None, compare=False)

    @property
    def identified(self) -> bool:
        return self.tau_s is not None

    def to_json(self) -> dict[str, Any] | None:
        """The report's ``sensors.<s>.identified`` block; None (JSON null) when not identified."""
        if self.tau_s is None:
            return None
        ci = self.tau_ci_s
        return {
            "tau_s": self.tau_s,
            "sigma": self.sigma,
            "tau_ci_s": None if ci is None else [ci[0], ci[1]],
            "alpha": self.alpha,
            "alpha_sd": self.alpha_sd,
            "T_s": self.T_s,
            "quality": self.quality,
            "method": self.method,
            "n_records": self.n_records,
            **({} if self.likelihood is None else {"likelihood": self.likelihood}),
        }


def _none(reason: str, T: float, n_records: int, method: str) -> Identification:
    return Identification(None, None, None, None, None, T, n_records, 0, "none", reason, method)


def _identify(
    acfs: Sequence[AcfEstimate],
    *,
    tau_prior_s: float,
    sigma_prior: float | None,
    bootstrap: int,
    seed: int,
    skip_lags_s: float = 0.0,
    smoothing_error_tau_s: float | None = None,
) -> Identification:
    n_rec = len(acfs)
    method = "ls-acf+bootstrap-belt" if bootstrap > 0 else "ls-acf+record-length"
    T = float(sum(a.T_s for a in acfs))
    M = sum(a.n_samples for a in acfs)
    if M == 0:
        return _none("no usable (observable, non-failed) samples", T, n_rec, method)
    if max(a.n_samples for a in acfs) < MIN_SAMPLES:
        return _none(f"too few usable samples (M = {M} < {MIN_SAMPLES})", T, n_rec, method)
    longest = max(a.mask().size for a in acfs) * acfs[0].dt_s
    if longest < 2.0 * tau_prior_s:
        return _none(
            f"record shorter than 2 correlation times (T = {longest:.0f} s < 2 x prior tau "
            f"{tau_prior_s:.0f} s)",
            T,
            n_rec,
            method,
        )
    if not skip_lags_s > 0:  # the records' own setting (pooling repeats the per-flight fit)
        skip_lags_s = max(a.skip_lags_s for a in acfs)
    design = _Design.from_acfs(acfs, skip_lags_s)
    if design.m0 > 0:
        method = method.replace("ls-acf", "ls-acf-tail")
    if design.Lcap < max(2, design.m0 + 5):
        return _none("too few lags with valid products", T, n_rec, method)
    counts = np.maximum(design.counts[: design.Lcap + 1], 1)
    num = np.zeros(design.Lcap + 1)
    lag_t = np.arange(design.Lcap + 1) * design.dt
    corrected = False
    for a in acfs:
        k = min(a.lags, design.Lcap)
        r = a.r[: k + 1]
        tau_e = smoothing_error_tau_s if smoothing_error_tau_s is not None else (
            a.smoothing_error_tau_s)  # fmt: skip
        if a.smoothing_acf is not None:
            # step 7 with the smoother's own lag covariance of its error: R_x = R_yhat + R_e
            # exactly (for the filter's model), the estimate being orthogonal to its error
            r = r + a.smoothing_acf[: k + 1]
            corrected = True
        elif tau_e is not None and a.smoothing_var > 0:
            # step 7: R_x(m) = R_yhat(m) + R_e(m), R_e(m) ~ P_kk|E exp(-m dt / tau_e), per
            # record; the corrected ACF is fitted (and bootstrapped) as a plain GM ACF
            r = r + a.smoothing_var * np.exp(-lag_t[: k + 1] / tau_e)
            corrected = True
        num[: k + 1] += r * a.counts[: k + 1]
    R = num / counts  # pooled ACF, weighted by the number of products
    if corrected:
        design.sv = 0.0
        method = method.replace("ls-acf", "ls-acf-corrected")
    r0 = float(R[0])
    if not r0 > 0:
        return _none("record is identically zero", T, n_rec, method)
    if np.max(np.abs(R - r0)) <= 1e-9 * r0:
        return _none("constant record (no variation to identify)", T, n_rec, method)

    alpha_prior = 1.0 / tau_prior_s
    a, s2, L, at_bound = design.estimate(R[None, :], alpha_prior)
    alpha, lags_used = float(a[0]), int(L[0])
    if at_bound[0]:
        side = "tau >= 10 x record" if alpha <= design.alpha_lo * 1.0001 else "tau <= dt"
        return _none(f"estimate at the bound ({side})", T, n_rec, method)
    sigma = math.sqrt(float(s2[0]))
    boot = None
    if bootstrap > 0:
        boot = _belt(design, alpha, r0, alpha_prior, int(bootstrap), seed)
        alpha_sd = boot["alpha_sd"]
        a_lower, a_upper = boot["alpha_lower"], boot["alpha_upper"]
        # report the median-unbiased estimate (the LS value is kept in the bootstrap block);
        # clipped into the interval, which also holds when the belt's grid was clipped
        alpha = boot["alpha_median_unbiased"]
        alpha = min(max(alpha, a_lower if a_lower is not None else 0.0), a_upper)
    else:
        alpha_sd = math.sqrt(2.0 * alpha / T)  # sd(alpha_hat) ~ sqrt(2 alpha / T)
        a_upper = alpha + Z95 * alpha_sd
        a_lower = alpha - Z95 * alpha_sd if alpha > Z95 * alpha_sd else None
    tau = 1.0 / alpha
    ci = (1.0 / a_upper, None if a_lower is None else 1.0 / a_lower)

    n_c = T / tau  # record length in correlation times
    reasons = []
    if ci[1] is None:
        reasons.append("interval unbounded above (long tau not excluded)")
    rel_width = math.inf if ci[1] is None else (ci[1] - ci[0]) / tau
    if n_c >= 20 and rel_width < 1.0:
        quality = "good"
    elif n_c >= 5 and ci[1] is not None:
        quality = "fair"
    else:
        quality = "poor"
        reasons.append(f"short record: T = {n_c:.1f} tau")
    if sigma_prior is not None and design.sv > 0.25 * sigma_prior**2:
        quality = "poor"
        reasons.append("poorly observable (mean P_kk|E > 0.25 sigma_prior^2)")
    return Identification(
        tau_s=tau,
        sigma=sigma,
        alpha=alpha,
        tau_ci_s=ci,
        alpha_sd=alpha_sd,
        T_s=T,
        n_records=n_rec,
        lags_used=lags_used,
        quality=quality,
        reason="; ".join(reasons) or None,
        method=method,
        bootstrap=boot,
    )


def _check_prior(tau_prior_s: float, bootstrap: int) -> None:
    if not (np.isfinite(tau_prior_s) and tau_prior_s > 0):
        raise ValueError(f"tau_prior_s must be positive and finite, got {tau_prior_s}")
    if bootstrap < 0 or (0 < bootstrap < 40):
        raise ValueError(f"bootstrap must be 0 (record-length sd) or >= 40, got {bootstrap}")


def fit_gauss_markov(
    acf: AcfEstimate,
    *,
    tau_prior_s: float,
    sigma_prior: float | None = None,
    bootstrap: int = 200,
    seed: int = 0,
    skip_lags_s: float = 0.0,
    smoothing_error_tau_s: float | None = None,
) -> Identification:
    """Fit sigma^2 exp(-alpha t) to one record's ACF, with a 95 % interval (ALGORITHMS 6.2 4-8).

    Parameters
    ----------
    acf : AcfEstimate
        From :func:`sample_acf` (on a grid with dt well below tau).
    tau_prior_s : float
        A-priori correlation time, s: the lag-1 fallback and the "too short" test
        (identified None when the record spans less than 2 tau_prior).
    sigma_prior : float, optional
        A-priori sigma; when given, mean P_kk|E above 0.25 sigma_prior^2 makes quality "poor".
    bootstrap : int
        Replicates per belt point (0: the sqrt(2 alpha/T) normal interval instead).
    seed : int
        Seed of the bootstrap (results are reproducible).
    skip_lags_s : float
        Tail fit: lags shorter than this are left out and the amplitude is fitted freely
        (for smoothed estimates of weakly observable states, whose short-lag ACF is flattened
        by the smoother and whose lag-0 value misses the smoothing variance; see
        ``identify``). 0 (default): the plain fit of ALGORITHMS 6.2.
    smoothing_error_tau_s : float, optional
        Correct the sample ACF for the smoothing error before fitting (ALGORITHMS 6.2 step 7):
        ``R_x(m) = R_yhat(m) + R_e(m)`` with ``R_e(m) = mean P_kk|E exp(-m dt / tau_e)``, the
        smoothing error of a weakly observable state decorrelating like the filter's own
        (prior) model, ``tau_e = tau_prior``. Recommended for smoothed estimates (see
        ``identify``). None (default): only sigma^2 = R_0 + mean P_kk|E (paper's variant).

    Returns
    -------
    Identification
        ``tau_s is None`` with a ``reason`` when the record cannot support an estimate. With a
        bootstrap, ``tau_s`` is the median-unbiased estimate (the alpha whose bootstrap
        median equals the least-squares alpha_hat), which always lies inside ``tau_ci_s``.
    """
    _check_prior(tau_prior_s, bootstrap)
    return _identify([acf], tau_prior_s=tau_prior_s, sigma_prior=sigma_prior,
                     bootstrap=bootstrap, seed=seed, skip_lags_s=skip_lags_s,
                     smoothing_error_tau_s=smoothing_error_tau_s)  # fmt: skip


def _decimated_error_acf(
    r_e: ArrayLike, k: int, acf: AcfEstimate, tau_prior_s: float
) -> NDArray[np.float64]:
    """R_e on the decimated lag grid of ``acf`` (lags 0..acf.lags), R_e(0) = smoothing_var."""
    r_e = np.asarray(r_e, dtype=float)
    if r_e.ndim != 1 or r_e.size == 0 or not (np.isfinite(r_e[0]) and r_e[0] > 0):
        raise ValueError("smoothing_acf must be 1-D with a positive, finite lag-0 value")
    m = np.arange(acf.lags + 1) * k  # lags in original samples
    ok = np.flatnonzero(np.isfinite(r_e))
    last = int(ok[-1])
    out = np.interp(m, ok, r_e[ok])
    beyond = m > last  # beyond the sampled lags: the prior's decay from the last value
    out[beyond] = r_e[last] * np.exp(-(m[beyond] - last) * (acf.dt_s / k) / tau_prior_s)
    return out * (acf.smoothing_var / r_e[0])


def decimation_factor(dt_s: float, tau_prior_s: float, per_tau: float = 50.0) -> int:
    """Integer step k so that k dt <= tau_prior / per_tau (at least 1)."""
    return max(1, int(math.floor(tau_prior_s / (per_tau * dt_s) + 1e-9)))


def identify(
    y: ArrayLike,
    dt_s: float,
    *,
    tau_prior_s: float,
    mask: ArrayLike | None = None,
    smoothing_var: float | ArrayLike = 0.0,
    sigma_prior: float | None = None,
    decimate: bool = True,
    bootstrap: int = 200,
    seed: int = 0,
    skip_lags_s: float = 0.0,
    smoothing_error_tau_s: float | None = None,
    smoothing_acf: ArrayLike | None = None,
) -> tuple[Identification, AcfEstimate]:
    """Identify (tau, sigma) of one Gauss-Markov error from its smoothed estimates.

    The record is first sub-sampled by ``k = floor(tau_prior / (50 dt))`` (so the grid is
    Delta = k dt <= tau_prior/50, well inside Delta <= tau/10 unless tau is 5x shorter than
    its prior; the smoothed estimate is already low-pass, so sub-sampling loses nothing that
    the fit uses). A decimated sample is usable when the original one is. ``smoothing_var``
    may be the per-sample P_kk|E (averaged over usable samples). Returns the identification
    and the ACF estimate (store it for pooling).

    For smoothed estimates pass ``smoothing_error_tau_s = tau_prior`` (see
    :func:`fit_gauss_markov`): the smoothed estimate of a weakly observable state misses the
    smoothing error, which is correlated over about the prior's tau, not only at lag 0; the
    plain fit with ``sigma^2 = R_0 + mean P_kk|E`` alone reads the missing variance as a fast
    decay (tau far too short). ``skip_lags_s > 0`` selects the tail fit (lags below it left
    out, free amplitude, every lag up to the cap); on the uncorrected ACF it measured worse
    on gyros, on the exactly corrected one below it is what the cycle uses
    (docs/validation.md).

    Better, pass ``smoothing_acf``: the smoothing error's lag covariance R_e(m) at lags
    m = 0, 1, ... of the original (undecimated) grid, as the smoother computes it
    (:meth:`navhealth.estimation.ErrorLagCovariance.acf` with the same mask). It is
    decimated with the record and scaled so that R_e(0) equals the mean ``smoothing_var``;
    lags it does not reach continue its last value with the prior's decay. It replaces the
    ``smoothing_error_tau_s`` model.
    """
    y = np.asarray(y, dtype=float)
    _check_prior(tau_prior_s, bootstrap)
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be positive and finite, got {dt_s}")
    k = decimation_factor(dt_s, tau_prior_s) if decimate else 1
    sv = np.asarray(smoothing_var, dtype=float)
    if mask is not None:
        w = np.asarray(mask, dtype=bool)
        if w.shape != y.shape:
            raise ValueError(f"mask shape {w.shape} does not match y {y.shape}")
        if sv.ndim == 1 and sv.shape == y.shape:
            sv = np.asarray(np.mean(sv[w]) if w.any() else 0.0)
        w = w[::k]
    else:
        w = None
    if sv.ndim == 1:
        if sv.shape != y.shape:
            raise ValueError(f"smoothing_var must be a scalar or shaped like y {y.shape}")
        sv = np.asarray(np.mean(sv))
    acf = sample_acf(y[::k], dt_s * k, mask=w, smoothing_var=float(sv))
    if smoothing_error_tau_s is not None:
        if not (np.isfinite(smoothing_error_tau_s) and smoothing_error_tau_s > 0):
            raise ValueError(f"smoothing_error_tau_s must be > 0, got {smoothing_error_tau_s}")
        acf = dataclasses.replace(acf, smoothing_error_tau_s=float(smoothing_error_tau_s))
    if skip_lags_s > 0:
        acf = dataclasses.replace(acf, skip_lags_s=float(skip_lags_s))
    if smoothing_acf is not None and acf.n_samples > 0 and acf.smoothing_var > 0:
        acf = dataclasses.replace(
            acf, smoothing_acf=_decimated_error_acf(smoothing_acf, k, acf, tau_prior_s)
        )
    ident = fit_gauss_markov(
        acf, tau_prior_s=tau_prior_s, sigma_prior=sigma_prior, bootstrap=bootstrap, seed=seed,
        skip_lags_s=skip_lags_s, smoothing_error_tau_s=smoothing_error_tau_s,
    )  # fmt: skip
    return ident, acf
