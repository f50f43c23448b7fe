"""Geodetic <-> local ENU conversions on the WGS-84 ellipsoid (DESIGN 2).

The world frame W is local East-North-Up in metres with its origin at the mission home
(latitude, longitude, altitude above mean sea level). The conversions are pymap3d's exact
ellipsoidal ones, never a flat-earth shortcut, so that a mission a few kilometres wide
keeps centimetre accuracy.

Altitudes here are heights above the WGS-84 ellipsoid, written ``alt_amsl_m`` because
home and every mission item use the same vertical datum: the geoid offset is common to
both and cancels in the local frame over mission distances.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import pymap3d

__all__ = [
    "GeodeticOrigin",
    "R_enu_ecef",
    "enu_from_geodetic",
    "geodetic_from_enu",
    "ground_drop_m",
]

ArrayLike = float | np.ndarray


class GeodeticOrigin(Protocol):
    """Anything with a geodetic position, e.g. :class:`gcs.mission.Home`."""

    @property
    def latitude_deg(self) -> float: ...

    @property
    def longitude_deg(self) -> float: ...

    @property
    def altitude_amsl_m(self) -> float: ...


def R_enu_ecef(
    latitude_deg: float, longitude_deg: float
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """Rotation from ECEF to local ENU at a geodetic point, as rows of plain floats.

    Its rows are the east, north and up unit vectors written in ECEF: ``v_enu = R @
    v_ecef``. For a simulator that converts every step, a precomputed rotation beside
    pymap3d's per-call conversions (~30 us each).
    """
    sl, cl = math.sin(math.radians(latitude_deg)), math.cos(math.radians(latitude_deg))
    so, co = math.sin(math.radians(longitude_deg)), math.cos(math.radians(longitude_deg))
    return (
        (-so, co, 0.0),
        (-sl * co, -sl * so, cl),
        (cl * co, cl * so, sl),
    )


def _as_output(value: np.ndarray) -> float | np.ndarray:
    """Scalars in, Python floats out; arrays in, arrays out."""
    array = np.asarray(value, dtype=float)
    return float(array) if array.ndim == 0 else array


def enu_from_geodetic(
    home: GeodeticOrigin,
    lat_deg: ArrayLike,
    lon_deg: ArrayLike,
    alt_amsl_m: ArrayLike,
) -> tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    """East, north and up in metres of geodetic point(s) relative to ``home``.

    Vectorised: the three inputs broadcast against each other like numpy arrays.
    """
    e, n, u = pymap3d.geodetic2enu(
        np.asarray(lat_deg, dtype=float),
        np.asarray(lon_deg, dtype=float),
        np.asarray(alt_amsl_m, dtype=float),
        home.latitude_deg,
        home.longitude_deg,
        home.altitude_amsl_m,
        deg=True,
    )
    return _as_output(e), _as_output(n), _as_output(u)


def geodetic_from_enu(
    home: GeodeticOrigin,
    e_m: ArrayLike,
    n_m: ArrayLike,
    u_m: ArrayLike,
) -> tuple[float | np.ndarray, float | np.ndarray, float | np.ndarray]:
    """Latitude (deg), longitude (deg) and altitude AMSL (m) of local ENU point(s).

    The inverse of :func:`enu_from_geodetic`; vectorised the same way.
    """
    lat, lon, alt = pymap3d.enu2geodetic(
        np.asarray(e_m, dtype=float),
        np.asarray(n_m, dtype=float),
        np.asarray(u_m, dtype=float),
        home.latitude_deg,
        home.longitude_deg,
        home.altitude_amsl_m,
        deg=True,
    )
    return _as_output(lat), _as_output(lon), _as_output(alt)


#: WGS-84 semi-major axis (m) and first eccentricity squared.
_WGS84_A_M = 6_378_137.0
_WGS84_E2 = 6.69437999014e-3


def ground_drop_m(latitude_deg: float) -> tuple[float, float]:
    """Coefficients ``(c_e, c_n)`` (1/m) of how far the ellipsoid falls below the ENU
    plane at a point ``e`` east and ``n`` north of an origin at this latitude:
    ``c_e e^2 + c_n n^2`` metres, ``1 / (2 N)`` and ``1 / (2 M)`` with ``N`` and ``M``
    the prime-vertical and meridian radii of curvature there.

    A simulator whose ground is the field's altitude follows the Earth's curve with it
    every step at the cost of two products (the exact conversion costs ~30 us a call);
    within 100 km it is the exact drop to 0.2 m (785 m there), 2 mm at 5 km.
    """
    s2 = math.sin(math.radians(latitude_deg)) ** 2
    w = math.sqrt(1.0 - _WGS84_E2 * s2)
    prime_vertical_m = _WGS84_A_M / w
    meridian_m = _WGS84_A_M * (1.0 - _WGS84_E2) / w**3
    return 0.5 / prime_vertical_m, 0.5 / meridian_m
