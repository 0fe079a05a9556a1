"""Backward pass of the unified cycle over a closed-loop INS record (step 3).

The modified Bryson-Frazier smoother (ALGORITHMS 3.1) runs on the :class:`ForwardRecord`:
it recomputes each checkpoint segment's U-D factors and gains (see ``forward``), then sweeps
it backward, producing ``d_i = x_{i|i} - x_{i|E} = P_{i|i} lambda_i`` and
``Delta P_i = P_{i|i} Lambda_i P_{i|i}`` (diagonal and the 3x3 block of every sensor triad).

Because the filter runs closed loop, ``x_{i|i}`` was fed back and the corrected solution's
smoothed residual error is ``-d_i``: the smoothed navigation state is the corrected one with the
error estimate ``-d_i`` applied, and the smoothed total sensor error is ``est_i - d_i``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from . import _ins_kernels as K
from .forward import ForwardRecord

FloatArray = NDArray[np.float64]

#: testability guard epsilon_t (ALGORITHMS 3.4): Delta P_kk >= eps_t P_kk
EPS_T = 0.01


@dataclass(frozen=True)
class ErrorLagCovariance:
    """Lag covariance of the smoothing errors of some states, sampled over the flight.

    ``cov[q, l, s] = Cov(e_{j - l step|E}, e_{j|E})`` of state ``states[s]`` at start epoch
    ``j = q stride`` (NaN where the lag reaches before the first epoch). Computed by chaining
    the RTS smoother gains backward from ``P_{j|E}`` (exact for the filter's model). The
    identification adds it back to the ACF of the smoothed estimate (ALGORITHMS 6.2 step 7):
    the estimate is orthogonal to its smoothing error at every lag, so
    ``R_x(m) = R_xhat(m) + R_e(m)``.
    """

    states: NDArray[np.int64]
    step: int  #: epochs between lag samples
    stride: int  #: epochs between start epochs
    cov: NDArray[np.float64]  #: (Q, L + 1, S)

    def acf(self, s: int, mask: NDArray[np.bool_] | None = None) -> FloatArray:
        """Mean lag covariance R_e(m) of state ``states[s]`` at every lag m = 0..L epochs.

        Averaged over the start epochs j where both j and j - m are usable (``mask``, per
        epoch; default all), as the sample ACF averages over usable pairs; linear between
        the sampled lags. NaN at a lag that no usable start reaches.
        """
        Q, Lp1, _ = self.cov.shape
        j = np.arange(Q) * self.stride
        m = np.arange(Lp1) * self.step
        i = j[:, None] - m[None, :]
        ok = i >= 0
        if mask is not None:
            mask = np.asarray(mask, dtype=bool)
            ok &= mask[j][:, None] & mask[np.maximum(i, 0)]
        c = self.cov[:, :, s]
        ok &= np.isfinite(c)
        n = ok.sum(axis=0)
        with np.errstate(invalid="ignore"):
            grid = np.where(n > 0, np.where(ok, c, 0.0).sum(axis=0) / np.maximum(n, 1), np.nan)
        dense = np.arange(m[-1] + 1)
        good = np.isfinite(grid)
        if not good.any():
            return np.full(dense.size, np.nan)
        out = np.interp(dense, m[good], grid[good])
        out[dense > m[good][-1]] = np.nan
        return out


@dataclass
class SmoothedFlight:
    """Smoother output per epoch (axis 0) and state (axis 1).

    Stored: ``d`` (float64), ``diag Delta P`` (float32) and, when asked for, the triads' 3x3
    blocks of Delta P (float32); everything else is derived on first use from them and the
    record, so a 10 h flight's result stays small.
    """

    t: FloatArray  #: (E,) epoch times
    d: FloatArray  #: (E, n) x_{i|i} - x_{i|E}
    dP_diag: NDArray[np.float32]  #: (E, n) diag of Delta P = P Lambda P
    #: triad name -> (E, 3, 3) block of Delta P (``smooth(..., triad_blocks=True)``; else empty)
    blocks: dict[str, NDArray[np.float32]]
    record: ForwardRecord = field(repr=False)
    eps_t: float = EPS_T
    #: sampled smoothing-error lag covariance (see :class:`ErrorLagCovariance`), or None
    error_lags: ErrorLagCovariance | None = None

    @cached_property
    def P_smooth_diag(self) -> FloatArray:
        """(E, n) diag P_{i|E} = diag P_{i|i} - diag Delta P (>= 0)."""
        return np.maximum(self.record.P_diag - self.dP_diag, 0.0)

    @cached_property
    def testable(self) -> NDArray[np.bool_]:
        """(E, n) testability guard Delta P_kk >= eps_t P_kk (ALGORITHMS 3.4)."""
        dP = self.dP_diag
        return (dP > 0.0) & (dP >= self.eps_t * self.record.P_diag)

    @cached_property
    def beta_s(self) -> FloatArray:
        """(E, n) beta_S = d^2 / Delta P_kk where testable, NaN elsewhere."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.testable, self.d**2 / self.dP_diag.astype(np.float64), np.nan)

    @cached_property
    def nav(self) -> FloatArray:
        """(E, 10) smoothed navigation state: the corrected one with -d applied."""
        nav = self.record.nav.copy()
        for i in range(len(nav)):
            K.apply_correction(nav[i], -self.d[i])
        return nav

    @cached_property
    def est(self) -> FloatArray:
        """(E, n - 9) smoothed total sensor errors, est_i - d_i."""
        return self.record.est - self.d[:, 9:]


#: chains kept alive at once by the lag-covariance sampling; they advance together, one RTS
#: gain product per epoch on all their columns (measured at 15 states: 0.09-0.11 s per
#: flight-hour for the products alone, about 0.1 s of smoothing in make bench's cycle)
LAG_CHAINS = 4
#: lag samples over the covered span (intermediate lags are interpolated)
LAG_SAMPLES = 400


def smooth(
    record: ForwardRecord,
    *,
    eps_t: float = EPS_T,
    error_lag_states: Sequence[int] | None = None,
    error_lag_max_s: float | None = None,
    triad_blocks: bool = False,
) -> SmoothedFlight:
    """Smooth a forward record backward in time.

    Parameters
    ----------
    record : ForwardRecord
        Output of :func:`navhealth.estimation.run_forward`.
    eps_t : float
        Testability guard: a state is testable at an epoch only when smoothing reduced its
        variance by at least this fraction.
    error_lag_states : sequence of int, optional
        States whose smoothing-error lag covariance is sampled (see
        :class:`ErrorLagCovariance`); None: none.
    error_lag_max_s : float, optional
        Longest lag sampled; default a tenth of the flight (the identification's lag cap).
    triad_blocks : bool
        Also keep the 3x3 blocks of Delta P of every sensor triad (``blocks``; 36 floats per
        epoch and triad, 52 MB for a 10 h flight at 21 states). No part of the cycle uses
        them, so by default ``blocks`` is empty.

    Returns
    -------
    SmoothedFlight
    """
    if not 0.0 < eps_t < 1.0:
        raise ValueError(f"eps_t must lie in (0, 1), got {eps_t}")
    E, n = record.x.shape
    triads = record.layout.triads
    block_start = np.array(list(triads.values()), dtype=np.int64)
    if not triad_blocks:
        triads = {}
        block_start = np.zeros(0, dtype=np.int64)
    dx = np.zeros((E, n))
    # diag Delta P is stored in float32 (as the record's P_diag; 30 MB per 10 h at 21 states);
    # the kernel accumulates in float64 and rounds once on the store
    dP = np.zeros((E, n), dtype=np.float32)
    blocks = np.zeros((E, len(block_start), 3, 3), dtype=np.float32)
    states = np.asarray(error_lag_states if error_lag_states is not None else [], np.int64)
    if states.size and (states.min() < 0 or states.max() >= n):
        raise ValueError(f"error_lag_states must lie in 0..{n - 1}, got {states.tolist()}")
    step = stride = 1
    lag_cov = np.zeros((0, 1, max(states.size, 1)))
    if states.size and E > 1:
        dt = float(np.median(np.diff(record.t)))
        span = (E - 1) * dt
        max_s = span / 10.0 if error_lag_max_s is None else min(float(error_lag_max_s), span)
        L_ep = max(1, int(math.ceil(max_s / dt)))  # longest lag, epochs
        step = max(1, int(math.ceil(L_ep / LAG_SAMPLES)))
        Lg = int(math.ceil(L_ep / step))
        stride = max(1, int(math.ceil(Lg * step / LAG_CHAINS)))
        lag_cov = np.full(((E - 1) // stride + 1, Lg + 1, states.size), np.nan)
    K.ins_smooth(
        record.lin, record.nu, record.r_eff, record.sa_at, record.sa_val, record.used,
        record.lever_n, record.ci, record.cf, record.ckpt_U, record.ckpt_d, dx, dP, blocks,
        block_start,
        states if states.size else np.zeros(1, np.int64), step, stride, lag_cov,
    )  # fmt: skip
    return SmoothedFlight(
        t=record.t,
        d=dx,
        dP_diag=dP,
        blocks={name: blocks[:, b] for b, name in enumerate(triads)},
        record=record,
        eps_t=eps_t,
        error_lags=(
            ErrorLagCovariance(states, step, stride, lag_cov) if lag_cov.shape[0] else None
        ),
    )
