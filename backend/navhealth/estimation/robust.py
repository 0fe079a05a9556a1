"""Robust (influence-function) and adaptive scalar updates (ALGORITHMS.md §5).

Notes
-----
The argument of every influence function is u = nu / sqrt(alpha_nom), alpha_nom = h P h' + r_nom.
Form A (§5.2): the weight w = psi(u)/u enters as r_eff = r_nom / w, so each update remains an
exact Kalman update that the smoothers can replay. The adaptive part (§5.3) scales the prior D
by s_a so that the corrected normalised innovation nu^2 / (s_a h P h' + r_eff) equals the
threshold. The diagnostic beta always uses the nominal r.
"""

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _ud_kernels as _k
from .ud import _check_ud

Array = NDArray[np.float64]

#: Instantaneous tolerance gamma^2 = 1 + 3 sqrt(2) for beta ~ chi2(1) (§4).
GAMMA2 = 1.0 + 3.0 * math.sqrt(2.0)
#: Default Huber constant c = gamma = sqrt(1 + 3 sqrt(2)) = 2.290 (§5.1).
HUBER_C = math.sqrt(GAMMA2)

#: Public names of the robust modes and their kernel codes.
ROBUST_MODES = {
    "none": _k.MODE_NONE,
    "huber": _k.MODE_HUBER,
    "chernodarov": _k.MODE_CHERNODAROV,
    "reject": _k.MODE_REJECT,
}


class RobustUpdate(NamedTuple):
    """Result of one robust/adaptive scalar update (nominal statistics first)."""

    x: Array  #: (n,) posterior estimate
    U: Array  #: (n, n) posterior unit upper factor
    d: Array  #: (n,) posterior diagonal factor
    nu: float  #: innovation z - h x_prior
    alpha_nom: float  #: h P h' + r_nom (before any modification)
    beta: float  #: nu^2 / alpha_nom, chi2(1) under H0
    weight: float  #: w = psi(u)/u applied (0: rejected)
    r_eff: float  #: r_nom / w (inf when rejected)
    s_a: float  #: prior inflation factor (1 when not applied)
    alpha_eff: float  #: s_a h P h' + r_eff, the applied innovation variance
    K: Array  #: (n,) applied gain (zeros when rejected)


def robust_mode(name: str) -> int:
    """Kernel code of a robust mode name ('none', 'huber', 'chernodarov', 'reject')."""
    try:
        return ROBUST_MODES[name]
    except KeyError:
        raise ValueError(f"robust must be one of {sorted(ROBUST_MODES)}; got {name!r}") from None


def huber_weight(u: ArrayLike, c: float = HUBER_C) -> Array:
    """Huber weight w(u) = min(1, c/|u|) (§5.1), elementwise."""
    if not c > 0:
        raise ValueError(f"c must be > 0; got {c}")
    u = np.abs(np.asarray(u, dtype=np.float64))
    with np.errstate(divide="ignore"):
        return np.where(u <= c, 1.0, c / np.where(u == 0, 1.0, u))


def chernodarov_weight(u: ArrayLike) -> Array:
    """Chernodarov three-zone weight: 1 for |u| <= 3, 1/3 for 3 < |u| <= 6, 1/|u| beyond."""
    a = np.abs(np.asarray(u, dtype=np.float64))
    return np.where(a <= 3.0, 1.0, np.where(a <= 6.0, 1.0 / 3.0, 1.0 / np.maximum(a, 6.0)))


def adaptive_inflation(
    U: ArrayLike, d: ArrayLike, h: ArrayLike, r_eff: float, nu: float, thr: float = GAMMA2
) -> tuple[float, Array]:
    """Prior inflation factor s_a of §5.3 and the inflated d.

    Returns
    -------
    s_a : float
        (nu^2/thr - r_eff) / (h P h') when nu^2/thr > h P h' + r_eff, else 1.
    d : ndarray, shape (n,)
        s_a * d (U is unchanged).
    """
    U, d = _check_ud(U, d)
    h = np.ascontiguousarray(h, dtype=np.float64).reshape(-1)
    if h.shape != d.shape or not (r_eff > 0 and thr > 0 and np.isfinite(nu)):
        raise ValueError("need h (n,), r_eff > 0, thr > 0 and finite nu")
    d = d.copy()
    s_a = _k.adaptive_inflation(U, d, h, float(r_eff), float(nu), float(thr))
    return float(s_a), d


def robust_update(
    x: ArrayLike,
    U: ArrayLike,
    d: ArrayLike,
    h: ArrayLike,
    r: float,
    z: float,
    *,
    robust: str = "huber",
    c: float = HUBER_C,
    adaptive: bool = False,
    thr: float = GAMMA2,
) -> RobustUpdate:
    """One scalar channel processed as in §5: nominal alpha, beta -> w -> s_a -> Bierman.

    Parameters
    ----------
    x, U, d : array_like
        Prior estimate and factors.
    h : array_like, shape (n,)
        Measurement row.
    r : float
        Nominal noise variance, > 0.
    z : float
        Measurement.
    robust : {'none', 'huber', 'chernodarov', 'reject'}
        Influence function; 'reject' uses w = 0 for |u| > c.
    c : float
        Huber constant / rejection limit on |u|.
    adaptive : bool
        Apply the §5.3 prior inflation.
    thr : float
        Threshold chi2_thr on the corrected normalised innovation (default gamma^2).
    """
    mode = robust_mode(robust)
    U, d = _check_ud(U, d)
    n = U.shape[0]
    x = np.array(x, dtype=np.float64).reshape(-1)
    h = np.ascontiguousarray(h, dtype=np.float64).reshape(-1)
    if x.shape != (n,) or h.shape != (n,):
        raise ValueError(f"x and h must have shape ({n},)")
    if not (r > 0 and c > 0 and thr > 0 and np.isfinite(z)):
        raise ValueError("need r > 0, c > 0, thr > 0 and finite z")
    U, d = U.copy(), d.copy()
    nu = float(z - h @ x)
    K = np.empty(n)
    st = np.empty(8)
    _k.scalar_update(x, U, d, h, float(r), nu, mode, float(c), bool(adaptive), float(thr), K, st)
    return RobustUpdate(
        x, U, d, nu, float(st[0]), float(st[1]), float(st[2]), float(st[3]), float(st[4]),
        float(st[5]), K,
    )  # fmt: skip
