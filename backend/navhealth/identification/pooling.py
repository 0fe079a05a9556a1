"""Pooling identification over several flights of the same sensor serial (ALGORITHMS 6.2).

Notes
-----
The per-flight unbiased ACFs are combined lag by lag, weighted by their numbers of products
(record length): ``R_m = sum_j c_jm R_jm / sum_j c_jm``. The same fit is applied to the
pooled ACF, and the same bootstrap belt gives the interval: each replicate simulates one
independent Gauss-Markov record per flight with that flight's length and gaps and pools
them in the same way, so the reported uncertainty is that of the pooled total length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from navhealth.identification.acf import AcfEstimate
from navhealth.identification.gauss_markov import Identification, _check_prior, _identify


def pool(
    acfs: Sequence[AcfEstimate],
    *,
    tau_prior_s: float,
    sigma_prior: float | None = None,
    bootstrap: int = 200,
    seed: int = 0,
    skip_lags_s: float = 0.0,
    smoothing_error_tau_s: float | None = None,
) -> Identification:
    """Identify (tau, sigma) from several records' ACF estimates of one sensor.

    Parameters
    ----------
    acfs : sequence of AcfEstimate
        One per flight, all on the same grid ``dt_s`` (e.g. from :func:`identify` with the same
        prior). Records without usable samples are skipped.
    tau_prior_s, sigma_prior, bootstrap, seed, skip_lags_s, smoothing_error_tau_s
        As for :func:`fit_gauss_markov`. ``smoothing_error_tau_s`` defaults to each record's
        own value (``identify(..., smoothing_error_tau_s=...)``); the correction is per record.

    Returns
    -------
    Identification
        With ``n_records`` the number of records pooled and ``T_s`` their total length.
    """
    _check_prior(tau_prior_s, bootstrap)
    if len(acfs) == 0:
        raise ValueError("pool needs at least one ACF estimate")
    dts = [a.dt_s for a in acfs]
    if any(not math.isclose(d, dts[0], rel_tol=1e-9) for d in dts):
        raise ValueError(f"all ACF estimates must share one dt_s; got {sorted(set(dts))}")
    used = [a for a in acfs if a.n_samples > 0]
    if not used:
        used = list(acfs[:1])
    return _identify(
        used, tau_prior_s=tau_prior_s, sigma_prior=sigma_prior, bootstrap=bootstrap, seed=seed,
        skip_lags_s=skip_lags_s, smoothing_error_tau_s=smoothing_error_tau_s,
    )  # fmt: skip
