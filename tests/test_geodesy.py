"""WGS-84 geodetic <-> local ENU (DESIGN 2): fixed cases and round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.core.geodesy import enu_from_geodetic, geodetic_from_enu
from gcs.mission import Home

# WGS-84 semi-major axis and first eccentricity squared.
A_M = 6378137.0
E2 = 6.69437999014e-3

CALVERT_VAUX = Home(40.5920, -73.9990, 3.0)
EQUATOR = Home(0.0, 0.0, 0.0)


def test_home_is_the_origin() -> None:
    e, n, u = enu_from_geodetic(CALVERT_VAUX, 40.5920, -73.9990, 3.0)
    assert (e, n, u) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def test_east_along_the_equator_is_exact_ecef_geometry() -> None:
    # On the equator at height 0, ECEF is (a cos(lon), a sin(lon), 0): east is a*sin(lon)
    # and up is a*(cos(lon) - 1), a straight chord, not an arc.
    lon_deg = 0.01
    e, n, u = enu_from_geodetic(EQUATOR, 0.0, lon_deg, 0.0)
    assert e == pytest.approx(A_M * math.sin(math.radians(lon_deg)), abs=1e-6)
    assert n == pytest.approx(0.0, abs=1e-6)
    assert u == pytest.approx(A_M * (math.cos(math.radians(lon_deg)) - 1.0), abs=1e-6)


def test_north_along_a_meridian_uses_the_ellipsoid_radius() -> None:
    # A small step north is the meridian radius of curvature times the angle, to well
    # under a millimetre for 0.001 deg (about 111 m at 40.6 N); a sphere would be 0.4 m off.
    lat0 = math.radians(CALVERT_VAUX.latitude_deg)
    meridian_radius_m = A_M * (1 - E2) / (1 - E2 * math.sin(lat0) ** 2) ** 1.5
    d_lat_deg = 0.001
    _, n, _ = enu_from_geodetic(
        CALVERT_VAUX, CALVERT_VAUX.latitude_deg + d_lat_deg, CALVERT_VAUX.longitude_deg, 3.0
    )
    assert n == pytest.approx(
        (meridian_radius_m + CALVERT_VAUX.altitude_amsl_m) * math.radians(d_lat_deg), abs=1e-3
    )
    assert n == pytest.approx(111.046, abs=1e-3)


def test_up_is_altitude_above_home_nearby() -> None:
    _, _, u = enu_from_geodetic(CALVERT_VAUX, 40.5920, -73.9990, 53.0)
    assert u == pytest.approx(50.0, abs=1e-9)


def test_scalars_give_floats_and_arrays_give_arrays() -> None:
    e, n, u = enu_from_geodetic(CALVERT_VAUX, 40.5930, -73.9980, 53.0)
    assert all(type(value) is float for value in (e, n, u))
    lat = np.array([40.5920, 40.5930, 40.5940])
    lon = np.array([-73.9990, -73.9980, -73.9970])
    e, n, u = enu_from_geodetic(CALVERT_VAUX, lat, lon, 53.0)  # altitude broadcasts
    assert isinstance(e, np.ndarray)
    assert e.shape == n.shape == u.shape == (3,)
    lat_back, lon_back, alt_back = geodetic_from_enu(CALVERT_VAUX, e, n, u)
    np.testing.assert_allclose(lat_back, lat, rtol=0, atol=1e-11)
    np.testing.assert_allclose(lon_back, lon, rtol=0, atol=1e-11)
    np.testing.assert_allclose(alt_back, 53.0, rtol=0, atol=1e-7)


def test_round_trip_on_a_grid_over_a_few_km() -> None:
    e_grid, n_grid = np.meshgrid(np.linspace(-5000, 5000, 21), np.linspace(-5000, 5000, 21))
    e = e_grid.ravel()
    n = n_grid.ravel()
    u = np.linspace(-20.0, 400.0, e.size)
    lat, lon, alt = geodetic_from_enu(CALVERT_VAUX, e, n, u)
    e2, n2, u2 = enu_from_geodetic(CALVERT_VAUX, lat, lon, alt)
    error_m = np.sqrt((e2 - e) ** 2 + (n2 - n) ** 2 + (u2 - u) ** 2)
    assert float(error_m.max()) < 1e-6


@settings(max_examples=200, deadline=None)
@given(
    home_lat=st.floats(-80.0, 80.0),
    home_lon=st.floats(-180.0, 180.0),
    home_alt=st.floats(-100.0, 3000.0),
    e=st.floats(-5000.0, 5000.0),
    n=st.floats(-5000.0, 5000.0),
    u=st.floats(-200.0, 1000.0),
)
def test_round_trip_property(
    home_lat: float, home_lon: float, home_alt: float, e: float, n: float, u: float
) -> None:
    home = Home(home_lat, home_lon, home_alt)
    lat, lon, alt = geodetic_from_enu(home, e, n, u)
    assert -90.0 <= lat <= 90.0
    e2, n2, u2 = enu_from_geodetic(home, lat, lon, alt)
    assert math.dist((e, n, u), (e2, n2, u2)) < 1e-6
