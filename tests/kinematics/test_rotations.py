"""Rotations: round trips, known rotations, composition, small-angle series."""

import numpy as np
import pytest

from navhealth.kinematics import rotations as r

DEG = np.pi / 180.0


def _random_quats(n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    return r.quat_normalize(q)


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_skew_is_cross_product():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 3))
    np.testing.assert_allclose(r.skew(a) @ b, np.cross(a, b), rtol=1e-15)
    np.testing.assert_allclose(r.skew(a), -r.skew(a).T)


def test_quat_dcm_round_trip_and_orthonormality():
    q = _random_quats(200)
    C = r.quat_to_dcm(q)
    eye = np.broadcast_to(np.eye(3), C.shape)
    np.testing.assert_allclose(C @ np.swapaxes(C, -1, -2), eye, atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-14)
    np.testing.assert_allclose(r.dcm_to_quat(C), q, atol=1e-14)


def test_quat_dcm_matches_sandwich_product():
    q = _random_quats(20, seed=2)
    v = np.random.default_rng(3).normal(size=(20, 3))
    vq = np.concatenate([np.zeros((20, 1)), v], axis=1)
    rot = r.quat_multiply(r.quat_multiply(q, vq), r.quat_conjugate(q))[:, 1:]
    np.testing.assert_allclose(np.einsum("kij,kj->ki", r.quat_to_dcm(q), v), rot, atol=1e-14)


def test_euler_round_trip_and_closed_forms():
    rng = np.random.default_rng(4)
    roll = rng.uniform(-np.pi, np.pi, 300)
    pitch = rng.uniform(-0.49 * np.pi, 0.49 * np.pi, 300)
    heading = rng.uniform(-np.pi, np.pi, 300)
    C = r.euler_to_dcm(roll, pitch, heading)
    expected = np.array(
        [_rz(y) @ _ry(p) @ _rx(x) for x, p, y in zip(roll, pitch, heading, strict=True)]
    )
    np.testing.assert_allclose(C, expected, atol=1e-15)
    np.testing.assert_allclose(r.dcm_to_euler(C), np.stack([roll, pitch, heading], -1), atol=1e-12)
    q = r.euler_to_quat(roll, pitch, heading)
    np.testing.assert_allclose(r.quat_to_dcm(q), C, atol=1e-14)
    np.testing.assert_allclose(r.quat_to_euler(q), np.stack([roll, pitch, heading], -1), atol=1e-12)


def test_known_90_degree_rotations():
    # heading 90 deg: body x (forward) points east, body y (right) points south
    C = r.euler_to_dcm(0.0, 0.0, 90 * DEG)
    np.testing.assert_allclose(C @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(C @ [0, 1, 0], [-1, 0, 0], atol=1e-15)
    # pitch 90 deg (nose up): forward points up (-down)
    C = r.euler_to_dcm(0.0, 90 * DEG, 0.0)
    np.testing.assert_allclose(C @ [1, 0, 0], [0, 0, -1], atol=1e-15)
    # roll 90 deg (right wing down): right wing points down
    C = r.euler_to_dcm(90 * DEG, 0.0, 0.0)
    np.testing.assert_allclose(C @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    # rotation vector pi/2 about z is the heading-90 quaternion [cos 45, 0, 0, sin 45]
    q = r.rotvec_to_quat([0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15)
    np.testing.assert_allclose(q, r.euler_to_quat(0.0, 0.0, 90 * DEG), atol=1e-15)


def test_rotvec_round_trip_and_small_angle_series():
    rng = np.random.default_rng(5)
    axis = rng.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0, np.pi * 0.999, (100, 1))
    phi = axis * angle
    np.testing.assert_allclose(r.quat_to_rotvec(r.rotvec_to_quat(phi)), phi, atol=1e-12)
    # tiny angles: q ~ [1 - a^2/8, phi/2]; exact through the series branch
    for a in (1e-9, 1e-12, 0.0):
        p = np.array([a, -2 * a, 0.5 * a])
        q = r.rotvec_to_quat(p)
        np.testing.assert_allclose(q[1:], 0.5 * p, rtol=1e-15, atol=1e-300)
        assert q[0] == pytest.approx(1.0, abs=1e-16)
        np.testing.assert_allclose(r.quat_to_rotvec(q), p, rtol=1e-9, atol=1e-300)
    # exp(phi) DCM vs the first-order form I + [phi x] for a 1e-5 rad rotation
    p = np.array([1e-5, -3e-6, 2e-6])
    C = r.quat_to_dcm(r.rotvec_to_quat(p))
    np.testing.assert_allclose(C, np.eye(3) + r.skew(p), atol=1e-10)


def test_composition_and_attitude_error():
    q1, q2 = _random_quats(2, seed=6)
    C12 = r.quat_to_dcm(r.quat_multiply(q1, q2))
    np.testing.assert_allclose(C12, r.quat_to_dcm(q1) @ r.quat_to_dcm(q2), atol=1e-14)
    # composing rotations about one axis adds their angles
    a, b = 0.3, -1.1
    qa = r.rotvec_to_quat([0, a, 0])
    qb = r.rotvec_to_quat([0, b, 0])
    np.testing.assert_allclose(r.quat_to_rotvec(r.quat_multiply(qa, qb)), [0, a + b, 0], atol=1e-15)
    # the error between q and q * exp(d) is |d|
    d = np.array([2e-6, -1e-6, 3e-6])
    q_err = r.quat_multiply(q1, r.rotvec_to_quat(d))
    assert r.attitude_error_rad(q_err, q1) == pytest.approx(np.linalg.norm(d), rel=1e-6)
    # q and -q are the same attitude
    assert r.attitude_error_rad(-q1, q1) < 1e-15
    np.testing.assert_allclose(r.quat_normalize(-q1), q1)
