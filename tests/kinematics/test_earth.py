"""WGS-84 earth model against numbers typed from the standard (NIMA TR8350.2, 3rd ed.).

The literals below are copied from the standard (or, where marked, computed here from its
published defining/derived constants with a formula written out in this file), never from
``navhealth.kinematics.earth``.
"""

import numpy as np
import pytest

from navhealth.kinematics import _kernels, earth

DEG = np.pi / 180.0

# TR8350.2 Table 3.1 / 3.3 / 3.4
A_PUB = 6378137.0  # semi-major axis a [m]
INV_F_PUB = 298.257223563  # 1/f
OMEGA_PUB = 7292115.0e-11  # earth angular velocity [rad/s]
GM_PUB = 3986004.418e8  # [m^3/s^2]
B_PUB = 6356752.3142  # semi-minor axis b [m]
E2_PUB = 6.69437999014e-3  # first eccentricity squared
C_POLAR_PUB = 6399593.6258  # polar radius of curvature a^2/b [m]
GAMMA_E_PUB = 9.7803253359  # normal gravity at the equator [m/s^2]
GAMMA_P_PUB = 9.8321849378  # normal gravity at the poles [m/s^2]
K_PUB = 0.00193185265241  # Somigliana's constant k
M_PUB = 0.00344978650684  # m = omega^2 a^2 b / GM


def test_constants_match_the_standard():
    assert earth.A == A_PUB
    assert 1.0 / earth.F == pytest.approx(INV_F_PUB, rel=1e-15)
    assert earth.OMEGA_IE == OMEGA_PUB
    assert earth.GM == GM_PUB
    assert earth.B == pytest.approx(B_PUB, abs=1e-4)
    assert earth.E2 == pytest.approx(E2_PUB, rel=1e-11)
    # k derived from the rounded gamma_e, gamma_p differs from the tabulated k by 3e-9 relative
    # (3e-11 m/s^2 of gravity)
    assert earth.K_SOMIGLIANA == pytest.approx(K_PUB, rel=1e-8)
    assert earth.M_RATIO == pytest.approx(M_PUB, rel=1e-11)


@pytest.mark.parametrize(
    ("lat_deg", "R_M", "R_N"),
    [
        # meridian radius at the equator a (1 - e^2) = b^2 / a; prime vertical at the equator a
        (0.0, 6335439.3273, 6378137.0),
        # tabulated values at 45 deg
        (45.0, 6367381.8156, 6388838.2901),
        # at the pole both equal the polar radius of curvature c = a^2 / b
        (90.0, C_POLAR_PUB, C_POLAR_PUB),
    ],
)
def test_radii_published(lat_deg, R_M, R_N):
    got_M, got_N = earth.radii(lat_deg * DEG)
    assert got_M == pytest.approx(R_M, abs=2e-3)
    assert got_N == pytest.approx(R_N, abs=2e-3)


def _somigliana_published(lat):
    """Closed-form Somigliana with the constants typed from TR8350.2 (eq. 4-1)."""
    s2 = np.sin(lat) ** 2
    return GAMMA_E_PUB * (1.0 + K_PUB * s2) / np.sqrt(1.0 - E2_PUB * s2)


@pytest.mark.parametrize(
    ("lat_deg", "gamma"),
    [
        (0.0, GAMMA_E_PUB),
        # 45 deg: not tabulated in the standard; Somigliana with the published k, e^2, gamma_e
        # (= 9.80619777 m/s^2, cf. 9.806200 from the 1980 series with the GRS-80 gamma_e)
        (45.0, _somigliana_published(45.0 * DEG)),
        (90.0, GAMMA_P_PUB),
    ],
)
def test_normal_gravity_on_the_ellipsoid(lat_deg, gamma):
    assert earth.normal_gravity(lat_deg * DEG, 0.0) == pytest.approx(gamma, rel=1e-10)
    if lat_deg == 45.0:
        assert gamma == pytest.approx(9.8061978, abs=1e-7)


