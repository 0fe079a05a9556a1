"""Rotations: quaternions, direction cosine matrices, Euler angles, rotation vectors.

Conventions
-----------
* Quaternions are Hamilton, scalar first, ``q = [q0, q1, q2, q3]``, unit norm.
* ``q_nb`` / ``C_nb`` rotate a vector from body (FRD) to navigation (NED) coordinates:
  ``v_n = C_nb @ v_b``.
* Euler angles are aerospace ZYX: ``C_nb = Rz(heading) @ Ry(pitch) @ Rx(roll)``, roll about x
  (right wing down positive), pitch about y (nose up positive), heading about z from north
  towards east. Radians everywhere.
* A rotation vector ``phi`` (axis times angle) maps to ``exp([phi x])``.

Functions accept a single rotation or a stack on axis 0 (``(..., 4)``, ``(..., 3, 3)``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def skew(v: ArrayLike) -> FloatArray:
    """Cross-product matrix ``[v x]``: ``skew(a) @ b == cross(a, b)``; shape ``(..., 3, 3)``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def quat_multiply(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Hamilton product ``p * q`` (apply ``q`` first, then ``p``, for frame rotations)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    p0, p1, p2, p3 = np.moveaxis(p, -1, 0)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
            p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0,
        ],
        axis=-1,
    )


def quat_conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate (the inverse of a unit quaternion)."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def quat_normalize(q: ArrayLike) -> FloatArray:
    """Scale to unit norm with a non-negative scalar part."""
    a = np.asarray(q, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    return np.where(a[..., :1] < 0.0, -a, a)


def rotvec_to_quat(phi: ArrayLike) -> FloatArray:
    """Quaternion of the rotation vector ``phi`` (series form near zero angle)."""
    phi = np.asarray(phi, dtype=float)
    a = np.linalg.norm(phi, axis=-1, keepdims=True)
    half = 0.5 * a
    # sin(a/2)/a -> 1/2 - a^2/48 as a -> 0; avoid 0/0.
    small = a < 1e-8
    k = np.where(small, 0.5 - a**2 / 48.0, np.sin(half) / np.where(small, 1.0, a))
    return np.concatenate([np.cos(half), k * phi], axis=-1)


def quat_to_rotvec(q: ArrayLike) -> FloatArray:
    """Rotation vector of a unit quaternion, angle in [0, pi]."""
    q = quat_normalize(q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    small = s < 1e-12
    k = np.where(small, 2.0, angle / np.where(small, 1.0, s))
    return k * q[..., 1:]


def quat_to_dcm(q: ArrayLike) -> FloatArray:
    """DCM ``C`` of a unit quaternion, such that ``C @ v`` equals ``q * v * conj(q)``."""
    q = np.asarray(q, dtype=float)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    C = np.empty(q.shape[:-1] + (3, 3))
    C[..., 0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    C[..., 0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    C[..., 0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    C[..., 1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    C[..., 1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    C[..., 1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    C[..., 2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    C[..., 2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    C[..., 2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    return C


def dcm_to_quat(C: ArrayLike) -> FloatArray:
    """Unit quaternion (scalar part >= 0) of a rotation matrix; Shepperd's stable branch choice."""
    C = np.asarray(C, dtype=float)
    flat = C.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, M in enumerate(flat):
        tr = M[0, 0] + M[1, 1] + M[2, 2]
        cand = np.array([tr, M[0, 0], M[1, 1], M[2, 2]])
        k = int(np.argmax(cand))
        if k == 0:
            s = 2.0 * np.sqrt(1.0 + tr)
            q = [
                0.25 * s,
                (M[2, 1] - M[1, 2]) / s,
                (M[0, 2] - M[2, 0]) / s,
                (M[1, 0] - M[0, 1]) / s,
            ]
        elif k == 1:
            s = 2.0 * np.sqrt(1.0 + 2.0 * M[0, 0] - tr)
            q = [
                (M[2, 1] - M[1, 2]) / s,
                0.25 * s,
                (M[0, 1] + M[1, 0]) / s,
                (M[0, 2] + M[2, 0]) / s,
            ]
        elif k == 2:
            s = 2.0 * np.sqrt(1.0 + 2.0 * M[1, 1] - tr)
            q = [
                (M[0, 2] - M[2, 0]) / s,
                (M[0, 1] + M[1, 0]) / s,
                0.25 * s,
                (M[1, 2] + M[2, 1]) / s,
            ]
        else:
            s = 2.0 * np.sqrt(1.0 + 2.0 * M[2, 2] - tr)
            q = [
                (M[1, 0] - M[0, 1]) / s,
                (M[0, 2] + M[2, 0]) / s,
                (M[1, 2] + M[2, 1]) / s,
                0.25 * s,
            ]
        out[i] = q
    return quat_normalize(out.reshape(C.shape[:-2] + (4,)))


def euler_to_dcm(roll: ArrayLike, pitch: ArrayLike, heading: ArrayLike) -> FloatArray:
    """``C_nb = Rz(heading) Ry(pitch) Rx(roll)`` (ZYX aerospace sequence)."""
    r, p, y = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (roll, pitch, heading)))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    C = np.empty(r.shape + (3, 3))
    C[..., 0, 0] = cp * cy
    C[..., 0, 1] = sr * sp * cy - cr * sy
    C[..., 0, 2] = cr * sp * cy + sr * sy
    C[..., 1, 0] = cp * sy
    C[..., 1, 1] = sr * sp * sy + cr * cy
    C[..., 1, 2] = cr * sp * sy - sr * cy
    C[..., 2, 0] = -sp
    C[..., 2, 1] = sr * cp
    C[..., 2, 2] = cr * cp
    return C


def dcm_to_euler(C: ArrayLike) -> FloatArray:
    """Roll, pitch, heading ``(..., 3)`` of ``C_nb``; heading in (-pi, pi]."""
    C = np.asarray(C, dtype=float)
    roll = np.arctan2(C[..., 2, 1], C[..., 2, 2])
    pitch = -np.arcsin(np.clip(C[..., 2, 0], -1.0, 1.0))
    heading = np.arctan2(C[..., 1, 0], C[..., 0, 0])
    return np.stack([roll, pitch, heading], axis=-1)


def euler_to_quat(roll: ArrayLike, pitch: ArrayLike, heading: ArrayLike) -> FloatArray:
    """Quaternion ``q_nb`` of ZYX Euler angles (closed form, scalar part >= 0)."""
    r, p, y = (0.5 * np.asarray(a, dtype=float) for a in (roll, pitch, heading))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    q = np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
    return quat_normalize(q)


def quat_to_euler(q: ArrayLike) -> FloatArray:
    """Roll, pitch, heading ``(..., 3)`` of ``q_nb``."""
    return dcm_to_euler(quat_to_dcm(q))


def attitude_error_rad(q_est: ArrayLike, q_true: ArrayLike) -> FloatArray:
    """Rotation angle [rad] between two attitudes: ``|rotvec(q_est * conj(q_true))|``."""
    dq = quat_multiply(q_est, quat_conjugate(q_true))
    return np.linalg.norm(quat_to_rotvec(dq), axis=-1)
