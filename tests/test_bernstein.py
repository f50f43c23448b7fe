"""Bernstein identities (paper Sec. IV-A) as properties over random curves."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.planner import bernstein

degrees = st.integers(min_value=1, max_value=12)
coords = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)


def curves(n: int, d: int = 3):
    return arrays(np.float64, (n + 1, d), elements=coords)


@st.composite
def curve_and_degree(draw, min_degree: int = 1):
    n = draw(st.integers(min_value=min_degree, max_value=12))
    return draw(curves(n)), n


@given(curve_and_degree(min_degree=1), st.floats(0.5, 20.0), st.integers(1, 4))
@settings(max_examples=60, deadline=None)
def test_derivative_matches_finite_differences(cd, duration_s, r):
    ctrl, n = cd
    if r > n:
        r = n
    u = np.linspace(0.1, 0.9, 9)
    h = 1e-4
    exact = bernstein.evaluate(ctrl, u, r, duration_s)
    below = bernstein.evaluate(ctrl, u - h, r - 1, duration_s)
    above = bernstein.evaluate(ctrl, u + h, r - 1, duration_s)
    numeric = (above - below) / (2 * h * duration_s)
    scale = 1.0 + np.abs(ctrl).max() * (n**r) / duration_s**r
    assert np.allclose(exact, numeric, atol=1e-4 * scale)


@given(curve_and_degree(), st.integers(1, 4))
@settings(max_examples=60, deadline=None)
def test_degree_elevation_keeps_the_curve(cd, times):
    ctrl, n = cd
    u = np.linspace(0.0, 1.0, 25)
    elevated = bernstein.elevate(ctrl, times)
    assert elevated.shape == (n + 1 + times, 3)
    assert np.allclose(bernstein.evaluate(elevated, u), bernstein.evaluate(ctrl, u), atol=1e-7)


@given(curve_and_degree(), st.floats(0.01, 0.99))
@settings(max_examples=60, deadline=None)
def test_split_keeps_the_curve(cd, u0):
    ctrl, _ = cd
    left, right = bernstein.split(ctrl, u0)
    u = np.linspace(0.0, 1.0, 17)
    assert np.allclose(bernstein.evaluate(left, u), bernstein.evaluate(ctrl, u0 * u), atol=1e-7)
    assert np.allclose(
        bernstein.evaluate(right, u), bernstein.evaluate(ctrl, u0 + (1 - u0) * u), atol=1e-7
    )


@given(curve_and_degree())
@settings(max_examples=60, deadline=None)
def test_convex_hull_bounds_the_curve(cd):
    ctrl, _ = cd
    lo, hi = bernstein.bounds(ctrl)
    values = bernstein.evaluate(ctrl, np.linspace(0.0, 1.0, 201))
    assert np.all(values >= lo - 1e-9) and np.all(values <= hi + 1e-9)


def test_basis_is_a_partition_of_unity():
    for n in range(0, 15):
        B = bernstein.basis(n, np.linspace(0, 1, 11))
        assert np.allclose(B.sum(axis=1), 1.0)


def test_gram_and_jerk_cost_match_quadrature():
    x, w = np.polynomial.legendre.leggauss(30)
    u, w = 0.5 * (x + 1), 0.5 * w
    for m in (2, 4, 6, 9):
        B = bernstein.basis(m, u)
        assert np.allclose(bernstein.gram(m), (B * w[:, None]).T @ B, atol=1e-12)
    rng = np.random.default_rng(3)
    for n in (7, 9, 11):
        p = rng.normal(size=n + 1)
        jerk = bernstein.evaluate(p[:, None], u, 3)[:, 0]
        assert np.isclose(p @ bernstein.jerk_cost_matrix(n) @ p, np.sum(w * jerk**2), rtol=1e-9)
