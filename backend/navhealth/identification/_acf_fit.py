"""The least-squares fit of sigma^2 exp(-alpha t) to ACF rows and its bootstrap confidence
belt: the computation behind :func:`navhealth.identification.gauss_markov.identify` (the
method is described in that module's docstring)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import fft as sp_fft

from navhealth.identification.acf import AcfEstimate
from navhealth.identification.gm_process import _ar1

GRID = 64  # ln-alpha grid points of the global search
BELT_POINTS = 6  # alpha values of the confidence belt (plus alpha_hat itself)
MIN_SAMPLES = 20
GN_STEPS = 2  # Gauss-Newton refinements after the grid and parabolic step
FLOOR_RECORDS = 0.25  # belt floor: alpha >= 0.25 / longest record (tau <= 4 T)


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
