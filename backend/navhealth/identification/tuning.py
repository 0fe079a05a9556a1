"""Model tuning from identification results: acceptance rule and the updated sensor model.

Notes
-----
ALGORITHMS 6.2 step 9: adopt alpha_hat only if ``|alpha_hat - alpha_prior| > k_sd sd(alpha_hat)``
(k_sd = 2 by default), the prior lies outside the 95 % interval, and tau_hat is within the
physical bounds. The tuned model (DESIGN 5) carries an ``identified`` block per sensor and a
``provenance`` block. :func:`iterate_tuning` re-runs the caller's cycle with the adopted model
until ``|d alpha|/alpha < 5 %`` or 3 iterations.

With k_sd = 2 a correct prior is (wrongly) replaced with probability ~4.6 % per axis, so
about 1 - 0.954^5 ~ 21 % of the time one of five correctly modelled axes is re-tuned; pass
``k_sd = 3.3`` for a family-wise rate below 1 % over six axes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from navhealth.identification.gauss_markov import Identification
from navhealth.sensor_model import SENSORS, SensorModel

DEFAULT_BOUNDS_S = (1.0, 1.0e5)


def accept(
    ident: Identification,
    *,
    tau_prior_s: float,
    bounds: tuple[float, float] = DEFAULT_BOUNDS_S,
    k_sd: float = 2.0,
) -> tuple[bool, str]:
    """Whether to adopt an identified tau in place of the prior, and why (ALGORITHMS 6.2 step 9).

    Adopt only if identified, ``bounds[0] <= tau_hat <= bounds[1]``,
    ``|alpha_hat - 1/tau_prior| > k_sd * alpha_sd`` and the prior is outside ``tau_ci_s``.
    """
    if not (tau_prior_s > 0 and 0 < bounds[0] < bounds[1] and k_sd > 0):
        raise ValueError("need tau_prior_s > 0, 0 < bounds[0] < bounds[1], k_sd > 0")
    if ident.tau_s is None or ident.alpha is None or ident.alpha_sd is None:
        return False, f"not identified: {ident.reason or 'no estimate'}"
    tau = ident.tau_s
    if not bounds[0] <= tau <= bounds[1]:
        return False, (
            f"tau {tau:.4g} s outside the physical bounds [{bounds[0]:.4g}, {bounds[1]:.4g}] s"
        )
    d = abs(ident.alpha - 1.0 / tau_prior_s)
    z = d / ident.alpha_sd if ident.alpha_sd > 0 else math.inf
    if z <= k_sd:
        return False, f"consistent with the prior: |d alpha| = {z:.2f} sd <= {k_sd:g} sd"
    ci = ident.tau_ci_s
    if ci is not None and ci[0] <= tau_prior_s and (ci[1] is None or tau_prior_s <= ci[1]):
        return False, f"prior tau {tau_prior_s:.4g} s inside the 95 % interval"
    return True, f"adopted: |d alpha| = {z:.2f} sd > {k_sd:g} sd, prior outside the 95 % interval"


def tune_model(
    model: SensorModel,
    identified: Mapping[str, Identification],
    *,
    flights: Sequence[str] = (),
    versions: Mapping[str, str] | None = None,
    bounds: tuple[float, float] = DEFAULT_BOUNDS_S,
    k_sd: float = 2.0,
    adopt_sigma: bool = True,
) -> tuple[SensorModel, dict[str, dict[str, Any]]]:
    """Updated sensor model (a copy) from identification results.

    Parameters
    ----------
    model : SensorModel
        The model the identifications were made with (its tau are the priors).
    identified : mapping sensor name -> Identification
        Names ``accel_x`` ... ``gyro_z``; sensors missing from it are left alone.
    flights, versions
        Recorded in the ``identified`` entries and in ``provenance``.
    bounds, k_sd
        Passed to :func:`accept`.
    adopt_sigma : bool
        Also set ``bias_sigma`` to sigma_hat where tau is adopted.

    Returns
    -------
    (SensorModel, dict)
        The tuned copy, whose ``identified`` block holds per sensor ``tau_s, sigma, tau_ci_s,
        adopted, reason, flights`` (and the rest of the identification), and the decisions.
    """
    unknown = set(identified) - set(SENSORS)
    if unknown:
        raise ValueError(f"unknown sensor names {sorted(unknown)}; expected {SENSORS}")
    new = model.model_copy(deep=True)
    block: dict[str, Any] = dict(model.identified or {})
    decisions: dict[str, dict[str, Any]] = {}
    for name in SENSORS:
        if name not in identified:
            continue
        ident = identified[name]
        axis = new.axis(name)
        prior_tau, prior_sigma = float(axis.tau_s), float(axis.bias_sigma)
        adopted, why = accept(ident, tau_prior_s=prior_tau, bounds=bounds, k_sd=k_sd)
        ci = ident.tau_ci_s
        entry: dict[str, Any] = {
            "tau_s": ident.tau_s,
            "sigma": ident.sigma,
            "tau_ci_s": None if ci is None else [ci[0], ci[1]],
            "alpha": ident.alpha,
            "alpha_sd": ident.alpha_sd,
            "T_s": ident.T_s,
            "quality": ident.quality,
            "method": ident.method,
            "n_records": ident.n_records,
            "adopted": adopted,
            "reason": why if ident.identified else (ident.reason or why),
            "prior_tau_s": prior_tau,
            "prior_sigma": prior_sigma,
            "flights": list(flights),
        }
        if ident.likelihood is not None:
            entry["likelihood"] = ident.likelihood
        if adopted:
            axis.tau_s = float(ident.tau_s)  # type: ignore[arg-type]
            if adopt_sigma and ident.sigma is not None and ident.sigma > 0:
                axis.bias_sigma = float(ident.sigma)
        decisions[name] = entry
        block[name] = entry
    new.identified = block
    new.provenance = {
        "source": "navhealth.identification.tune_model",
        "base_model": model.name,
        "flights": list(flights),
        "versions": dict(versions or {}),
        "adopted": [s for s, e in decisions.items() if e["adopted"]],
        "rule": {"k_sd": k_sd, "bounds_s": list(bounds), "adopt_sigma": adopt_sigma},
        "parent": model.provenance,
    }
    new = SensorModel.model_validate(new.to_dict())  # re-validate the edited copy
    return new, decisions


def iterate_tuning(
    run: Callable[[SensorModel], Mapping[str, Identification]],
    model: SensorModel,
    *,
    max_iter: int = 3,
    rtol: float = 0.05,
    flights: Sequence[str] = (),
    versions: Mapping[str, str] | None = None,
    **kw: Any,
) -> tuple[SensorModel, list[dict[str, dict[str, Any]]]]:
    """Tune, re-run with the adopted model, repeat (ALGORITHMS 6.2 step 9).

    ``run(model)`` is the caller's cycle (forward, backward, identification) returning the
    identifications made with ``model``. Stops when nothing is adopted, when every adopted
    alpha moved by less than ``rtol`` relative, or after ``max_iter`` runs. Sensors adopted in
    an earlier iteration stay ``adopted`` in the final block. Returns the final model and the
    decisions of each iteration.
    """
    history: list[dict[str, dict[str, Any]]] = []
    ever: dict[str, int] = {}
    for it in range(max_iter):
        new, dec = tune_model(model, run(model), flights=flights, versions=versions, **kw)
        history.append(dec)
        moved = [
            abs(model.axis(s).tau_s / new.axis(s).tau_s - 1.0)  # |d alpha| / alpha
            for s, e in dec.items()
            if e["adopted"]
        ]
        for s, e in dec.items():
            if e["adopted"]:
                ever[s] = it + 1
        model = new
        if not moved or max(moved) < rtol:
            break
    block = dict(model.identified or {})
    for s, it in ever.items():
        block[s] = {**block[s], "adopted": True, "adopted_in_iteration": it}
    prov = dict(model.provenance or {})
    prov["iterations"] = len(history)
    data = model.to_dict()
    data["identified"], data["provenance"] = block, prov
    return SensorModel.model_validate(data), history
