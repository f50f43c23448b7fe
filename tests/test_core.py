"""The conventions of gcs.core, each pinned once: wind direction, ENU/NED twins, heading,
the ECEF -> ENU rotation."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs.core.frames import (
    enu_from_ned,
    enu_from_ned_f,
    heading_from_enu,
    ned_from_enu,
    ned_from_enu_f,
    wrap_pi,
)
from gcs.core.geodesy import R_enu_ecef
from gcs.core.wind import Wind, ground_speed_along_m_s

finite = st.floats(-1e3, 1e3, allow_nan=False)


@pytest.mark.parametrize(
    ("from_deg", "enu"),
    [
        (0.0, (0.0, -5.0, 0.0)),  # from the north: the air moves south
        (90.0, (-5.0, 0.0, 0.0)),  # from the east: moves west
        (180.0, (0.0, 5.0, 0.0)),
        (270.0, (5.0, 0.0, 0.0)),
    ],
)
def test_wind_from_is_where_the_air_comes_from(from_deg: float, enu: tuple) -> None:
    np.testing.assert_allclose(Wind(5.0, from_deg).enu_m_s, enu, atol=1e-12)
    back = Wind.from_enu(np.array(enu))
    assert back.speed_m_s == pytest.approx(5.0)
    assert math.isclose(back.from_deg % 360.0, from_deg, abs_tol=1e-9)


@given(st.floats(0.0, 30.0), st.floats(0.0, 359.999))
def test_wind_round_trip(speed: float, from_deg: float) -> None:
    back = Wind.from_enu(Wind(speed, from_deg).enu_m_s)
    assert back.speed_m_s == pytest.approx(speed, abs=1e-9)
    if speed > 1e-6:
        assert abs(wrap_pi(math.radians(back.from_deg - from_deg))) < 1e-6
    assert 0.0 <= back.from_deg < 360.0


@given(
    heading_deg=st.floats(0.0, 360.0),
    climb_deg=st.floats(-10.0, 10.0),
    wind_m_s=st.floats(0.0, 30.0),
    wind_from_deg=st.floats(0.0, 360.0),
)
def test_a_crab_holds_the_track_at_the_airspeed(
    heading_deg: float, climb_deg: float, wind_m_s: float, wind_from_deg: float
) -> None:
    """The ground speed along a track of an aircraft at 14 m/s crabbed into the wind: its
    air velocity is 14 m/s, and there is one whenever the wind is below the airspeed."""
    h, c = math.radians(heading_deg), math.radians(climb_deg)
    tangent = np.array([math.sin(h) * math.cos(c), math.cos(h) * math.cos(c), math.sin(c)])
    wind = Wind(wind_m_s, wind_from_deg).enu_m_s
    v_track = ground_speed_along_m_s(tangent, 14.0, wind)
    if wind_m_s < 14.0 - 1e-9:
        assert v_track is not None and v_track > 0.0
    if v_track is not None:
        assert np.linalg.norm(v_track * tangent - wind) == pytest.approx(14.0, rel=1e-9)
        # Downwind the ground speed is cruise + wind, upwind cruise - wind.
        assert 14.0 - wind_m_s - 1e-9 <= v_track <= 14.0 + wind_m_s + 1e-9


def test_no_crab_holds_a_track_into_a_wind_stronger_than_the_airspeed() -> None:
    north = np.array([0.0, 1.0, 0.0])
    assert ground_speed_along_m_s(north, 14.0, Wind(20.0, 0.0).enu_m_s) is None  # headwind
    assert ground_speed_along_m_s(north, 14.0, Wind(20.0, 90.0).enu_m_s) is None  # across
    assert ground_speed_along_m_s(north, 14.0, Wind(20.0, 180.0).enu_m_s) == pytest.approx(34.0)


def test_calm_wind_has_no_direction() -> None:
    assert Wind.from_enu(np.zeros(3)) == Wind(0.0, 0.0)


@given(finite, finite, finite)
def test_scalar_frame_twins_match_the_vector_forms(a: float, b: float, c: float) -> None:
    v = np.array([a, b, c])
    assert enu_from_ned_f(a, b, c) == tuple(enu_from_ned(v))
    assert ned_from_enu_f(a, b, c) == tuple(ned_from_enu(v))
    assert ned_from_enu_f(*enu_from_ned_f(a, b, c)) == (a, b, c)


@pytest.mark.parametrize(
    ("east", "north", "heading_deg"),
    [(0.0, 1.0, 0.0), (1.0, 0.0, 90.0), (0.0, -1.0, 180.0), (-1.0, 0.0, -90.0)],
)
def test_heading_is_clockwise_from_north(east: float, north: float, heading_deg: float) -> None:
    assert math.degrees(heading_from_enu(east, north)) == pytest.approx(heading_deg)


@pytest.mark.parametrize(("lat", "lon"), [(40.592, -73.999), (-33.9, 151.2), (78.2, 15.6)])
def test_enu_rotation_matches_pymap3d(lat: float, lon: float) -> None:
    R = np.array(R_enu_ecef(lat, lon))
    d_ecef = np.array([123.0, -456.0, 789.0])
    expected = pymap3d.ecef2enuv(*d_ecef, lat, lon, deg=True)
    np.testing.assert_allclose(R @ d_ecef, expected, atol=1e-9)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
