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
analysed under different priors) cannot be added and are refused. A pool of many flights of a
well observable sensor peaks far more sharply than the grid's spacing (30 flight-hours of a
mid-grade accelerometer: sd(ln tau) = 0.04 against nodes 0.69 apart), and a spline through
nodes that far down the curve cannot place the maximum; :func:`identify_by_likelihood` then
re-filters the pooled flights at a few more tau around the coarse maximum
(:func:`refinement_taus`) until the nodes bracket it within about one sd.

Each curve is a slice: the other sensors sit at their model values, so a coupled sensor's
curve can be pulled by a wrong tau elsewhere; :func:`tune_by_likelihood` adopts one sensor at
a time, the most significant, and re-identifies the rest under the updated model
(ALGORITHMS 6.2 step 9, iterated). In the paper's case that alone did not keep accel_y: it
stayed 3.0-3.1 sd off under the adopted gyro x, which is the approximation bias that
:data:`MODEL_SD_LN_TAU` allows for.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from navhealth.identification.gauss_markov import Z95, Identification, _none
from navhealth.identification.tuning import DEFAULT_BOUNDS_S, accept

SCHEMA = "navhealth.tau-likelihood/1"
#: tau grid in factors of the prior; ratio 2 keeps the pooled curve smooth between nodes
#: (5 extra filter runs per sensor and flight) and spans a prior 4x too long to 8x too short
GRID_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
#: chi2_1(0.95) / 2: the log-likelihood drop at the ends of the 95 % interval
DROP_95 = Z95**2 / 2
METHOD = "innovation-likelihood+wilks"
#: sd of ln tau added in quadrature to the likelihood's own: the filter's innovation likelihood
#: is an EKF approximation, and on correctly modelled accelerometers (true = prior = 300 s)
#: 30 pooled flight-hours put tau 2-14 % low (ln tau off by up to 0.153, 3.3 of the Wilks
#: sd; docs/validation.md), so the interval and the adoption rule carry this floor
MODEL_SD_LN_TAU = 0.1
#: the likelihood runs' definition (``refilter.likelihood_options``), part of the service's
#: stored-curve key so that a change recomputes them: 2 = the exact filter, rejecting gross
#: glitches only (1 kept the analysis' Huber weighting)
LIKELIHOOD_METHOD = "exact-gross-reject/2"
#: refinement nodes around a coarse maximum, in its sd of ln tau
REFINE_STEPS = (-2.0, -1.0, 0.0, 1.0, 2.0)
#: refine while the nodes bracketing the maximum are more than this many sd apart
REFINE_GAP_SD = 2.0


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
    taus_s: Sequence[float] | np.ndarray,
    loglik: Sequence[float] | np.ndarray,
    *,
    tau_prior_s: float,
    T_s: float,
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


def merge_curves(a: TauLikelihood, b: TauLikelihood) -> TauLikelihood:
    """One flight's curve on the union of two grids (both relative to the same prior run)."""
    if not math.isclose(a.tau_prior_s, b.tau_prior_s, rel_tol=1e-9) or a.n_records != b.n_records:
        raise ValueError("tau likelihood: merge needs curves of the same flights and prior")
    taus, ll = list(a.taus_s), list(a.loglik)
    for t, v in zip(b.taus_s, b.loglik, strict=True):
        if not np.any(np.isclose(a.taus_s, t, rtol=1e-9)):
            taus.append(float(t))
            ll.append(float(v))
    order = np.argsort(taus)
    return TauLikelihood(
        a.tau_prior_s, np.asarray(taus)[order], np.asarray(ll)[order], a.T_s, a.n_records
    )


def _spline_max(curve: TauLikelihood, n_dense: int = 4001):
    u_grid = np.log(curve.taus_s)
    spline = CubicSpline(u_grid, curve.loglik, bc_type="not-a-knot")
    u = np.linspace(u_grid[0], u_grid[-1], n_dense)
    ll = spline(u)
    return u_grid, spline, u, ll, int(np.argmax(ll))


