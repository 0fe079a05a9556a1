"""Sample autocorrelation of one (masked) record: what one flight contributes to identification.

Notes
-----
Unbiased estimate without mean removal (ALGORITHMS section 6.2 steps 2-3),
``R_m = sum_l w_l y_l w_{l+m} y_{l+m} / sum_l w_l w_{l+m}`` where ``w`` is the usable-sample
mask (observable, not failed). Products are taken over valid pairs only, so gaps are handled
exactly; ``counts[m]`` is the number of valid pairs at lag m. Computed by FFT, zero-padded to
``M + L`` so no circular products enter.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft as sp_fft

SCHEMA = "navhealth.acf/1"


@dataclass(frozen=True, eq=False)
class AcfEstimate:
    """Unbiased sample autocorrelation of one record (storable as JSON, for pooling).

    Attributes
    ----------
    dt_s : float
        Sample interval of the (decimated) record, s.
    lags : int
        Highest lag L held; ``r`` and ``counts`` have L + 1 entries.
    r : ndarray, shape (L + 1,)
        Unbiased ACF R_0..R_L of the record, no mean removal (unit squared).
    counts : ndarray of int, shape (L + 1,)
        Number of valid products at each lag; ``counts[0]`` is the number of usable samples.
    T_s : float
        Record length used, ``counts[0] * dt_s``.
    smoothing_var : float
        Mean smoothed variance P_{kk|E} over the usable samples (sigma^2 correction, step 7).
    mask_runs : tuple of int or None
        Run lengths of the usable-sample mask (valid, gap, valid, ...), first run valid;
        None when the usable samples form one stretch. Lets the bootstrap reproduce the gaps.
    smoothing_error_tau_s : float or None
        Correlation time assumed for the smoothing error when the record is fitted (set by
        ``identify(..., smoothing_error_tau_s=...)``); pooling applies the same correction.
    smoothing_acf : ndarray, shape (L + 1,), or None
        Lag covariance R_e(m) of the smoothing error on the same lag grid (the smoother's own
        ``ErrorLagCovariance``, averaged over usable pairs, scaled so R_e(0) = smoothing_var).
        When present it is the step-7 correction and ``smoothing_error_tau_s`` is not used.
    skip_lags_s : float
        Tail fit of this record (lags below it left out, free amplitude; 0: full fit), set by
        ``identify(..., skip_lags_s=...)``; pooling repeats it unless told otherwise.
    """

    dt_s: float
    lags: int
    r: NDArray[np.float64]
    counts: NDArray[np.int64]
    T_s: float
    smoothing_var: float = 0.0
    mask_runs: tuple[int, ...] | None = None
    smoothing_error_tau_s: float | None = None
    smoothing_acf: NDArray[np.float64] | None = None
    skip_lags_s: float = 0.0

    @property
    def n_samples(self) -> int:
        """Number of usable samples M."""
        return int(self.counts[0]) if self.counts.size else 0

    def mask(self) -> NDArray[np.bool_]:
        """The usable-sample mask from its first to its last valid sample."""
        if self.mask_runs is None:
            return np.ones(self.n_samples, dtype=bool)
        return _mask_from_runs(self.mask_runs)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (schema ``navhealth.acf/1``)."""
        return {
            "schema": SCHEMA,
            "dt_s": float(self.dt_s),
            "lags": int(self.lags),
            "r": [float(v) for v in self.r],
            "counts": [int(v) for v in self.counts],
            "T_s": float(self.T_s),
            "smoothing_var": float(self.smoothing_var),
            "mask_runs": None if self.mask_runs is None else [int(v) for v in self.mask_runs],
            "smoothing_error_tau_s": None
            if self.smoothing_error_tau_s is None
            else float(self.smoothing_error_tau_s),
            "smoothing_acf": None
            if self.smoothing_acf is None
            else [float(v) for v in self.smoothing_acf],
            "skip_lags_s": float(self.skip_lags_s),
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> AcfEstimate:
        """Inverse of :meth:`to_json`; raises ``ValueError`` on a malformed dict."""
        if d.get("schema", SCHEMA) != SCHEMA:
            raise ValueError(f"ACF estimate: schema must be {SCHEMA!r}, got {d.get('schema')!r}")
        try:
            r = np.asarray(d["r"], dtype=float)
            counts = np.asarray(d["counts"], dtype=np.int64)
            lags = int(d["lags"])
            runs = d.get("mask_runs")
            tau_e = d.get("smoothing_error_tau_s")
            sacf = d.get("smoothing_acf")
            est = cls(
                dt_s=float(d["dt_s"]),
                lags=lags,
                r=r,
                counts=counts,
                T_s=float(d["T_s"]),
                smoothing_var=float(d.get("smoothing_var", 0.0)),
                mask_runs=None if runs is None else tuple(int(v) for v in runs),
                smoothing_error_tau_s=None if tau_e is None else float(tau_e),
                smoothing_acf=None if sacf is None else np.asarray(sacf, dtype=float),
                skip_lags_s=float(d.get("skip_lags_s", 0.0)),
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"ACF estimate: missing or malformed field ({exc})") from None
        if r.shape != (lags + 1,) or counts.shape != (lags + 1,):
            raise ValueError(f"ACF estimate: r and counts need {lags + 1} entries")
        if est.smoothing_acf is not None and (
            est.smoothing_acf.shape != (lags + 1,) or not np.all(np.isfinite(est.smoothing_acf))
        ):
            raise ValueError(f"ACF estimate: smoothing_acf needs {lags + 1} finite entries")
        if not est.dt_s > 0 or np.any(counts < 0) or not est.skip_lags_s >= 0:
            raise ValueError("ACF estimate: need dt_s > 0, counts >= 0 and skip_lags_s >= 0")
        return est


def _mask_runs(w: NDArray[np.bool_]) -> tuple[int, ...] | None:
    """Run lengths (valid, gap, valid, ...) of ``w`` trimmed to its valid span; None if gapless."""
    idx = np.flatnonzero(w)
    if idx.size == 0:
        return None
    core = w[idx[0] : idx[-1] + 1]
    if core.all():
        return None
    edges = np.flatnonzero(np.diff(core.astype(np.int8))) + 1
    bounds = np.concatenate(([0], edges, [core.size]))
    return tuple(int(v) for v in np.diff(bounds))


def _mask_from_runs(runs: tuple[int, ...]) -> NDArray[np.bool_]:
    vals = np.arange(len(runs)) % 2 == 0  # runs alternate valid, gap, valid, ...
    return np.repeat(vals, runs)


def _acf_rows(
    Y: NDArray[np.floating], w: NDArray[np.bool_], max_lag: int, nfft: int | None = None
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Unbiased masked ACF of each row of Y (N, M) with a common mask w (M,); lags 0..max_lag.

    Private, trusted inputs. Y may be longer than w (already padded to ``nfft``, M + max_lag
    or more): its samples beyond w are ignored. Y's dtype (float32 or 64) is kept for the FFT.
    """
    M = w.size
    if nfft is None:
        nfft = sp_fft.next_fast_len(M + max_lag, real=True)
    wf = np.zeros(nfft, dtype=Y.dtype)
    wf[:M] = w
    Fy = sp_fft.rfft(Y * wf if Y.shape[-1] == nfft else Y[..., :M] * wf[:M], n=nfft, axis=-1)
    S = sp_fft.irfft(Fy.real**2 + Fy.imag**2, n=nfft, axis=-1)[..., : max_lag + 1]
    S = S.astype(np.float64)
    Fw = sp_fft.rfft(wf.astype(np.float64), n=nfft)
    counts = np.rint(sp_fft.irfft(Fw.real**2 + Fw.imag**2, n=nfft)[: max_lag + 1])
    counts = counts.astype(np.int64)  # sum_l w_l w_{l+m}, exact integers after rounding
    r = S / np.maximum(counts, 1)  # R_m = sum w y w y / counts_m
    r[..., counts == 0] = 0.0
    return r, counts


def sample_acf(
    y: ArrayLike,
    dt_s: float,
    *,
    mask: ArrayLike | None = None,
    max_lag: int | None = None,
    smoothing_var: float | ArrayLike = 0.0,
) -> AcfEstimate:
    """Unbiased sample autocorrelation (no mean removal) of a record with gaps.

    Parameters
    ----------
    y : array_like, shape (M,)
        Smoothed estimates of one Gauss-Markov error on a uniform grid.
    dt_s : float
        Sample interval, s (> 0).
    mask : array_like of bool, shape (M,), optional
        Usable samples (observable, not failed). Products are formed only between two usable
        samples. Default: all usable.
    max_lag : int, optional
        Highest lag kept. Default ``max(5, M_valid // 10)`` (the fit's cap ``L <= M/10``),
        never more than the record span minus one.
    smoothing_var : float or array_like, shape (M,)
        Smoothed variance P_{kk|E}; an array is averaged over the usable samples.

    Returns
    -------
    AcfEstimate
        With ``counts[0] == 0`` and ``T_s == 0`` when no sample is usable.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 1:
        raise ValueError(f"y must be one-dimensional, got shape {y.shape}")
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be positive and finite, got {dt_s}")
    w = np.ones(y.shape, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if w.shape != y.shape:
        raise ValueError(f"mask shape {w.shape} does not match y {y.shape}")
    if not np.all(np.isfinite(y[w])):
        raise ValueError("y has non-finite values at usable samples; mask them out")
    sv_arr = np.asarray(smoothing_var, dtype=float)
    if sv_arr.ndim == 0:
        sv = float(sv_arr)
    elif sv_arr.shape == y.shape:
        sv = float(np.mean(sv_arr[w])) if w.any() else 0.0
    else:
        raise ValueError(f"smoothing_var must be a scalar or shaped like y {y.shape}")
    if not (np.isfinite(sv) and sv >= 0):
        raise ValueError(f"smoothing_var must be finite and >= 0, got {sv}")

    idx = np.flatnonzero(w)
    if idx.size == 0:
        return AcfEstimate(float(dt_s), 0, np.zeros(1), np.zeros(1, np.int64), 0.0, sv, None)
    yc, wc = y[idx[0] : idx[-1] + 1], w[idx[0] : idx[-1] + 1]
    n_valid = int(idx.size)
    span = yc.size
    lag = max(5, n_valid // 10) if max_lag is None else int(max_lag)
    if lag < 0:
        raise ValueError(f"max_lag must be >= 0, got {max_lag}")
    lag = min(lag, span - 1)
    r, counts = _acf_rows(np.where(wc, yc, 0.0)[None, :], wc, lag)
    return AcfEstimate(
        dt_s=float(dt_s),
        lags=lag,
        r=r[0],
        counts=counts,
        T_s=n_valid * float(dt_s),
        smoothing_var=sv,
        mask_runs=_mask_runs(wc),
    )


def observable_mask(
    P_kk: ArrayLike, sigma_prior: float, *, failed: ArrayLike | None = None, ratio: float = 0.25
) -> NDArray[np.bool_]:
    """Usable samples for identification: ``P_kk|E <= ratio * sigma_prior^2`` and not failed.

    Parameters
    ----------
    P_kk : array_like, shape (M,)
        Smoothed variance of the error state.
    sigma_prior : float
        A-priori steady-state sigma of the state (> 0).
    failed : array_like of bool, shape (M,), optional
        Epochs diagnosed as failed (excluded).
    ratio : float
        Observability threshold on P / sigma^2 (ALGORITHMS section 6.2 step 1: 0.25).
    """
    P = np.asarray(P_kk, dtype=float)
    if not sigma_prior > 0:
        raise ValueError(f"sigma_prior must be > 0, got {sigma_prior}")
    ok = np.isfinite(P) & (P <= ratio * sigma_prior**2)
    if failed is not None:
        f = np.asarray(failed, dtype=bool)
        if f.shape != P.shape:
            raise ValueError(f"failed shape {f.shape} does not match P_kk {P.shape}")
        ok &= ~f
    return ok
