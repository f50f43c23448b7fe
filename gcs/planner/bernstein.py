"""Bernstein polynomials on the unit interval, vectorised with numpy (paper Sec. IV-A).

A curve of degree ``n`` is ``C(u) = sum_i p_i b_i^n(u)`` for ``u`` in [0, 1], with control
points ``p`` of shape ``(n + 1, d)``. A segment of duration ``T`` is evaluated at
``u = (t - t0) / T``; its r-th time derivative is the r-th ``u`` derivative over ``T**r``
(paper eq. bernstein_derivative), which is how every function here takes ``duration_s``.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb, factorial

import numpy as np


@lru_cache(maxsize=64)
def _binomials(n: int) -> np.ndarray:
    return np.array([comb(n, i) for i in range(n + 1)], dtype=float)


def basis(n: int, u: np.ndarray | float) -> np.ndarray:
    """Bernstein basis ``b_i^n(u)``, shape ``(len(u), n + 1)``."""
    u = np.atleast_1d(np.asarray(u, dtype=float))
    i = np.arange(n + 1)
    # 0**0 is 1 in numpy, which is what the basis needs at the end points.
    return _binomials(n) * u[:, None] ** i * (1.0 - u[:, None]) ** (n - i)


@lru_cache(maxsize=256)
def _difference_matrix(n: int, r: int) -> np.ndarray:
    """``(n - r + 1, n + 1)`` matrix of the r-th forward difference, times ``n!/(n-r)!``."""
    D = np.eye(n + 1)
    for _ in range(r):
        D = D[1:] - D[:-1]
    D = D * (factorial(n) / factorial(n - r))
    D.setflags(write=False)
    return D


def derivative_matrix(n: int, r: int) -> np.ndarray:
    """Map from control points to those of the r-th ``u`` derivative (degree ``n - r``).

    The r-th derivative's control points are ``n!/(n-r)!`` times the r-th forward
    difference of the control points (paper eq. bernstein_derivative, ``D_k``).
    """
    if r < 0 or r > n:
        raise ValueError(f"derivative order {r} outside [0, {n}]")
    return _difference_matrix(n, r)


def derivative_control_points(ctrl: np.ndarray, r: int = 1, duration_s: float = 1.0) -> np.ndarray:
    """Control points of the r-th time derivative of a segment lasting ``duration_s``."""
    ctrl = np.asarray(ctrl, dtype=float)
    n = ctrl.shape[0] - 1
    return derivative_matrix(n, r) @ ctrl / duration_s**r


def evaluate(
    ctrl: np.ndarray, u: np.ndarray | float, r: int = 0, duration_s: float = 1.0
) -> np.ndarray:
    """Value of the curve (``r = 0``) or of its r-th time derivative at ``u``.

    Returns shape ``(len(u), d)`` for control points of shape ``(n + 1, d)``.
    """
    ctrl = np.asarray(ctrl, dtype=float)
    n = ctrl.shape[0] - 1
    if r > n:
        return np.zeros((np.atleast_1d(u).shape[0], *ctrl.shape[1:]))
    d_ctrl = derivative_control_points(ctrl, r, duration_s) if r else ctrl
    return basis(n - r, u) @ d_ctrl


def derivative_basis(n: int, r: int, u: np.ndarray | float) -> np.ndarray:
    """Rows ``w`` such that the r-th ``u`` derivative at ``u`` is ``w @ ctrl``.

    Shape ``(len(u), n + 1)``: this is what turns a derivative at a sample time into a
    linear constraint row on the control points.
    """
    return basis(n - r, u) @ derivative_matrix(n, r)


def elevate(ctrl: np.ndarray, times: int = 1) -> np.ndarray:
    """Degree elevation: the same curve written with degree ``n + times``."""
    q = np.asarray(ctrl, dtype=float)
    for _ in range(times):
        n = q.shape[0] - 1
        i = np.arange(1, n + 1, dtype=float)[:, None] / (n + 1)
        inner = i * q[:-1] + (1.0 - i) * q[1:]
        q = np.concatenate([q[:1], inner, q[-1:]], axis=0)
    return q


def split(ctrl: np.ndarray, u0: float) -> tuple[np.ndarray, np.ndarray]:
    """de Casteljau subdivision at ``u0``: control points of the two halves.

    The left half reparameterises [0, u0] onto [0, 1], the right half [u0, 1].
    """
    pts = np.asarray(ctrl, dtype=float)
    left = [pts[0]]
    right = [pts[-1]]
    while pts.shape[0] > 1:
        pts = (1.0 - u0) * pts[:-1] + u0 * pts[1:]
        left.append(pts[0])
        right.append(pts[-1])
    return np.array(left), np.array(right[::-1])


def bounds(ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds of the curve from the convex hull of its control points."""
    ctrl = np.asarray(ctrl, dtype=float)
    return ctrl.min(axis=0), ctrl.max(axis=0)


@lru_cache(maxsize=64)
def gram(m: int) -> np.ndarray:
    """Gram matrix of the degree-``m`` basis: ``G_ij = int_0^1 b_i^m b_j^m du``.

    ``G_ij = C(m,i) C(m,j) / ((2m + 1) C(2m, i + j))`` (DESIGN 3).
    """
    i = np.arange(m + 1)
    c = _binomials(m)
    G = np.outer(c, c) / ((2 * m + 1) * np.array([[comb(2 * m, a + b) for b in i] for a in i]))
    G.setflags(write=False)
    return G


@lru_cache(maxsize=64)
def jerk_cost_matrix(n: int) -> np.ndarray:
    """``Q`` with ``p^T Q p = int_0^1 |d^3 C/du^3|^2 du`` for one axis of a degree-n curve.

    A segment of duration ``T`` costs ``p^T Q p / T**5`` in jerk squared over time.
    """
    D3 = derivative_matrix(n, 3)
    Q = D3.T @ gram(n - 3) @ D3
    Q.setflags(write=False)
    return Q