def test_normal_gravity_height_terms():
    lat = np.array([0.0, 30.0, 45.0, 60.0, 90.0]) * DEG
    g0 = earth.normal_gravity(lat, 0.0)
    # free-air gradient d gamma / dh at the surface: about -0.3086 mGal/m = -3.086e-6 s^-2
    # (varies from -3.0877e-6 at the equator to -3.0832e-6 at the poles)
    grad = (earth.normal_gravity(lat, 1.0) - earth.normal_gravity(lat, -1.0)) / 2.0
    np.testing.assert_allclose(grad, -3.086e-6, rtol=1.5e-3)
    assert grad[0] < grad[-1]  # the gradient is steeper at the equator
    # second-order coefficient: gamma(h) + gamma(-h) - 2 gamma(0) = 6 gamma_0 h^2 / a^2
    h = 10_000.0
    curv = earth.normal_gravity(lat, h) + earth.normal_gravity(lat, -h) - 2.0 * g0
    np.testing.assert_allclose(curv, 6.0 * g0 * h**2 / A_PUB**2, rtol=1e-6)
    # gravity vector points down
    gn = earth.gravity_n(lat, 1000.0)
    np.testing.assert_array_equal(gn[:, :2], 0.0)
    np.testing.assert_allclose(gn[:, 2], earth.normal_gravity(lat, 1000.0))


def test_earth_and_transport_rate():
    lat = 50.0 * DEG
    w = earth.earth_rate_n(lat)
    np.testing.assert_allclose(w, OMEGA_PUB * np.array([np.cos(lat), 0.0, -np.sin(lat)]))
    assert np.linalg.norm(w) == pytest.approx(7.292115e-5, rel=1e-15)
    # flying north at 200 m/s turns the NED frame about -east at v / (R_M + h)
    R_M, R_N = earth.radii(lat)
    h = 1000.0
    np.testing.assert_allclose(
        earth.transport_rate_n(lat, h, [200.0, 0.0, 0.0]), [0.0, -200.0 / (R_M + h), 0.0]
    )
    # flying east: about north at v / (R_N + h) and about up at v tan(lat) / (R_N + h)
    r = 100.0 / (R_N + h)
    np.testing.assert_allclose(
        earth.transport_rate_n(lat, h, [0.0, 100.0, 0.0]), [r, 0.0, -r * np.tan(lat)]
    )
    np.testing.assert_allclose(
        earth.position_rate(lat, h, [200.0, 100.0, -5.0]),
        [200.0 / (R_M + h), 100.0 / ((R_N + h) * np.cos(lat)), 5.0],
    )


def test_ned_offset_small_displacement():
    lat0, lon0, h0 = 45.0 * DEG, 10.0 * DEG, 100.0
    R_M, R_N = earth.radii(lat0)
    d = earth.ned_offset_m(lat0 + 10.0 / (R_M + h0), lon0, h0 - 3.0, lat0, lon0, h0)
    np.testing.assert_allclose(d, [10.0, 0.0, 3.0], atol=1e-9)


def test_numba_twins_match_earth_py():
    lat = np.linspace(-89.0, 89.0, 37) * DEG
    for h in (-400.0, 0.0, 12_000.0):
        for la in lat:
            R_M, R_N = earth.radii(la)
            got = _kernels.radii_nb(la)
            assert got[0] == pytest.approx(R_M, rel=1e-14)
            assert got[1] == pytest.approx(R_N, rel=1e-14)
            assert _kernels.normal_gravity_nb(la, h) == pytest.approx(
                earth.normal_gravity(la, h), rel=1e-14
            )
            v_n = np.array([120.0, -80.0, 3.0])
            out = np.empty(9)
            _kernels.earth_terms_nb(la, h, v_n, out)
            np.testing.assert_allclose(out[:2], [R_M, R_N], rtol=1e-14)
            assert out[2] == pytest.approx(earth.normal_gravity(la, h), rel=1e-14)
            np.testing.assert_allclose(out[3:6], earth.earth_rate_n(la), rtol=1e-14, atol=1e-20)
            np.testing.assert_allclose(
                out[6:9], earth.transport_rate_n(la, h, v_n), rtol=1e-13, atol=1e-20
            )
