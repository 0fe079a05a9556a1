"""Slow, obvious oracles for the estimation tests: textbook Joseph-form KF and RTS smoother.

Written from the textbook equations with full covariance matrices and ``np.linalg.solve``;
they share no code with ``navhealth.estimation``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class LinearSystem:
    """A random linear-Gaussian system and one simulated realisation of it."""

    x0: np.ndarray  # (n,) prior mean
    P0: np.ndarray  # (n, n) prior covariance
    Phi: np.ndarray  # (E, n, n), Phi[i]: i -> i+1 (last unused)
    G: np.ndarray  # (E, n, p)
    q: np.ndarray  # (E, p)
    H: np.ndarray  # (E, m, n)
    r: np.ndarray  # (E, m)
    z: np.ndarray  # (E, m), NaN = missing
    x_true: np.ndarray  # (E, n)

    @property
    def Q(self) -> np.ndarray:
        """(E, n, n) G diag(q) G'."""
        return np.einsum("eip,ep,ejp->eij", self.G, self.q, self.G)


def random_spd(rng: np.random.Generator, n: int, cond: float = 100.0) -> np.ndarray:
    """Random SPD matrix with eigenvalues log-uniform in [1, cond]."""
    Qm, _ = np.linalg.qr(rng.standard_normal((n, n)))
    P = (Qm * np.geomspace(1.0, cond, n)) @ Qm.T
    # The product is symmetric only to rounding, which differs between BLAS kernels; the
    # fixture is exactly symmetric so no test depends on one CPU's rounding.
    return 0.5 * (P + P.T)


def random_system(
    rng: np.random.Generator, n: int, m: int, E: int, *, p: int | None = None,
    missing: float = 0.1, fixed_H: bool = False,
) -> LinearSystem:  # fmt: skip
    """Random mildly stable system with m noisy channels per epoch, some missing."""
    p = max(1, n // 2) if p is None else p
    Phi = np.empty((E, n, n))
    for i in range(E):
        Qm, _ = np.linalg.qr(rng.standard_normal((n, n)))
        Phi[i] = 0.98 * Qm @ (np.eye(n) + 0.1 * rng.standard_normal((n, n)) / np.sqrt(n))
    G = rng.standard_normal((E, n, p))
    q = rng.uniform(0.01, 0.1, (E, p))
    H = np.broadcast_to(rng.standard_normal((m, n)), (E, m, n)).copy() if fixed_H else (
        rng.standard_normal((E, m, n)))  # fmt: skip
    r = rng.uniform(0.5, 2.0, (E, m))
    x0 = rng.standard_normal(n)
    P0 = random_spd(rng, n)
    x_true = np.empty((E, n))
    x = x0 + np.linalg.cholesky(P0) @ rng.standard_normal(n)
    z = np.empty((E, m))
    for i in range(E):
        if i > 0:
            x = Phi[i - 1] @ x + G[i - 1] @ (np.sqrt(q[i - 1]) * rng.standard_normal(p))
        x_true[i] = x
        z[i] = H[i] @ x + np.sqrt(r[i]) * rng.standard_normal(m)
    z[rng.random((E, m)) < missing] = np.nan
    return LinearSystem(x0, P0, Phi, G, q, H, r, z, x_true)


@dataclass
class KFResult:
    x_prior: np.ndarray
    P_prior: np.ndarray
    x_post: np.ndarray
    P_post: np.ndarray
    nu: np.ndarray  # (E, m) sequential only
    alpha_nom: np.ndarray
    alpha_eff: np.ndarray
    K: np.ndarray  # (E, m, n) sequential only
    weight: np.ndarray
    s_a: np.ndarray


def joseph_kf(
    sys: LinearSystem,
    *,
    sequential: bool = False,
    weight_fn: Callable[[float], float] | None = None,
    adaptive_thr: float | None = None,
) -> KFResult:
    """Textbook Kalman filter with the Joseph-form covariance update.

    Batch mode processes the available channels of an epoch as one vector measurement.
    Sequential mode processes them one scalar at a time in channel order; a robust weight
    w = weight_fn(nu / sqrt(alpha_nom)) replaces r by r / w (w = 0: skip), and with
    adaptive_thr the prior is scaled by s_a = (nu^2/thr - r/w) / (h P h') when
    nu^2/thr > h P h' + r/w.
    """
    E, m, n = sys.H.shape
    Q = sys.Q
    x, P = sys.x0.copy(), sys.P0.copy()
    out = KFResult(
        x_prior=np.full((E, n), np.nan), P_prior=np.full((E, n, n), np.nan),
        x_post=np.full((E, n), np.nan), P_post=np.full((E, n, n), np.nan),
        nu=np.full((E, m), np.nan), alpha_nom=np.full((E, m), np.nan),
        alpha_eff=np.full((E, m), np.nan), K=np.zeros((E, m, n)), weight=np.zeros((E, m)),
        s_a=np.ones((E, m)),
    )  # fmt: skip
    I = np.eye(n)
    for i in range(E):
        if i > 0:
            x = sys.Phi[i - 1] @ x
            P = sys.Phi[i - 1] @ P @ sys.Phi[i - 1].T + Q[i - 1]
        out.x_prior[i], out.P_prior[i] = x, P
        ok = ~np.isnan(sys.z[i])
        if not sequential:
            if ok.any():
                Hs, R = sys.H[i][ok], np.diag(sys.r[i][ok])
                S = Hs @ P @ Hs.T + R
                Kg = np.linalg.solve(S, Hs @ P).T  # K = P H' S^-1
                x = x + Kg @ (sys.z[i][ok] - Hs @ x)
                B = I - Kg @ Hs
                P = B @ P @ B.T + Kg @ R @ Kg.T
        else:
            for j in np.flatnonzero(ok):
                h, r = sys.H[i, j], sys.r[i, j]
                nu = sys.z[i, j] - h @ x
                a_nom = h @ P @ h + r
                w = 1.0 if weight_fn is None else weight_fn(nu / np.sqrt(a_nom))
                out.nu[i, j], out.alpha_nom[i, j], out.weight[i, j] = nu, a_nom, w
                if w == 0:
                    continue
                r_eff = r / w
                if adaptive_thr is not None:
                    c = h @ P @ h
                    if nu**2 / adaptive_thr > c + r_eff:
                        s = (nu**2 / adaptive_thr - r_eff) / c
                        P = s * P
                        out.s_a[i, j] = s
                alpha = h @ P @ h + r_eff
                Kg = P @ h / alpha
                x = x + Kg * nu
                B = I - np.outer(Kg, h)
                P = B @ P @ B.T + r_eff * np.outer(Kg, Kg)
                out.alpha_eff[i, j], out.K[i, j] = alpha, Kg
        out.x_post[i], out.P_post[i] = x, P
    return out


def rts_reference(
    x_post: np.ndarray, P_post: np.ndarray, x_prior: np.ndarray, P_prior: np.ndarray,
    Phi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Textbook Rauch-Tung-Striebel smoother: A = P Phi' (P-_{i+1})^-1."""
    xs, Ps = x_post.copy(), P_post.copy()
    for i in range(len(xs) - 2, -1, -1):
        A = np.linalg.solve(P_prior[i + 1], Phi[i] @ P_post[i]).T  # P-' A' = Phi P
        xs[i] = x_post[i] + A @ (xs[i + 1] - x_prior[i + 1])
        Ps[i] = P_post[i] + A @ (Ps[i + 1] - P_prior[i + 1]) @ A.T
    return xs, Ps


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b| (a relative error on the array's own scale)."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))
