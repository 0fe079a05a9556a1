"""Identification of first-order Gauss-Markov sensor errors and model tuning (ALGORITHMS 6).

Public API
----------
sample_acf, AcfEstimate, observable_mask : per-record unbiased ACF (storable for pooling).
fit_gauss_markov, identify, Identification : LS fit of sigma^2 exp(-alpha t), 95 % interval.
pool : the same over several flights of one sensor.
TauLikelihood, tau_grid, flight_curve, pool_likelihoods, identify_from_likelihood,
identify_pooled, identify_by_likelihood (with refinement), tune_by_likelihood (greedy,
iterated) : pooled
    identification by the innovation likelihood over tau (flights re-filtered on a tau grid).
accept, tune_model, iterate_tuning : acceptance rule and the tuned sensor model.
simulate_gauss_markov, validate_identification : exact AR(1) records; Monte-Carlo figures.
"""

from navhealth.identification.acf import AcfEstimate, observable_mask, sample_acf
from navhealth.identification.gauss_markov import (
    Identification,
    decimation_factor,
    fit_gauss_markov,
    identify,
)
from navhealth.identification.gm_process import simulate_gauss_markov
from navhealth.identification.likelihood import (
    TauLikelihood,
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
from navhealth.identification.monte_carlo import validate_identification
from navhealth.identification.pooling import pool
from navhealth.identification.tuning import accept, iterate_tuning, tune_model

__all__ = [
    "AcfEstimate",
    "Identification",
    "TauLikelihood",
    "accept",
    "decimation_factor",
    "fit_gauss_markov",
    "flight_curve",
    "identify",
    "identify_by_likelihood",
    "identify_from_likelihood",
    "identify_pooled",
    "iterate_tuning",
    "observable_mask",
    "pool",
    "merge_curves",
    "pool_likelihoods",
    "refinement_taus",
    "sample_acf",
    "simulate_gauss_markov",
    "tau_grid",
    "tune_by_likelihood",
    "tune_model",
    "validate_identification",
]
