"""Generic linear U-D Kalman filter that records what the smoothers need (ALGORITHMS §1-§3, §5).

Notes
-----
Model: x_{i+1} = Phi_i x_i + G_i w_i, w_i ~ N(0, diag(q_i)); z_{i,j} = h_{i,j} x_i + v,
v ~ N(0, r_{i,j}). Epoch 0 is a measurement update at the initial prior (x0, P0); every epoch
i >= 1 is a Thornton time update with Phi[i-1], G[i-1], q[i-1] followed by the scalar channels
j = 0..m-1 in that order. z[i, j] = NaN marks a missing channel. The closed-loop INS filter
records the same per-update quantities, so its record feeds the same smoother kernels.
"""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _ud_kernels as _k
from .robust import GAMMA2, HUBER_C, robust_mode
from .ud import ud_factorize

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LinearRecord:
    """Everything a forward U-D pass produced, stacked on epoch axis 0.

    Shapes: E epochs, n states, m channels, p noise inputs. Per-update arrays are (E, m)
    in processing order; unused channels (missing or weight 0) have used = False, K = 0,
    r_eff = alpha_eff = inf (nu and beta NaN when missing).
    """

    x_prior: Array  #: (E, n) x_{i|i-1} (x0 at i = 0)
    U_prior: Array  #: (E, n, n) factors of P_{i|i-1}
    d_prior: Array  #: (E, n)
    x_post: Array  #: (E, n) x_{i|i}
    U_post: Array  #: (E, n, n) factors of P_{i|i}
    d_post: Array  #: (E, n)
    nu: Array  #: (E, m) innovation z - h x at the channel's own prior
    alpha_nom: Array  #: (E, m) h P h' + r_nom
    beta: Array  #: (E, m) nu^2 / alpha_nom, chi2(1) under H0
    r_eff: Array  #: (E, m) r_nom / w
    alpha_eff: Array  #: (E, m) applied innovation variance s_a h P h' + r_eff
    weight: Array  #: (E, m) robust weight w (0 = not used)
    s_a: Array  #: (E, m) adaptive prior-inflation factor (1 = none)
    K: Array  #: (E, m, n) applied gains
    used: NDArray[np.bool_]  #: (E, m) update applied
    H: Array  #: (E, m, n) channel rows h_{i,j}
    r_nom: Array  #: (E, m) nominal noise variances
    Phi: Array  #: (E, n, n) Phi[i] maps epoch i to i+1 (Phi[E-1] = I, unused)
    G: Array  #: (E, n, p) noise input of the step i -> i+1 (G[E-1] unused)
    q: Array  #: (E, p) noise variances of the step i -> i+1 (q[E-1] unused)
    robust: str  #: influence function used
    adaptive: bool  #: §5.3 prior inflation enabled
    gate_c: float  #: Huber constant / rejection limit on |u|
    thr: float  #: adaptive threshold on the corrected normalised innovation

    @property
    def P_post(self) -> Array:
        """(E, n, n) P_{i|i} = U D U' (formed on request)."""
        return np.einsum("eij,ej,ekj->eik", self.U_post, self.d_post, self.U_post)

    @property
    def P_prior(self) -> Array:
        """(E, n, n) P_{i|i-1} = U D U' (formed on request)."""
        return np.einsum("eij,ej,ekj->eik", self.U_prior, self.d_prior, self.U_prior)


def _per_epoch(name: str, A: ArrayLike, E: int, shape: tuple[int, ...], short: bool) -> Array:
    """Broadcast a constant or an (E, *shape) stack (also (E-1, *shape) if short) to (E, *shape).

    A short stack is padded with zeros at epoch E-1 (the unused step after the last epoch).
    """
    A = np.asarray(A, dtype=np.float64)
    if A.shape == shape:
        return np.ascontiguousarray(np.broadcast_to(A, (E, *shape)))
    if A.shape[1:] == shape and (A.shape[0] == E or (short and A.shape[0] == E - 1)):
        out = np.empty((E, *shape))
        out[: A.shape[0]] = A
        if A.shape[0] == E - 1:
            out[E - 1] = 0.0
        return out
    raise ValueError(f"{name} must have shape {shape} or ({E - 1} | {E}, *{shape}); got {A.shape}")