def refinement_taus(curve: TauLikelihood) -> np.ndarray:
    """More tau values for a (pooled) curve whose maximum falls between nodes too far apart.

    Returns the points ``u_hat + REFINE_STEPS * sd`` (in ln tau, sd from the spline's
    curvature) that are not already nodes, or an empty array when the maximum is at a grid end,
    the curve is not concave there, or the nodes around it are within ``REFINE_GAP_SD`` sd.
    """
    u_grid, spline, u, _, j = _spline_max(curve)
    if j == 0 or j == u.size - 1:
        return np.empty(0)
    u_hat = float(u[j])
    curv = -float(spline(u_hat, 2))
    if not curv > 0:
        return np.empty(0)
    sd = 1.0 / math.sqrt(curv)
    k = int(np.searchsorted(u_grid, u_hat))
    gap = u_grid[min(k, u_grid.size - 1)] - u_grid[max(k - 1, 0)]
    if gap <= REFINE_GAP_SD * sd:
        return np.empty(0)
    pts = u_hat + sd * np.asarray(REFINE_STEPS)
    pts = pts[(pts > u_grid[0]) & (pts < u_grid[-1])]
    keep = [p for p in pts if np.min(np.abs(u_grid - p)) > 0.25 * sd]
    return np.exp(np.asarray(keep, dtype=float))


#: ``evaluate(extra)``: every pooled flight's curves, one dict per flight in a fixed order;
#: ``extra`` None for the coarse grid, else sensor -> tau values to add
Evaluate = Callable[[Mapping[str, np.ndarray] | None], list[dict[str, TauLikelihood]]]


def identify_by_likelihood(
    evaluate: Evaluate,
    sigmas: Mapping[str, float] | None = None,
    *,
    max_refine: int = 2,
    model_sd: float = MODEL_SD_LN_TAU,
) -> tuple[dict[str, Identification], list[dict[str, TauLikelihood]]]:
    """Pooled identification of every sensor's tau from the flights ``evaluate`` runs.

    The flights are evaluated on the coarse grid, pooled, and re-evaluated at
    :func:`refinement_taus` of each pooled curve (at most ``max_refine`` times) before the
    final identification (``model_sd`` as for :func:`identify_from_likelihood`). Returns the
    identifications and each flight's final curves.
    """
    flights = evaluate(None)
    if not flights:
        raise ValueError("identify_by_likelihood needs at least one flight")
    sensors = list(flights[0])
    for _ in range(max_refine):
        extra = {}
        for s in sensors:
            t = refinement_taus(pool_likelihoods([f[s] for f in flights]))
            if t.size:
                extra[s] = t
        if not extra:
            break
        more = evaluate(extra)
        flights = [
            {s: merge_curves(f[s], m[s]) if s in m else f[s] for s in sensors}
            for f, m in zip(flights, more, strict=True)
        ]
    curves = {s: [f[s] for f in flights] for s in sensors}
    return identify_pooled(curves, sigmas, model_sd=model_sd), flights


#: ``evaluate(taus, extra)``: as :data:`Evaluate`, with the model's tau set to ``taus``
EvaluateModel = Callable[
    [Mapping[str, float], Mapping[str, np.ndarray] | None], list[dict[str, TauLikelihood]]
]


def tune_by_likelihood(
    evaluate: EvaluateModel,
    prior_taus: Mapping[str, float],
    sigmas: Mapping[str, float] | None = None,
    *,
    k_sd: float = 2.0,
    bounds: tuple[float, float] = DEFAULT_BOUNDS_S,
    max_adopt: int = 3,
    model_sd: float = MODEL_SD_LN_TAU,
) -> tuple[dict[str, Identification], dict[str, float], list[str], list[dict[str, TauLikelihood]]]:
    """Greedy tuning: adopt the most significant tau, re-identify the others, repeat.

    Each round identifies every sensor by :func:`identify_by_likelihood` under the current
    taus; among the sensors :func:`~navhealth.identification.tuning.accept` would adopt
    against their current tau, the one furthest from it (in sd) is adopted. Stops when none
    is, or after ``max_adopt`` adoptions. Returns the last round's identifications, the final
    taus, the order of adoption and the last round's per-flight curves.
    """
    taus = dict(prior_taus)
    order: list[str] = []
    while True:
        ids, flights = identify_by_likelihood(
            lambda extra: evaluate(taus, extra), sigmas, model_sd=model_sd
        )
        if len(order) >= max_adopt:
            break
        best, best_z = None, 0.0
        for s, idn in ids.items():
            ok, _ = accept(idn, tau_prior_s=taus[s], bounds=bounds, k_sd=k_sd)
            if ok and idn.alpha is not None and idn.alpha_sd:
                z = abs(idn.alpha - 1.0 / taus[s]) / idn.alpha_sd
                if z > best_z:
                    best, best_z = s, z
        if best is None:
            break
        taus[best] = float(ids[best].tau_s)  # type: ignore[arg-type]
        order.append(best)
    return ids, taus, order, flights


