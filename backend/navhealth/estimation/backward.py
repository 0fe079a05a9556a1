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

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from . import _ins_kernels as K
from .forward import ForwardRecord

FloatArray = NDArray[np.float64]

#: testability guard epsilon_t (ALGORITHMS 3.4): Delta P_kk >= eps_t P_kk
EPS_T = 0.01


@dataclass
class SmoothedFlight:
    """Smoother output per epoch (axis 0) and state (axis 1).

    Stored: ``d``, ``diag Delta P`` and the triads' 3x3 blocks (float32); everything else is
    derived on first use from them and the record, so a 10 h flight's result stays small.
    """

    t: FloatArray  #: (E,) epoch times
    d: FloatArray  #: (E, n) x_{i|i} - x_{i|E}
    dP_diag: FloatArray  #: (E, n) diag of Delta P = P Lambda P
    blocks: dict[str, NDArray[np.float32]]  #: triad name -> (E, 3, 3) block of Delta P
    record: ForwardRecord = field(repr=False)
    eps_t: float = EPS_T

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
            return np.where(self.testable, self.d**2 / self.dP_diag, np.nan)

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


def smooth(record: ForwardRecord, *, eps_t: float = EPS_T) -> SmoothedFlight:
    """Smooth a forward record backward in time.

    Parameters
    ----------
    record : ForwardRecord
        Output of :func:`navhealth.estimation.run_forward`.
    eps_t : float
        Testability guard: a state is testable at an epoch only when smoothing reduced its
        variance by at least this fraction.

    Returns
    -------
    SmoothedFlight
    """
    if not 0.0 < eps_t < 1.0:
        raise ValueError(f"eps_t must lie in (0, 1), got {eps_t}")
    E, n = record.x.shape
    triads = record.layout.triads
    block_start = np.array(list(triads.values()), dtype=np.int64)
    dx = np.zeros((E, n))
    dP = np.zeros((E, n))
    blocks = np.zeros((E, len(block_start), 3, 3), dtype=np.float32)
    K.ins_smooth(
        record.lin, record.nu, record.r_eff, record.s_a, record.used, record.lever_n,
        record.ci, record.cf, record.ckpt_U, record.ckpt_d, dx, dP, blocks, block_start,
    )  # fmt: skip
    return SmoothedFlight(
        t=record.t,
        d=dx,
        dP_diag=dP,
        blocks={name: blocks[:, b] for b, name in enumerate(triads)},
        record=record,
        eps_t=eps_t,
    )
