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
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft as sp_fft
from scipy.signal import lfilter

from navhealth.identification.acf import AcfEstimate, sample_acf

Z95 = 1.959963984540054
GRID = 64  # ln-alpha grid points of the global search
BELT_POINTS = 6  # alpha values of the confidence belt (plus alpha_hat itself)
MIN_SAMPLES = 20
GN_STEPS = 2  # Gauss-Newton refinements after the grid and parabolic step
FLOOR_RECORDS = 0.25  # belt floor: alpha >= 0.25 / longest record (tau <= 4 T)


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


def simulate_gauss_markov(
    n: int, dt_s: float, tau_s: float, sigma: float = 1.0, *, size: int = 1, rng=None
) -> NDArray[np.float64]:
    """Exact discrete first-order Gauss-Markov records, shape (size, n), stationary start.

    ``x_0 ~ N(0, sigma^2)``, ``x_{k+1} = phi x_k + w_k``, ``phi = exp(-dt/tau)``,
    ``Var w = sigma^2 (1 - phi^2)`` (ALGORITHMS 6.1).
    """
    rng = np.random.default_rng(rng)
    x = _ar1(rng.standard_normal((size, n)), math.exp(-dt_s / tau_s))
    return sigma * np.asarray(x, dtype=np.float64)


def _ar1(e: NDArray[np.floating], phi: float) -> NDArray[np.floating]:
    """Unit-variance stationary AR(1) driven by standard normals e (rows are records)."""
    u = e * e.dtype.type(math.sqrt(1.0 - phi * phi))
    u[..., 0] = e[..., 0]  # x_0 ~ N(0, 1)
    b, a = np.array([1.0], e.dtype), np.array([1.0, -phi], e.dtype)
    return lfilter(b, a, u, axis=-1)  # x_k = phi x_{k-1} + u_k