def run_linear_filter(
    x0: ArrayLike,
    P0: ArrayLike,
    Phi: ArrayLike,
    G: ArrayLike,
    q: ArrayLike,
    H: ArrayLike,
    z: ArrayLike,
    r: ArrayLike,
    *,
    robust: str = "none",
    adaptive: bool = False,
    gate_c: float = HUBER_C,
    thr: float = GAMMA2,
) -> LinearRecord:
    """Run the sequential-scalar U-D filter over a linear system and record it.

    Parameters
    ----------
    x0 : array_like, shape (n,)
        Prior mean of x_0.
    P0 : array_like, shape (n, n)
        Prior covariance of x_0 (symmetric PSD).
    Phi : array_like, shape (n, n) or (E-1 | E, n, n)
        Transition; Phi[i] maps epoch i to i+1.
    G : array_like, shape (n, p) or (E-1 | E, n, p)
        Process noise input; Q_i = G_i diag(q_i) G_i'.
    q : array_like, shape (p,) or (E-1 | E, p)
        Process noise variances, >= 0.
    H : array_like, shape (m, n) or (E, m, n)
        Measurement rows.
    z : array_like, shape (E, m)
        Measurements; NaN marks a missing channel.
    r : float or array_like, shape (m,) or (E, m)
        Nominal (uncorrelated) measurement noise variances, > 0.
    robust : {'none', 'huber', 'chernodarov', 'reject'}
        Influence function (§5.1), entered as r_eff = r / w (Form A, §5.2).
    adaptive : bool
        Apply the §5.3 prior inflation on every used channel whose corrected normalised
        innovation would exceed ``thr``. (The INS loop gates it on the windowed F instead.)
    gate_c : float
        Huber constant (and rejection limit) on |u|, default gamma = sqrt(1 + 3 sqrt(2)).
    thr : float
        Adaptive threshold, default gamma^2.

    Returns
    -------
    LinearRecord
    """
    mode = robust_mode(robust)
    x0 = np.ascontiguousarray(x0, dtype=np.float64).reshape(-1)
    n = x0.shape[0]
    U0, d0 = ud_factorize(P0)
    if U0.shape != (n, n):
        raise ValueError(f"P0 must be ({n}, {n}); got {U0.shape}")
    z = np.ascontiguousarray(z, dtype=np.float64)
    if z.ndim != 2 or z.shape[0] < 1:
        raise ValueError(f"z must be (E, m) with E >= 1; got {z.shape}")
    E, m = z.shape
    Phi = _per_epoch("Phi", Phi, E, (n, n), short=True)
    Phi[E - 1] = np.eye(n)
    G_arr = np.asarray(G, dtype=np.float64)
    p = G_arr.shape[-1]
    G = _per_epoch("G", G_arr, E, (n, p), short=True)
    q = _per_epoch("q", q, E, (p,), short=True)
    H = _per_epoch("H", H, E, (m, n), short=False)
    r_arr = np.asarray(r, dtype=np.float64)
    r_nom = _per_epoch("r", np.full(m, float(r_arr)) if r_arr.ndim == 0 else r_arr, E, (m,), False)
    for name, A in (("x0", x0), ("Phi", Phi), ("G", G), ("q", q), ("H", H), ("r", r_nom)):
        if not np.all(np.isfinite(A)):
            raise ValueError(f"{name} must be finite")
    if np.any(q < 0) or np.any(r_nom <= 0):
        raise ValueError("need q >= 0 and r > 0")
    if not (gate_c > 0 and thr > 0 and math.isfinite(gate_c) and math.isfinite(thr)):
        raise ValueError("need finite gate_c > 0 and thr > 0")

    x_prior, x_post = np.empty((E, n)), np.empty((E, n))
    U_prior, U_post = np.empty((E, n, n)), np.empty((E, n, n))
    d_prior, d_post = np.empty((E, n)), np.empty((E, n))
    nu, alpha_nom, beta = np.empty((E, m)), np.empty((E, m)), np.empty((E, m))
    r_eff, alpha_eff, weight = np.empty((E, m)), np.empty((E, m)), np.empty((E, m))
    s_a, K, used = np.empty((E, m)), np.empty((E, m, n)), np.empty((E, m), dtype=np.bool_)
    _k.linear_forward(
        x0, U0, d0, Phi, G, q, H, z, r_nom, mode, float(gate_c), bool(adaptive), float(thr),
        x_prior, U_prior, d_prior, x_post, U_post, d_post,
        nu, alpha_nom, beta, r_eff, alpha_eff, weight, s_a, K, used,
    )  # fmt: skip
    return LinearRecord(
        x_prior=x_prior, U_prior=U_prior, d_prior=d_prior,
        x_post=x_post, U_post=U_post, d_post=d_post,
        nu=nu, alpha_nom=alpha_nom, beta=beta, r_eff=r_eff, alpha_eff=alpha_eff,
        weight=weight, s_a=s_a, K=K, used=used, H=H, r_nom=r_nom, Phi=Phi, G=G, q=q,
        robust=robust, adaptive=bool(adaptive), gate_c=float(gate_c), thr=float(thr),
    )  # fmt: skip
