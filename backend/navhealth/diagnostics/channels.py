"""Forward channel statistics: beta, windowed F, exceedances and glitches (ALGORITHMS 4, 7).

Under H0 the normalised innovations are white, so the mean of beta over *non-overlapping*
windows of N updates obeys N F ~ chi2(N); the flight-level rule of ALGORITHMS 7 marks a channel
``failed`` when F exceeds eta^2_N in ``k_failed`` consecutive windows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import chdtri  # not scipy.stats: the same quantile without ~1 s of import

FloatArray = NDArray[np.float64]

#: gamma^2 = 1 + 3 sqrt(2), instantaneous tolerance of beta
GAMMA2 = 1.0 + 3.0 * math.sqrt(2.0)
#: gross-error (glitch) threshold: the chi2(1) quantile at 1 - 1e-7
BETA_GROSS = float(chdtri(1, 1e-7))


def eta2(N: int, rule: str = "3sigma") -> float:
    """Window tolerance of F for N samples: ``1 + 3 sqrt(2/N)`` or the exact chi2 quantile."""
    if rule == "3sigma":
        return 1.0 + 3.0 * math.sqrt(2.0 / N)
    if rule == "quantile":
        return float(chdtri(N, 1.35e-3) / N)
    raise ValueError(f"tolerance rule must be '3sigma' or 'quantile', got {rule!r}")


def window_means(beta: ArrayLike, N: int) -> FloatArray:
    """Means of beta over consecutive non-overlapping windows of N finite samples."""
    b = np.asarray(beta, dtype=float)
    b = b[np.isfinite(b)]
    w = len(b) // N
    return b[: w * N].reshape(w, N).mean(axis=1) if w else np.zeros(0)


def _longest_run(mask: NDArray[np.bool_]) -> int:
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


@dataclass
class ChannelStats:
    """Statistics of one observation channel over a flight."""

    n_updates: int
    beta_mean: float
    beta_max: float
    beta_exceed_fraction: float
    F_max: float
    F_exceed_windows: int
    longest_F_run: int
    state: str
    glitches: list[dict[str, float]] = field(default_factory=list)

    def to_json(self) -> dict[str, object]:
        """The report's ``channels.<name>`` entry."""
        return {
            "beta_max": self.beta_max,
            "beta_mean": self.beta_mean,
            "beta_exceed_fraction": self.beta_exceed_fraction,
            "F_max": self.F_max,
            "F_exceed_windows": self.F_exceed_windows,
            "n_updates": self.n_updates,
            "state": self.state,
        }


def channel_statistics(
    t: ArrayLike,
    beta: ArrayLike,
    *,
    N: int = 30,
    rule: str = "3sigma",
    k_failed: int = 3,
    beta_gross: float = BETA_GROSS,
) -> ChannelStats | None:
    """Flight-level statistics of one channel's beta sequence (NaN where no update).

    Returns None when the channel never updated. The state is ``failed`` when F exceeds
    eta^2_N in ``k_failed`` consecutive non-overlapping windows, else ``serviceable``;
    the degraded rules are applied by the diagnosis on top of this.
    """
    t = np.asarray(t, dtype=float)
    beta = np.asarray(beta, dtype=float)
    ok = np.isfinite(beta)
    if not ok.any():
        return None
    b = beta[ok]
    F = window_means(b, N)
    tol = eta2(N, rule)
    over = F > tol
    run = _longest_run(over)
    glitch_idx = np.flatnonzero(ok & (np.nan_to_num(beta, nan=0.0) > beta_gross))
    return ChannelStats(
        n_updates=int(ok.sum()),
        beta_mean=float(b.mean()),
        beta_max=float(b.max()),
        beta_exceed_fraction=float(np.mean(b > GAMMA2)),
        F_max=float(F.max()) if len(F) else float("nan"),
        F_exceed_windows=int(over.sum()),
        longest_F_run=run,
        state="failed" if run >= k_failed else "serviceable",
        glitches=[{"t_s": float(t[i]), "beta": float(beta[i])} for i in glitch_idx],
    )
