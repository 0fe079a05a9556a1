"""Pooled identification of a Gauss-Markov tau by the innovation likelihood (ALGORITHMS 6.2).

Notes
-----
The ACF route (:mod:`navhealth.identification.gauss_markov`) fits the autocorrelation of the
smoothed estimate. For a weakly observable state whose prior model is wrong that estimate is
shaped by the prior and is no longer orthogonal to its own error, so the route cannot recover
the true tau: on the paper's case at mid-grade (gyro x, true tau 1000 s, prior 300 s) it
pools 30 flight-hours to 394 s (docs/validation.md).

The data still hold the information. The forward filter's innovations are the
prediction-error decomposition of the observations' Gaussian likelihood,
``ln L = -1/2 sum_k (ln alpha_k + nu_k^2 / alpha_k) + const``, so re-filtering a flight with
the sensor's tau set to each value of a grid gives that flight's log-likelihood curve over
tau. Pooling flights is adding their curves. The estimate is the maximum of a cubic spline in
``ln tau`` through the pooled curve, and the 95 % interval is where the curve lies within
``chi2_1(0.95) / 2 = 1.92`` of its maximum (Wilks). The other parameters stay at the model's
values: this is the likelihood along tau, sigma held at the model's steady-state value.

The grid is fixed in factors of the prior tau (:data:`GRID_FACTORS`), so each flight's curve
can be computed once, stored and pooled later by addition; curves on different grids (flights
analysed under different priors) cannot be added and are refused.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from navhealth.identification.gauss_markov import Identification

SCHEMA = "navhealth.tau-likelihood/1"
#: tau grid in factors of the prior; ratio 2 keeps the pooled curve smooth between nodes
#: (5 extra filter runs per sensor and flight) and spans a prior 4x too long to 8x too short
GRID_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
#: chi2_1(0.95) / 2: the log-likelihood drop at the ends of the 95 % interval
DROP_95 = 1.9207294103470994
METHOD = "innovation-likelihood+wilks"


@dataclass(frozen=True, eq=False)
class TauLikelihood:
    """Log-likelihood of the innovations over one sensor's tau (one flight, or a pool).

    Attributes
    ----------
    tau_prior_s : float
        The model's tau the grid is built on.
    taus_s : ndarray
        Grid of tau values, increasing.
    loglik : ndarray
        Log-likelihood at each grid value relative to its value at the prior tau (so the
        curves of different flights add without their large constant terms).
    T_s : float
        Total flight time behind the curve, s.
    n_records : int
        Flights summed into the curve.
    """

    tau_prior_s: float
    taus_s: np.ndarray
    loglik: np.ndarray
    T_s: float
    n_records: int = 1

    def __post_init__(self) -> None:
        taus, ll = np.asarray(self.taus_s, float), np.asarray(self.loglik, float)
        if taus.ndim != 1 or taus.size < 3 or taus.shape != ll.shape:
            raise ValueError("tau likelihood: need at least 3 grid values and one loglik each")
        if not (np.all(taus > 0) and np.all(np.diff(taus) > 0)):
            raise ValueError("tau likelihood: the tau grid must be positive and increasing")
        if not np.all(np.isfinite(ll)):
            bad = [f"{t:.4g} s" for t, v in zip(taus, ll, strict=True) if not np.isfinite(v)]
            raise ValueError(f"tau likelihood: non-finite log-likelihood at tau = {bad}")
        if not (self.tau_prior_s > 0 and self.T_s >= 0 and self.n_records >= 1):
            raise ValueError("tau likelihood: need tau_prior_s > 0, T_s >= 0, n_records >= 1")
        object.__setattr__(self, "taus_s", taus)
        object.__setattr__(self, "loglik", ll)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (schema ``navhealth.tau-likelihood/1``)."""
        return {
            "schema": SCHEMA,
            "tau_prior_s": float(self.tau_prior_s),
            "taus_s": [float(v) for v in self.taus_s],
            "loglik": [float(v) for v in self.loglik],
            "T_s": float(self.T_s),
            "n_records": int(self.n_records),
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TauLikelihood:
        """Inverse of :meth:`to_json`; raises ``ValueError`` on a malformed dict."""
        if d.get("schema", SCHEMA) != SCHEMA:
            raise ValueError(f"tau likelihood: schema must be {SCHEMA!r}, got {d.get('schema')!r}")
        try:
            return cls(
                tau_prior_s=float(d["tau_prior_s"]),
                taus_s=np.asarray(d["taus_s"], dtype=float),
                loglik=np.asarray(d["loglik"], dtype=float),
                T_s=float(d["T_s"]),
                n_records=int(d.get("n_records", 1)),
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"tau likelihood: missing or malformed field ({exc})") from None


def tau_grid(tau_prior_s: float, factors: Sequence[float] = GRID_FACTORS) -> np.ndarray:
    """The tau values a flight is re-filtered at: ``factors`` times the prior, increasing.

    The prior itself (factor 1) must be among them: the curves are stored relative to it.
    """
    f = np.asarray(sorted(factors), dtype=float)
    if not tau_prior_s > 0 or f.size < 3 or np.any(f <= 0) or not np.any(np.isclose(f, 1.0)):
        raise ValueError("tau grid: need tau_prior_s > 0 and >= 3 positive factors including 1")
    return tau_prior_s * f


def flight_curve(
    taus_s: Sequence[float], loglik: Sequence[float], *, tau_prior_s: float, T_s: float
) -> TauLikelihood:
    """One flight's curve from the absolute log-likelihoods of its runs at ``taus_s``."""
    taus, ll = np.asarray(taus_s, float), np.asarray(loglik, float)
    i0 = np.flatnonzero(np.isclose(taus, tau_prior_s, rtol=1e-9))
    if i0.size != 1:
        raise ValueError(f"tau likelihood: the grid must hold the prior {tau_prior_s:.6g} s once")
    return TauLikelihood(tau_prior_s, taus, ll - ll[i0[0]], T_s)


def pool_likelihoods(curves: Sequence[TauLikelihood]) -> TauLikelihood:
    """Sum the curves of several flights of one sensor (independent flights: logliks add).

    Raises ``ValueError`` when the curves are not on one grid.
    """
    if not curves:
        raise ValueError("pool_likelihoods needs at least one curve")
    ref = curves[0]
    for n, c in enumerate(curves[1:], start=2):
        if c.taus_s.shape != ref.taus_s.shape or not np.allclose(c.taus_s, ref.taus_s, rtol=1e-9):
            raise ValueError(
                f"tau likelihood: curve {n} is on another tau grid "
                f"(prior {c.tau_prior_s:.6g} s vs {ref.tau_prior_s:.6g} s); pool flights "
                "analysed with the same prior"
            )
    return TauLikelihood(
        ref.tau_prior_s,
        ref.taus_s,
        np.sum([c.loglik for c in curves], axis=0),
        float(sum(c.T_s for c in curves)),
        int(sum(c.n_records for c in curves)),
    )


def identify_pooled(
    curves: Mapping[str, Sequence[TauLikelihood]], sigmas: Mapping[str, float] | None = None
) -> dict[str, Identification]:
    """Pool each sensor's flight curves and identify its tau (``navhealth identify``).

    ``sigmas`` gives the held steady-state sigma reported with each sensor's identification.
    Sensors without curves are left out.
    """
    sig = sigmas or {}
    return {
        s: identify_from_likelihood(pool_likelihoods(cs), sigma=sig.get(s))
        for s, cs in curves.items()
        if cs
    }


def _crossing(u: np.ndarray, drop: np.ndarray, j: int, step: int) -> float | None:
    """First u from index j in direction ``step`` where ``drop`` (> 0 inside) reaches 0."""
    k = j
    while 0 <= k + step < u.size:
        if drop[k + step] <= 0:
            a, b = drop[k], drop[k + step]
            return float(u[k] + (u[k + step] - u[k]) * a / (a - b))
        k += step
    return None


def identify_from_likelihood(
    curve: TauLikelihood, *, sigma: float | None = None, n_dense: int = 4001
) -> Identification:
    """Maximum-likelihood tau and its 95 % likelihood interval from a (pooled) curve.

    Parameters
    ----------
    curve : TauLikelihood
        From :func:`flight_curve` or :func:`pool_likelihoods`.
    sigma : float, optional
        The steady-state sigma the curve was computed with (held, reported as is).
    n_dense : int
        Points of the dense ``ln tau`` grid the spline is searched on.

    Returns
    -------
    Identification
        ``method = "innovation-likelihood+wilks"``; ``alpha_sd`` from the curvature at the
        maximum (delta method, ``alpha * sd(ln tau)``). A maximum at the grid's upper end
        gives an interval unbounded above and quality "poor"; a maximum at its lower end, or
        a curve that never drops by 1.92 on either side, is not identified.
    """
    u_grid = np.log(curve.taus_s)
    spline = CubicSpline(u_grid, curve.loglik, bc_type="not-a-knot")
    u = np.linspace(u_grid[0], u_grid[-1], n_dense)
    ll = spline(u)
    j = int(np.argmax(ll))
    drop = ll - ll[j] + DROP_95
    lo, hi = _crossing(u, drop, j, -1), _crossing(u, drop, j, +1)
    T, n = curve.T_s, curve.n_records
    span = f"[{curve.taus_s[0]:.4g}, {curve.taus_s[-1]:.4g}] s"
    if lo is None and hi is None:
        return _not_identified(f"the likelihood is flat over tau in {span}", curve)
    if j == 0 or lo is None:
        return _not_identified(
            f"the likelihood still rises towards the shortest tau of the grid {span}", curve
        )
    u_hat = float(u[j])
    tau = math.exp(u_hat)
    curv = -float(spline(u_hat, 2))
    if curv > 0:
        sd_u = 1.0 / math.sqrt(curv)
    else:  # flat-topped: the interval's half-width in sd units
        sd_u = ((hi if hi is not None else u_grid[-1]) - lo) / (2 * 1.959964)
    reasons = []
    at_edge = j == u.size - 1
    if at_edge:
        reasons.append(f"maximum at the grid's longest tau {curve.taus_s[-1]:.4g} s")
    if hi is None:
        reasons.append("interval unbounded above (long tau not excluded)")
    ci = (math.exp(lo), None if hi is None else math.exp(hi))
    n_c = T / tau
    if hi is not None and not at_edge and (ci[1] - ci[0]) / tau < 1.0 and n_c >= 5:
        quality = "good"
    elif hi is not None and not at_edge:
        quality = "fair"
    else:
        quality = "poor"
    return Identification(
        tau_s=tau,
        sigma=sigma,
        alpha=1.0 / tau,
        tau_ci_s=ci,
        alpha_sd=sd_u / tau,
        T_s=T,
        n_records=n,
        lags_used=0,
        quality=quality,
        reason="; ".join(reasons) or None,
        method=METHOD,
        likelihood=curve.to_json(),
    )


def _not_identified(reason: str, curve: TauLikelihood) -> Identification:
    return Identification(
        None, None, None, None, None, curve.T_s, curve.n_records, 0, "none", reason, METHOD,
        likelihood=curve.to_json(),
    )  # fmt: skip
