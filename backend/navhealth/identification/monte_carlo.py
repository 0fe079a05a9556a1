"""Monte-Carlo figures of the Gauss-Markov identification (``make validate``).

Kept apart from the estimator so that it may use both :mod:`gauss_markov` and :mod:`pooling`
(pooling builds on gauss_markov; a figure of pooled accuracy inside gauss_markov made the two
import each other).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from navhealth.identification.gauss_markov import identify
from navhealth.identification.gm_process import simulate_gauss_markov
from navhealth.identification.pooling import pool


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
