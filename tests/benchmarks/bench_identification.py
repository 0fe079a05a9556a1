"""Benchmark: Gauss-Markov identification with its bootstrap-belt interval.

Run ``python tests/benchmarks/bench_identification.py``. Cases: a one-hour record at 10 Hz
(decimated inside to 6 s for tau_prior = 300 s), a one-hour record at 1 s, and a pool of 30
one-hour flights. Baseline measured in the same run: a naive percentile bootstrap that calls
``scipy.optimize.curve_fit`` on every one of the B = 200 replicates' ACFs.

Also the first pass of ``navhealth identify``'s likelihood route on a 1 h flight (every
sensor's tau grid, 31 forward runs), against one forward run of the same flight measured in the
same run: its cost should be the runs themselves (ratio to 31 runs about 1).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import curve_fit

from navhealth.identification import identify, pool, simulate_gauss_markov
from navhealth.identification.acf import _acf_rows

TARGET_10HZ_S = 0.050
TARGET_1S_S = 0.020
B = 200


def _best(fn, repeat: int = 5) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _curve_fit_bootstrap(y: np.ndarray, dt: float) -> None:
    """Naive baseline: curve_fit sigma^2 exp(-alpha t) on B simulated records' ACFs."""
    k = 60 if dt == 0.1 else 6
    yd = y[::k]
    dd = dt * k
    L = 50
    w = np.ones(yd.size, bool)
    r = _acf_rows(yd[None], w, L)[0][0]
    t = dd * np.arange(L + 1)

    def f(t, s2, a):
        return s2 * np.exp(-a * t)

    p, _ = curve_fit(f, t, r, p0=(r[0], 1 / 300))
    sims = simulate_gauss_markov(yd.size, dd, 1 / p[1], math.sqrt(p[0]), size=B, rng=0)
    R = _acf_rows(sims, w, L)[0]
    for rb in R:
        curve_fit(f, t, rb, p0=p)


def _likelihood() -> None:
    from navhealth.estimation import FilterOptions, run_forward
    from navhealth.identification.refilter import flight_tau_likelihoods
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    model = default_model()
    log = simulate_flight(duration_s=3600.0, seed=7)
    opts = FilterOptions(adaptive=False)
    run_forward(log, model, opts)  # warm-up (numba caches)
    tf = _best(lambda: run_forward(log, model, opts), repeat=3)
    runs = []
    t0 = time.perf_counter()
    flight_tau_likelihoods(log, model, progress=lambda done, total: runs.append(total))
    tl = time.perf_counter() - t0
    n = runs[-1]
    print(f"\n{'identify --method likelihood, 1 h flight':44s} {'measured':>10s} "
          f"{'baseline':>10s} {'ratio':>8s}")  # fmt: skip
    print(f"{f'first pass: {n} forward runs, all sensors':44s} {tl:9.2f}s "
          f"{n * tf:9.2f}s {tl / (n * tf):8.2f}")  # fmt: skip
    print(f"{'baseline: one forward run (x runs)':44s} {tf:9.2f}s")


def main() -> None:
    rng = np.random.default_rng(1)
    y10 = simulate_gauss_markov(36_000, 0.1, 1000.0, 4.8e-7, rng=rng)[0]
    y1 = simulate_gauss_markov(3_600, 1.0, 1000.0, 4.8e-7, rng=rng)[0]
    acfs = [
        identify(y, 1.0, tau_prior_s=300.0, bootstrap=0)[1]
        for y in simulate_gauss_markov(3_600, 1.0, 1000.0, size=30, rng=rng)
    ]
    identify(y1, 1.0, tau_prior_s=300.0)  # warm-up
    t10 = _best(lambda: identify(y10, 0.1, tau_prior_s=300.0, bootstrap=B))
    t1 = _best(lambda: identify(y1, 1.0, tau_prior_s=300.0, bootstrap=B))
    tp = _best(lambda: pool(acfs, tau_prior_s=300.0, bootstrap=B), repeat=2)
    tb = _best(lambda: _curve_fit_bootstrap(y10, 0.1), repeat=2)
    print(f"{'case':44s} {'measured':>10s} {'target':>8s} {'vs curve_fit':>13s}")
    print(f"{'1 h at 10 Hz, belt B=200 x 7 points':44s} {t10 * 1e3:8.1f}ms "
          f"{TARGET_10HZ_S * 1e3:6.0f}ms {tb / t10:12.1f}x")  # fmt: skip
    print(f"{'1 h at 1 s (3600 samples), same':44s} {t1 * 1e3:8.1f}ms "
          f"{TARGET_1S_S * 1e3:6.0f}ms {tb / t1:12.1f}x")  # fmt: skip
    print(f"{'pool of 30 one-hour flights, same':44s} {tp * 1e3:8.1f}ms {'-':>8s} {'-':>13s}")
    print(f"{'baseline: curve_fit on each of B=200 (1 pt)':44s} {tb * 1e3:8.1f}ms")
    _likelihood()


if __name__ == "__main__":
    main()