@dataclass
class _Design:
    """Layout shared by the observed and the simulated records: grid, masks, pooling, bounds."""

    dt: float
    masks: list[NDArray[np.bool_]]
    lags: list[int]
    counts: NDArray[np.int64]  # pooled counts per lag
    Lcap: int
    alpha_lo: float
    alpha_hi: float
    alpha_floor: float
    T: float
    sv: float
    m0: int = 0  # first lag of the fit; > 0: tail fit with a free amplitude

    @classmethod
    def from_acfs(cls, acfs: Sequence[AcfEstimate], skip_lags_s: float = 0.0) -> _Design:
        dt = acfs[0].dt_s
        Lmax = max(a.lags for a in acfs)
        counts = np.zeros(Lmax + 1, np.int64)
        for a in acfs:
            counts[: a.lags + 1] += a.counts
        n_max = max(a.n_samples for a in acfs)
        pos = np.flatnonzero(counts[1:] == 0)
        Lcap = min(Lmax, n_max // 10, int(pos[0]) if pos.size else Lmax)
        T = float(sum(a.T_s for a in acfs))
        span = max(a.mask().size for a in acfs) * dt  # longest record, s
        sv = float(sum(a.smoothing_var * a.n_samples for a in acfs) / max(counts[0], 1))
        m0 = int(math.ceil(skip_lags_s / dt - 1e-9)) if skip_lags_s > 0 else 0
        return cls(
            dt=dt,
            masks=[a.mask() for a in acfs],
            lags=[a.lags for a in acfs],
            counts=counts,
            Lcap=Lcap,
            alpha_lo=1.0 / (10.0 * span),
            alpha_hi=1.0 / dt,
            alpha_floor=FLOOR_RECORDS / span,
            T=T,
            sv=sv,
            m0=m0,
        )

    def simulate(self, alpha: float, noise: list[NDArray[np.floating]], r0: float) -> NDArray:
        """Pooled unbiased ACF (B, Lcap+1) of simulated records with this layout."""
        from navhealth.identification.acf import _acf_rows

        phi = math.exp(-alpha * self.dt)
        num = np.zeros((noise[0].shape[0], self.Lcap + 1))
        for e, w, lag in zip(noise, self.masks, self.lags, strict=True):
            lag = min(lag, self.Lcap)
            R, c = _acf_rows(_ar1(e, phi), w, lag, nfft=e.shape[-1])
            num[:, : lag + 1] += R * c  # sum of products
        return num * r0 / np.maximum(self.counts[: self.Lcap + 1], 1)

    def estimate(self, R: NDArray, alpha_prior: float):
        return _fit_rows(
            R,
            dt=self.dt,
            Lcap=self.Lcap,
            alpha_lo=self.alpha_lo,
            alpha_hi=self.alpha_hi,
            sv=self.sv,
            alpha_prior=alpha_prior,
            m0=self.m0,
        )


def _fit_rows(
    R: NDArray[np.float64],
    *,
    dt: float,
    Lcap: int,
    alpha_lo: float,
    alpha_hi: float,
    sv: float,
    alpha_prior: float,
    m0: int = 0,
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """LS fit of s2 exp(-alpha m dt) to each row of R (N, >= Lcap+1): (alpha, s2, L, at_bound).

    ``m0 > 0`` (tail fit): only lags ``m0 <= m <= L`` enter, the amplitude is a free parameter
    (variable projection, ``A(alpha) = sum R_m e_m / sum e_m^2``), and ``L >= m0 + 5``; the
    returned s2 is still ``R_0 + sv`` (the sigma^2 estimate of step 7).
    """
    R = np.atleast_2d(R)
    N = R.shape[0]
    r0, r1 = R[:, 0], R[:, 1]
    s2 = r0 + sv  # sigma^2 = R_0 + mean P_kk|E (step 7)
    ok = (r1 > 0) & (r1 < r0)
    rho = np.where(ok, r1 / np.where(ok, r0, 1.0), 0.5)
    a0 = np.where(ok, -np.log(rho) / dt, alpha_prior)  # lag-1 Yule-Walker start
    L = np.clip(np.rint(0.25 / (a0 * dt)), min(5, Lcap), Lcap).astype(np.int64)
    if m0 > 0:  # tail fit: every lag from the skipped ones up to the cap (M/10)
        # (a lag-1 based L would again be set by the short lags the tail fit leaves out)
        L = np.full(N, Lcap, dtype=np.int64)
    Lc = int(L.max())  # only the lags some row uses
    R = R[:, : Lc + 1].astype(float)
    m = np.arange(1, Lc + 1)
    t = m * dt  # lag times
    W = (m[None, :] <= L[:, None]) & (m[None, :] >= max(m0, 1))
    Rm = np.where(W, R[:, 1:], 0.0)
    if m0 > 0:
        return _fit_tail(Rm, W, t, s2, L, alpha_lo, alpha_hi)

    th = np.linspace(math.log(alpha_lo), math.log(alpha_hi), GRID)
    ag = np.exp(th)
    cross = Rm @ np.exp(-np.outer(t, ag))  # sum_m R_m q^m, q = exp(-alpha dt)
    x = 2.0 * ag * dt  # sum_{m=1..L} q^{2m} = q^2 (1 - q^{2L}) / (1 - q^2)
    geo = np.exp(-x)[None, :] * -np.expm1(-x[None, :] * L[:, None]) / -np.expm1(-x)[None, :]
    F = -2.0 * s2[:, None] * cross + s2[:, None] ** 2 * geo  # F(alpha) - sum R_m^2
    j = np.argmin(F, axis=1)
    at_bound = (j == 0) | (j == GRID - 1)
    jc = np.clip(j, 1, GRID - 2)
    rows = np.arange(N)
    fm, f0, fp = F[rows, jc - 1], F[rows, jc], F[rows, jc + 1]
    h = th[1] - th[0]
    den = fm - 2.0 * f0 + fp
    shift = np.where(den > 0, 0.5 * h * (fm - fp) / np.where(den > 0, den, 1.0), 0.0)
    alpha = np.exp(np.where(at_bound, th[j], th[jc] + np.clip(shift, -h, h)))

    def objective(a: NDArray) -> NDArray:
        res = np.where(W, Rm - s2[:, None] * np.exp(-a[:, None] * t[None, :]), 0.0)
        return np.einsum("ij,ij->i", res, res)

    Fcur = objective(alpha)
    for _ in range(GN_STEPS):  # Gauss-Newton on alpha, kept where F decreases
        g = s2[:, None] * np.exp(-alpha[:, None] * t[None, :])  # g_m = s2 exp(-alpha t_m)
        res = np.where(W, Rm - g, 0.0)  # r_m = R_m - g_m
        J = np.where(W, t[None, :] * g, 0.0)  # t_m g_m = -dg/dalpha
        JJ = np.einsum("ij,ij->i", J, J)
        step = np.einsum("ij,ij->i", res, J) / np.where(JJ > 0, JJ, 1.0)
        a_new = np.clip(alpha - step, 0.5 * alpha, 2.0 * alpha)
        a_new = np.clip(a_new, alpha_lo, alpha_hi)
        F_new = objective(a_new)
        better = (F_new < Fcur) & ~at_bound
        alpha = np.where(better, a_new, alpha)
        Fcur = np.where(better, F_new, Fcur)
    return alpha, s2, L, at_bound


def _fit_tail(
    Rm: NDArray, W: NDArray, t: NDArray, s2: NDArray, L: NDArray, alpha_lo: float, alpha_hi: float
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Free-amplitude fit of A exp(-alpha t) on the masked lags W (variable projection).

    F(alpha) = sum R_m^2 - (sum R_m e_m)^2 / sum e_m^2 on a ln-alpha grid (4 x GRID points),
    then a parabolic step; no Gauss-Newton (the grid spacing is far below the spread).
    """
    N = Rm.shape[0]
    th = np.linspace(math.log(alpha_lo), math.log(alpha_hi), 4 * GRID)
    Eg = np.exp(-np.outer(t, np.exp(th)))  # (lags, grid)
    cross = Rm @ Eg
    geo = W.astype(float) @ (Eg**2)
    F = -(np.where(cross > 0, cross, 0.0) ** 2) / np.maximum(geo, 1e-300)
    j = np.argmin(F, axis=1)
    at_bound = (j == 0) | (j == th.size - 1) | (F[np.arange(N), j] >= 0)
    jc = np.clip(j, 1, th.size - 2)
    rows = np.arange(N)
    fm, f0, fp = F[rows, jc - 1], F[rows, jc], F[rows, jc + 1]
    h = th[1] - th[0]
    den = fm - 2.0 * f0 + fp
    shift = np.where(den > 0, 0.5 * h * (fm - fp) / np.where(den > 0, den, 1.0), 0.0)
    alpha = np.exp(np.where(at_bound, th[j], th[jc] + np.clip(shift, -h, h)))
    return alpha, s2, L, at_bound


def _belt(
    design: _Design, alpha_hat: float, r0: float, alpha_prior: float, B: int, seed: int
) -> dict[str, Any]:
    """Neyman belt of the estimator by parametric bootstrap, common random numbers."""
    rng = np.random.default_rng(seed)
    noise = [  # float32, already zero-padded to the FFT length (the tail is masked out)
        rng.standard_normal((B, sp_fft.next_fast_len(w.size + lag, real=True)), np.float32)
        for w, lag in zip(design.masks, design.lags, strict=True)
    ]
    s = math.sqrt(2.0 / max(alpha_hat * design.T, 0.5))  # ~ relative sd of alpha_hat
    la = math.log(alpha_hat)
    lo = max(math.log(design.alpha_floor), la - max(1.2, 6.0 * s))
    lo = min(lo, la)
    hi = max(min(math.log(0.5 * design.alpha_hi), la + max(0.8, 4.0 * s)), la)
    grid = np.unique(np.concatenate((np.linspace(lo, hi, BELT_POINTS), [la])))
    A = np.empty((grid.size, B))
    for g, lg in enumerate(grid):
        A[g] = design.estimate(design.simulate(math.exp(lg), noise, r0), alpha_prior)[0]
    qlo = np.maximum.accumulate(np.quantile(A, 0.025, axis=1))
    qhi = np.maximum.accumulate(np.quantile(A, 0.975, axis=1))
    qmd = np.maximum.accumulate(np.quantile(A, 0.5, axis=1))
    at = int(np.flatnonzero(grid == la)[0])
    ramp = 1e-12 * np.arange(grid.size)  # strictly increasing for interpolation
    ylo, yhi = np.log(qlo) + ramp, np.log(qhi) + ramp
    ymd = np.log(qmd) + ramp
    # median-unbiased point estimate: q_0.5(alpha_mu) = alpha_hat, clipped to the belt's grid
    # (lies inside the interval by construction: q_0.025 <= q_0.5 <= q_0.975)
    a_mu = math.exp(float(np.interp(la, ymd, grid)))
    # lower alpha end: q_0.975(alpha_L) = alpha_hat; none below the floor -> tau unbounded
    if la <= yhi[0]:
        a_lower = None
    else:
        a_lower = math.exp(float(np.interp(la, yhi, grid)))
    # upper alpha end: q_0.025(alpha_U) = alpha_hat
    a_upper = math.exp(float(np.interp(la, ylo, grid)))
    upper_clipped = la >= ylo[-1]
    return {
        "B": B,
        "alpha_lower": a_lower,
        "alpha_upper": a_upper,
        "upper_clipped": bool(upper_clipped),
        "alpha_sd": float(np.std(A[at], ddof=1)),
        "alpha_median": float(np.median(A[at])),
        "alpha_median_unbiased": a_mu,
        "alpha_ls": alpha_hat,
        "grid_alpha": np.exp(grid).tolist(),
    }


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


def validate_identification(
    *,
    n_records: int = 200,
    n_pools: int = 10,
    tau_s: float = 1000.0,
    tau_prior_s: float = 300.0,
    dt_s: float = 1.0,
    seed: int = 20260,
) -> dict[str, Any]:
    """Monte-Carlo figures of the estimator (for ``make validate``; ~1-3 min on one core).

    Coverage of the 95 % interval and the spread of tau_hat on single records of 3.6 tau
    (one hour at tau = 1000 s) and 20 tau, and the accuracy of pooling 30 one-hour records.
    """
    from navhealth.identification.pooling import pool

    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"tau_true_s": tau_s, "tau_prior_s": tau_prior_s, "dt_s": dt_s}
    for label, T in (("T=3.6tau", 3.6 * tau_s), ("T=20tau", 20.0 * tau_s)):
        n = int(round(T / dt_s))
        cover, taus, alphas, sds, none, unb = 0, [], [], [], 0, 0
        t0 = time.perf_counter()
        for i in range(n_records):
            y = simulate_gauss_markov(n, dt_s, tau_s, rng=rng)[0]
            ident, _ = identify(y, dt_s, tau_prior_s=tau_prior_s, seed=i)
            if ident.tau_ci_s is None or ident.tau_s is None:
                none += 1
                continue
            lo, hi = ident.tau_ci_s
            cover += lo <= tau_s and (hi is None or tau_s <= hi)
            unb += hi is None
            taus.append(ident.tau_s)
            alphas.append(1.0 / ident.tau_s)
            sds.append(float(ident.alpha_sd or 0.0) * tau_s)
        el = time.perf_counter() - t0
        a = np.array(alphas)
        out[label] = {
            "records": n_records,
            "coverage": cover / n_records,
            "not_identified": none,
            "upper_unbounded": unb,
            "median_tau_s": float(np.median(taus)),
            "tau_16_84_s": [float(np.quantile(taus, 0.16)), float(np.quantile(taus, 0.84))],
            "rel_sd_alpha": float(np.std(a * tau_s, ddof=1)),
            "median_reported_rel_sd_alpha": float(np.median(sds)),
            "bound_sqrt_2tau_T": math.sqrt(2.0 * tau_s / T),
            "ms_per_record": 1e3 * el / n_records,
        }
    n1 = int(round(3600.0 / dt_s))
    pooled, covered = [], 0
    for p in range(n_pools):
        acfs = [
            identify(y, dt_s, tau_prior_s=tau_prior_s, bootstrap=0)[1]
            for y in simulate_gauss_markov(n1, dt_s, tau_s, size=30, rng=rng)
        ]
        ident = pool(acfs, tau_prior_s=tau_prior_s, seed=p)
        assert ident.tau_s is not None and ident.tau_ci_s is not None, ident.reason
        pooled.append(ident.tau_s)
        lo, hi = ident.tau_ci_s
        covered += lo <= tau_s and (hi is None or tau_s <= hi)
    rel = np.array(pooled) / tau_s - 1.0
    out["pooled_30x1h"] = {
        "pools": n_pools,
        "rel_error_mean": float(np.mean(rel)),
        "rel_error_sd": float(np.std(rel, ddof=1)) if n_pools > 1 else None,
        "max_abs_rel_error": float(np.max(np.abs(rel))),
        "coverage": covered / n_pools,
        "bound_sqrt_2tau_T": math.sqrt(2.0 * tau_s / (30 * 3600.0)),
    }
    return out