def identify_pooled(
    curves: Mapping[str, Sequence[TauLikelihood]],
    sigmas: Mapping[str, float] | None = None,
    *,
    model_sd: float = MODEL_SD_LN_TAU,
) -> dict[str, Identification]:
    """Pool each sensor's flight curves and identify its tau (``navhealth identify``).

    ``sigmas`` gives the held steady-state sigma reported with each sensor's identification.
    Sensors without curves are left out.
    """
    sig = sigmas or {}
    return {
        s: identify_from_likelihood(pool_likelihoods(cs), sigma=sig.get(s), model_sd=model_sd)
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
    curve: TauLikelihood,
    *,
    sigma: float | None = None,
    model_sd: float = MODEL_SD_LN_TAU,
    n_dense: int = 4001,
) -> Identification:
    """Maximum-likelihood tau and its 95 % likelihood interval from a (pooled) curve.

    Parameters
    ----------
    curve : TauLikelihood
        From :func:`flight_curve` or :func:`pool_likelihoods`.
    sigma : float, optional
        The steady-state sigma the curve was computed with (held, reported as is).
    model_sd : float
        Floor on the sd of ln tau for the likelihood's own approximation error
        (:data:`MODEL_SD_LN_TAU`); both ends of the Wilks interval move out by
        ``1.96 (sqrt(sd^2 + model_sd^2) - sd)`` and ``alpha_sd`` uses the combined sd. 0 gives
        the plain Wilks interval.
    n_dense : int
        Points of the dense ``ln tau`` grid the spline is searched on.

    Returns
    -------
    Identification
        ``method = "innovation-likelihood+wilks"``; ``alpha_sd`` from the curvature at the
        maximum (delta method, ``alpha * sd(ln tau)``, with the floor). A maximum at the
        grid's upper end gives an interval unbounded above and quality "poor"; a maximum at
        its lower end, or a curve that never drops by 1.92 on either side, is not identified.
    """
    u_grid, spline, u, ll, j = _spline_max(curve, n_dense)
    drop = ll - ll[j] + DROP_95
    lo, hi = _crossing(u, drop, j, -1), _crossing(u, drop, j, +1)
    T, n = curve.T_s, curve.n_records
    span = f"[{curve.taus_s[0]:.4g}, {curve.taus_s[-1]:.4g}] s"
    if lo is None and hi is None:
        return not_identified(f"the likelihood is flat over tau in {span}", curve)
    if j == 0 or lo is None:
        return not_identified(
            f"the likelihood still rises towards the shortest tau of the grid {span}", curve
        )
    u_hat = float(u[j])
    tau = math.exp(u_hat)
    curv = -float(spline(u_hat, 2))
    if curv > 0:
        sd_u = 1.0 / math.sqrt(curv)
    else:  # flat-topped: the interval's half-width in sd units
        sd_u = ((hi if hi is not None else u_grid[-1]) - lo) / (2 * Z95)
    if model_sd < 0:
        raise ValueError(f"model_sd must be >= 0, got {model_sd}")
    sd_tot = math.hypot(sd_u, model_sd)
    widen = Z95 * (sd_tot - sd_u)
    lo, hi = lo - widen, None if hi is None else hi + widen
    reasons = []
    at_edge = j == u.size - 1
    if at_edge:
        reasons.append(f"maximum at the grid's longest tau {curve.taus_s[-1]:.4g} s")
    if hi is None:
        reasons.append("interval unbounded above (long tau not excluded)")
    ci_lo, ci_hi = math.exp(lo), None if hi is None else math.exp(hi)
    ci = (ci_lo, ci_hi)
    n_c = T / tau
    if ci_hi is not None and not at_edge and (ci_hi - ci_lo) / tau < 1.0 and n_c >= 5:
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
        alpha_sd=sd_tot / tau,
        T_s=T,
        n_records=n,
        lags_used=0,
        quality=quality,
        reason="; ".join(reasons) or None,
        method=METHOD,
        likelihood=curve.to_json(),
    )


def not_identified(reason: str, curve: TauLikelihood | None = None) -> Identification:
    """A likelihood identification that found nothing, with the curve behind it if any."""
    if curve is None:
        return _none(reason, 0.0, 0, METHOD)
    return replace(_none(reason, curve.T_s, curve.n_records, METHOD), likelihood=curve.to_json())
