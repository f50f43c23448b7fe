"""The pieces a mission reference is made of: loiter circles and arc-length Bernstein legs.

Every piece is flown at the constant cruise speed ``V`` and answers, at local times
``tau`` (seconds from the piece's start), the flat output and its first three
derivatives (paper Sec. III-D: the reference is parameterised by arc length so that the
commanded speed stays at cruise).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from math import comb
from typing import Protocol, TypeVar, overload

import numpy as np

from gcs.core.reference import FlatState

from . import bernstein, kernels
from .onepoint import (
    leg_evaluate,
    leg_locate,
    leg_position,
    loiter_evaluate,
    loiter_position,
    poly_data,
    poly_derivatives,
    table_data,
)

TWO_PI = 2.0 * np.pi


def horizontal_curvature(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Signed curvature of the horizontal projection, 1/m (DESIGN 3); CCW is positive."""
    s2 = np.maximum(v[..., 0] ** 2 + v[..., 1] ** 2, 1e-12)
    return (v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0]) / (s2 * np.sqrt(s2))


class Piece(Protocol):
    """A stretch of reference trajectory flown at constant speed."""

    @property
    def duration_s(self) -> float: ...

    @property
    def length_m(self) -> float: ...

    def evaluate(self, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(p, v, a, j)``, each ``(N, 3)``, at local times ``tau_s`` (clipped to the piece)."""
        ...


# --------------------------------------------------------------------------- loiters
@dataclass(frozen=True)
class Circle:
    """A horizontal circle flown at ``speed_m_s``; ``ccw`` seen from above (ENU)."""

    centre_enu_m: np.ndarray
    radius_m: float
    ccw: bool
    speed_m_s: float

    @property
    def sign(self) -> float:
        return 1.0 if self.ccw else -1.0

    @property
    def rate_rad_s(self) -> float:
        return self.speed_m_s / self.radius_m

    def state(self, theta_rad: float | np.ndarray) -> FlatState:
        """Flat state on the circle at polar angles ``theta_rad`` (arrays of shape (N, 3))."""
        theta = np.atleast_1d(np.asarray(theta_rad, dtype=float))
        c, s = np.cos(theta), np.sin(theta)
        zeros = np.zeros_like(theta)
        r, V, sg = self.radius_m, self.speed_m_s, self.sign
        radial = np.stack([c, s, zeros], axis=-1)
        tangent = sg * np.stack([-s, c, zeros], axis=-1)
        p = self.centre_enu_m + r * radial
        return FlatState(
            p_enu_m=p,
            v_enu_m_s=V * tangent,
            a_enu_m_s2=-(V * V / r) * radial,
            j_enu_m_s3=-(V**3 / r**2) * tangent,
        )

    def _tangent_angles(self, point_enu_m: np.ndarray) -> tuple[float, float]:
        d = np.asarray(point_enu_m[:2], dtype=float) - self.centre_enu_m[:2]
        dist = float(np.hypot(d[0], d[1]))
        if dist <= self.radius_m:
            raise ValueError("point inside the circle: no tangent exists")
        phi = float(np.arctan2(d[1], d[0]))
        beta = float(np.arccos(self.radius_m / dist))
        return phi + beta, phi - beta

    def exit_angle_towards(self, point_enu_m: np.ndarray) -> float:
        """Angle of the tangent point where flying the circle heads straight at ``point``."""
        for theta in self._tangent_angles(point_enu_m):
            st = self.state(theta)
            if np.dot(st.v_enu_m_s[0, :2], point_enu_m[:2] - st.p_enu_m[0, :2]) > 0.0:
                return theta
        raise AssertionError("no exit tangent")  # one of the two always qualifies

    def entry_angle_from(self, point_enu_m: np.ndarray) -> float:
        """Angle of the tangent point that a straight line from ``point`` joins smoothly."""
        for theta in self._tangent_angles(point_enu_m):
            st = self.state(theta)
            if np.dot(st.v_enu_m_s[0, :2], st.p_enu_m[0, :2] - point_enu_m[:2]) > 0.0:
                return theta
        raise AssertionError("no entry tangent")

    def arc_to(self, theta_from: float, theta_to: float) -> float:
        """Angle (rad, in [0, 2 pi)) flown from one angle to the other in the circle's sense."""
        return float(np.mod(self.sign * (theta_to - theta_from), TWO_PI))


@dataclass(frozen=True)
class LoiterPiece:
    """A stretch of circle from ``theta0_rad``, flown for ``duration_s`` (may be inf)."""

    circle: Circle
    theta0_rad: float
    duration_s: float
    _kernel_data: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def length_m(self) -> float:
        return self.duration_s * self.circle.speed_m_s

    @overload
    def angle_at(self, tau_s: float) -> float: ...

    @overload
    def angle_at(self, tau_s: np.ndarray) -> np.ndarray: ...

    def angle_at(self, tau_s: float | np.ndarray) -> float | np.ndarray:
        """Polar angle (rad) at local times ``tau_s``: a float for a float, else an array."""
        return self.theta0_rad + self.circle.sign * self.circle.rate_rad_s * np.asarray(tau_s)

    def evaluate(self, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        st = self.circle.state(self.angle_at(tau_s))
        return st.p_enu_m, st.v_enu_m_s, st.a_enu_m_s2, st.j_enu_m_s3

    @property
    def kernel_data(self) -> np.ndarray:
        """The circle packed for the one-point kernels (:mod:`gcs.planner.onepoint`):
        start angle, sense, rate, centre, radius, speed and the exponent 3.0."""
        data = self._kernel_data
        if data is None:
            c = self.circle
            cx, cy, cz = c.centre_enu_m.tolist()
            data = np.array(
                [self.theta0_rad, c.sign, c.rate_rad_s, cx, cy, cz, c.radius_m, c.speed_m_s, 3.0],
                dtype=float,
            )
            object.__setattr__(self, "_kernel_data", data)  # one step: threads share pieces
        return data

    def evaluate_one(self, tau_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`evaluate` at one time, each result of shape (3,); the controller's path
        (a compiled kernel, :func:`gcs.planner.onepoint.loiter_evaluate`)."""
        out = np.empty((4, 3))
        loiter_evaluate(self.kernel_data, float(tau_s), out)
        return out[0], out[1], out[2], out[3]

    def position_one(self, tau_s: float) -> np.ndarray:
        """:meth:`evaluate_one`'s point alone, (3,)."""
        out = np.empty(3)
        loiter_position(self.kernel_data, float(tau_s), out)
        return out


def loiter_at(
    p_enu_m: np.ndarray,
    v_enu_m_s: np.ndarray,
    a_enu_m_s2: np.ndarray,
    radius_m: float,
    speed_m_s: float,
) -> LoiterPiece:
    """A circle through ``p`` tangent to ``v``, turning the way the aircraft already turns."""
    p = np.nan_to_num(np.asarray(p_enu_m, dtype=float).reshape(3))
    v = np.nan_to_num(np.asarray(v_enu_m_s, dtype=float).reshape(3))
    a = np.nan_to_num(np.asarray(a_enu_m_s2, dtype=float).reshape(3))
    speed_xy = float(np.hypot(v[0], v[1]))
    d = v[:2] / speed_xy if speed_xy > 1e-6 else np.array([1.0, 0.0])
    ccw = bool(horizontal_curvature(v, a) > 0) if speed_xy > 1e-6 else False
    normal = np.array([-d[1], d[0]]) if ccw else np.array([d[1], -d[0]])
    centre = np.array([p[0] + radius_m * normal[0], p[1] + radius_m * normal[1], p[2]])
    theta = math.atan2(p[1] - centre[1], p[0] - centre[0])
    return LoiterPiece(Circle(centre, float(radius_m), ccw, float(speed_m_s)), theta, math.inf)


# --------------------------------------------------------------------------- legs
_BINOMIALS = [np.array([comb(m, i) for i in range(m + 1)], dtype=float) for m in range(32)]
_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


@dataclass(frozen=True)
class PolyLeg:
    """A solved piecewise Bernstein leg in its own (polynomial) time (paper eq. piecewise).

    ``ctrl`` has shape ``(M, n + 1, 3)``; segment ``j`` lasts ``durations_s[j]``.
    """

    ctrl: np.ndarray
    durations_s: np.ndarray
    _dctrl: tuple[np.ndarray, ...] | None = field(
        default=None, init=False, repr=False, compare=False
    )
    _kernel_data: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def dctrl(self) -> tuple[np.ndarray, ...]:
        """Control points of the time derivatives 0..3 per segment, ``(M, n + 1 - r, 3)``.

        Made on first use (paper eq. bernstein_derivative), not when the solver hands
        the leg over, so the replanner's hot path does not pay for it. The control thread
        and the replanner's thread read one leg at once: the tuple is built whole and
        then assigned in one step, so a reader sees either nothing or all of it.
        """
        cached = self._dctrl
        if cached is None:
            n = self.degree
            d0, d1, d2, d3 = (bernstein.derivative_matrix(n, r) @ self.ctrl for r in range(4))
            # The products are numpy's; the divisions by T**r one kernel over all four.
            if kernels.divide_by_powers(d0, d1, d2, d3, self.durations_s)[0]:
                cached = (d0, d1, d2, d3)
            else:  # a zero duration: numpy's infinities
                T = self.durations_s[:, None, None]
                D = bernstein.derivative_matrix
                cached = tuple((D(n, r) @ self.ctrl) / T**r for r in range(4))
            object.__setattr__(self, "_dctrl", cached)
        return cached

    @property
    def n_segments(self) -> int:
        return int(self.ctrl.shape[0])

    @property
    def degree(self) -> int:
        return int(self.ctrl.shape[1] - 1)

    @property
    def kernel_data(self) -> np.ndarray:
        """:attr:`dctrl` and the binomials packed for the one-point kernels
        (:func:`gcs.planner.onepoint.poly_data`); made on first use, in one step as
        :attr:`dctrl` is."""
        cached = self._kernel_data
        if cached is None:
            cached = poly_data(self.degree, self.dctrl, _BINOMIALS)
            object.__setattr__(self, "_kernel_data", cached)
        return cached

    def derivatives_one(self, seg: int, u: float) -> list[np.ndarray]:
        """Position and its first three polynomial-time derivatives at one ``(seg, u)``
        (a compiled kernel, :func:`gcs.planner.onepoint.poly_derivatives`)."""
        out = np.empty((4, 3))
        poly_derivatives(self.kernel_data, int(seg), float(u), out)
        return [out[0], out[1], out[2], out[3]]

    def derivatives(
        self, seg: np.ndarray, u: np.ndarray, orders: Sequence[int] = (0, 1, 2, 3)
    ) -> list[np.ndarray]:
        """Derivatives with respect to polynomial time at ``(seg, u)`` pairs, each (N, 3)."""
        n = self.degree
        N = u.shape[0]
        # Powers by cumulative products: much cheaper than ``u ** arange`` per degree.
        upow = np.empty((N, n + 1))
        vpow = np.empty((N, n + 1))
        upow[:, 0] = 1.0
        vpow[:, 0] = 1.0
        upow[:, 1:] = u[:, None]
        vpow[:, 1:] = (1.0 - u)[:, None]
        np.cumprod(upow, axis=1, out=upow)
        np.cumprod(vpow, axis=1, out=vpow)
        # Sorted by segment (a piece sampled along its time, the usual case): one matrix
        # product per run of one segment, which is cheaper than a product per point over
        # gathered control points.
        runs: list[tuple[int, int, int]] = []
        if N and bool(np.all(seg[:-1] <= seg[1:])):
            starts = [0, *(np.flatnonzero(np.diff(seg)) + 1).tolist()]
            ends = [*starts[1:], N]
            runs = [(int(seg[a]), a, b) for a, b in zip(starts, ends, strict=True)]
        out = []
        for r in orders:
            m = n - r
            B = _BINOMIALS[m] * upow[:, : m + 1] * vpow[:, m::-1]
            d = self.dctrl[r]
            if not runs:
                out.append(np.einsum("ik,ikd->id", B, d[seg]))
                continue
            values = np.empty((N, 3))
            for j, a, b in runs:
                values[a:b] = B[a:b] @ d[j]
            out.append(values)
        return out


@lru_cache(maxsize=16)
def _product_matrix(m: int, k: int) -> np.ndarray:
    """``(m + k + 1, (m + 1) (k + 1))``: the Bernstein coefficients of the product of a
    degree-m and a degree-k polynomial from the outer product of theirs (row-major),
    ``c_l = sum_{i + j = l} C(m, i) C(k, j) / C(m + k, l) a_i b_j``."""
    W = np.zeros((m + k + 1, (m + 1) * (k + 1)))
    for i in range(m + 1):
        for j in range(k + 1):
            W[i + j, i * (k + 1) + j] = comb(m, i) * comb(k, j) / comb(m + k, i + j)
    W.setflags(write=False)
    return W


@lru_cache(maxsize=32)
def _table_bases(m: int, K: int) -> tuple[np.ndarray, np.ndarray]:
    """Degree-m bases at the K + 1 table nodes and at the Gauss-Legendre points between."""
    u_nodes = np.linspace(0.0, 1.0, K + 1)
    u_quad = (u_nodes[:-1, None] + _GL_X[None, :] / K).ravel()
    return bernstein.basis(m, u_nodes), bernstein.basis(m, u_quad)


@lru_cache(maxsize=8)
def _u_nodes(K: int) -> np.ndarray:
    u = np.linspace(0.0, 1.0, K + 1)
    u.setflags(write=False)
    return u


@dataclass(frozen=True)
class ArcTable:
    """Arc length against the polynomial parameter of a leg, per segment (read-only).

    ``s_nodes[j, k]`` is the arc length (from the leg's start) at ``u = k / K`` of segment
    ``j``, ``dsdu[j, k]`` the speed ``|dx/du|`` there, ``seg_start`` the arc length at
    each junction (``M + 1`` values). The ``*_lists`` are the same numbers as Python
    lists, for the controller's one-point lookups (bisect on a list is cheaper than
    numpy's per-call overhead).
    """

    s_nodes: np.ndarray
    dsdu: np.ndarray
    u_nodes: np.ndarray
    seg_start: np.ndarray
    seg_list: list[float]
    node_lists: list[list[float]]
    dsdu_lists: list[list[float]]
    packed: np.ndarray
    """``seg_start``, ``s_nodes`` and ``dsdu`` in one array for the one-point kernels
    (:func:`gcs.planner.onepoint.table_data`)."""


@dataclass(frozen=True)
class LegPiece:
    """A Bernstein leg re-parameterised by arc length, flown at ``speed_m_s``.

    The table maps arc length to the polynomial parameter per segment (cubic Hermite
    interpolation of ``u(s)``, whose slope ``du/ds = 1 / |dx/du|`` is known at every node),
    so position lies on the planned curve and the speed is exactly ``speed_m_s``.
    ``junction_tau_s`` are the local times at which the leg passes its points ``P_0..P_M``.

    The table is built whole when the piece is made and never changes: the control
    thread and the replanner's thread read one piece at once (a table filled key by key
    on first use once let a reader find half of it).
    """

    poly: PolyLeg
    speed_m_s: float
    start: FlatState
    end: FlatState
    points_enu_m: np.ndarray
    nodes_per_segment: int = 48
    _table: ArcTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        K = self.nodes_per_segment
        n = self.poly.degree
        B_nodes, B_quad = _table_bases(n - 1, K)
        d1 = self.poly.dctrl[1]  # (M, n, 3): velocity control points per segment
        # Speeds at the nodes (M, K+1) and arc length of each sub-interval by 5-point
        # Gauss-Legendre, summed along the segments: one kernel after the two products.
        dsdu, s_nodes, seg_start = kernels.arc_table(
            B_nodes @ d1, B_quad @ d1, self.poly.durations_s, _GL_W
        )
        for array in (s_nodes, dsdu, seg_start):
            array.setflags(write=False)
        table = ArcTable(
            s_nodes=s_nodes,
            dsdu=dsdu,
            u_nodes=_u_nodes(K),
            seg_start=seg_start,
            seg_list=seg_start.tolist(),
            node_lists=s_nodes.tolist(),
            dsdu_lists=dsdu.tolist(),
            packed=table_data(seg_start, s_nodes, dsdu),
        )
        object.__setattr__(self, "_table", table)

    @property
    def length_m(self) -> float:
        return self._table.seg_list[-1]

    @property
    def duration_s(self) -> float:
        return self.length_m / self.speed_m_s

    @property
    def segment_lengths_m(self) -> np.ndarray:
        return np.diff(self._table.seg_start)

    @property
    def junction_tau_s(self) -> np.ndarray:
        return self._table.seg_start / self.speed_m_s

    def locate(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and polynomial parameter ``u`` at arc lengths ``s_m``."""
        tab = self._table
        s = np.clip(np.atleast_1d(np.asarray(s_m, dtype=float)), 0.0, self.length_m)
        M, K = self.poly.n_segments, self.nodes_per_segment
        seg = np.clip(np.searchsorted(tab.seg_start, s, side="right") - 1, 0, M - 1)
        # The nodes of all segments in a row are sorted (a segment's last node is the next
        # one's first, the same float), and those before ``seg`` all lie at or below ``s``,
        # those after it above: one search over them counts the nodes of ``seg`` at or
        # below ``s`` as a comparison with the segment's row would, in O(log) per point.
        flat = tab.s_nodes.ravel()
        k = np.clip(np.searchsorted(flat, s, side="right") - seg * (K + 1) - 1, 0, K - 1)
        at = seg * (K + 1) + k
        s0, s1 = flat[at], flat[at + 1]
        h = np.maximum(s1 - s0, 1e-12)
        x = (s - s0) / h
        u0 = tab.u_nodes[k]
        du = tab.u_nodes[1] - tab.u_nodes[0]
        m0 = h / tab.dsdu[seg, k]
        m1 = h / tab.dsdu[seg, k + 1]
        u = _hermite_u(x, u0, du, m0, m1)
        return seg, np.clip(u, 0.0, 1.0)

    def locate_one(self, s_m: float) -> tuple[int, float]:
        """:meth:`locate` for one arc length, without numpy's per-call overhead (a
        compiled kernel, :func:`gcs.planner.onepoint.leg_locate`)."""
        seg, u = leg_locate(
            self._table.packed, self.poly.n_segments, self.nodes_per_segment, float(s_m)
        )
        return int(seg), float(u)

    def evaluate_one(self, tau_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`evaluate` at one time, each result of shape (3,); the controller's path.

        A compiled kernel (:func:`gcs.planner.onepoint.leg_evaluate`): numpy's per-call
        overhead on 3-vectors was most of it. It does the interpreted form's operations in
        the same order, so the result is the same to the last bit (a seeded flight in
        turbulence at sharp corners, where replans sit on their thresholds, amplifies a
        difference of 1e-12).
        """
        out = np.empty((4, 3))
        leg_evaluate(
            self.poly.kernel_data,
            self._table.packed,
            self.nodes_per_segment,
            float(self.speed_m_s),
            float(tau_s),
            out,
        )
        return out[0], out[1], out[2], out[3]

    def position_one(self, tau_s: float) -> np.ndarray:
        """:meth:`evaluate_one`'s point alone, (3,), without the derivatives (a compiled
        kernel, :func:`gcs.planner.onepoint.leg_position`)."""
        out = np.empty(3)
        leg_position(
            self.poly.kernel_data,
            self._table.packed,
            self.nodes_per_segment,
            float(self.speed_m_s),
            float(tau_s),
            out,
        )
        return out

    def horizontal_curvature_bound(self) -> float:
        """An upper bound of ``|kappa|`` of the horizontal path over the whole leg (1/m),
        ``inf`` where the horizontal speed's bound reaches zero.

        Curvature does not depend on the parameterisation: ``kappa = (x' y'' - y' x'') /
        |x'_xy|^3`` in the polynomial time of each segment. Numerator and ``|x'_xy|^2`` are
        polynomials whose Bernstein coefficients (products of the derivatives' control
        points, degree elevated) bound their values on the segment (convex hull), so
        ``max |numerator coefficient| / min(squared-speed coefficient)^1.5`` bounds
        ``|kappa|`` there. Within 1.0-1.6 times the sampled maximum on the replans of the
        paper mission: enough to pass a leg without sampling it (``gcs.flight.runner``).
        """
        w1 = self.poly.dctrl[1][:, :, :2]
        w2 = self.poly.dctrl[2][:, :, :2]
        M, m1, _ = w1.shape
        k1 = w2.shape[1]
        cross = (
            w1[:, :, None, 0] * w2[:, None, :, 1] - w1[:, :, None, 1] * w2[:, None, :, 0]
        ).reshape(M, -1) @ _product_matrix(m1 - 1, k1 - 1).T
        speed2 = (
            w1[:, :, None, 0] * w1[:, None, :, 0] + w1[:, :, None, 1] * w1[:, None, :, 1]
        ).reshape(M, -1) @ _product_matrix(m1 - 1, m1 - 1).T
        lowest = speed2.min(axis=1)
        if not np.all(lowest > 0.0):
            return math.inf
        return float(np.max(np.abs(cross).max(axis=1) / lowest**1.5))

    def evaluate(self, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Flat state at local times, by the chain rule through ``sigma = dt_poly/dt``."""
        V = self.speed_m_s
        seg, u = self.locate(V * np.atleast_1d(np.asarray(tau_s, dtype=float)))
        p, w1, w2, w3 = self.poly.derivatives(seg, u)
        n1 = np.maximum(np.linalg.norm(w1, axis=1), 1e-9)[:, None]
        w12 = (w1 * w2).sum(axis=1)[:, None]
        sigma = V / n1
        sigma_p = -V * w12 / n1**3
        sigma_pp = -V * (
            ((w2 * w2).sum(axis=1)[:, None] + (w1 * w3).sum(axis=1)[:, None]) / n1**3
            - 3.0 * w12**2 / n1**5
        )
        sigma_dot = sigma_p * sigma
        sigma_ddot = sigma * (sigma_p**2 + sigma * sigma_pp)
        v = w1 * sigma
        a = w2 * sigma**2 + w1 * sigma_dot
        j = w3 * sigma**3 + 3.0 * w2 * sigma * sigma_dot + w1 * sigma_ddot
        return p, v, a, j


_warm = False


def warm_up() -> None:
    """Make the one-point kernels ready in this process: compiled, or loaded from their
    machine code on disk (:mod:`gcs.planner.onepoint`), by one lookup on a small leg and
    a circle. A flight calls this before it starts, so that its control loop never waits
    seconds for a compiler; later calls cost nothing."""
    global _warm
    if _warm:
        return
    n = 9
    ctrl = np.zeros((1, n + 1, 3))
    ctrl[0, :, 0] = np.linspace(0.0, 100.0, n + 1)
    rest = np.zeros(3)
    state = FlatState(np.zeros(3), np.array([10.0, 0.0, 0.0]), rest, rest)
    leg = LegPiece(PolyLeg(ctrl, np.array([10.0])), 10.0, state, state, ctrl[0, [0, -1]])
    leg.evaluate_one(1.0)
    leg.position_one(1.0)
    leg.locate_one(10.0)
    leg.poly.derivatives_one(0, 0.5)
    circle = LoiterPiece(Circle(np.zeros(3), 50.0, True, 10.0), 0.0, math.inf)
    circle.evaluate_one(1.0)
    circle.position_one(1.0)
    _warm = True


def positions(piece: Piece, tau_s: np.ndarray) -> np.ndarray:
    """The points of a piece at local times ``tau_s``, ``(N, 3)``: :meth:`Piece.evaluate`'s
    first result, without the derivatives on a :class:`LegPiece`."""
    if not isinstance(piece, LegPiece):
        return piece.evaluate(tau_s)[0]
    seg, u = piece.locate(piece.speed_m_s * np.atleast_1d(np.asarray(tau_s, dtype=float)))
    return piece.poly.derivatives(seg, u, orders=(0,))[0]


def horizontal_turn(piece: Piece, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal ground speed (m/s) and signed curvature of the horizontal path (1/m,
    CCW positive) of a piece at local times ``tau_s``, each ``(N,)``.

    As :func:`horizontal_curvature` of :meth:`Piece.evaluate`'s ``v`` and ``a``; on a
    :class:`LegPiece` from the polynomial's first two derivatives alone (curvature does not
    depend on the parameterisation), which skips the jerk and the chain rule.
    """
    if not isinstance(piece, LegPiece):
        _, v, a, _ = piece.evaluate(tau_s)
        return np.hypot(v[:, 0], v[:, 1]), horizontal_curvature(v, a)
    V = piece.speed_m_s
    seg, u = piece.locate(V * np.atleast_1d(np.asarray(tau_s, dtype=float)))
    w1, w2 = piece.poly.derivatives(seg, u, orders=(1, 2))
    n1 = np.maximum(np.linalg.norm(w1, axis=1), 1e-9)
    w1_xy = np.hypot(w1[:, 0], w1[:, 1])
    return V * w1_xy / n1, horizontal_curvature(w1, w2)


#: Samples per polynomial segment of :func:`segment_turns`.
SEGMENT_SAMPLES = 64


def segment_turns(
    piece: LegPiece, samples_per_segment: int = SEGMENT_SAMPLES
) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal share of the speed (0-1) and signed horizontal curvature (1/m, CCW
    positive) of a leg, sampled uniformly in each segment's own parameter.

    Samples even in time fall even in arc length, and step over a hairpin a metre long
    (a replan's QP can make one between its curvature rows); even in the polynomial's
    parameter they crowd where its speed is low, which is where a hairpin is. Curvature
    does not depend on the parameterisation (:func:`horizontal_turn`).
    """
    M = piece.poly.n_segments
    u = np.tile(np.linspace(0.0, 1.0, samples_per_segment), M)
    seg = np.repeat(np.arange(M), samples_per_segment)
    w1, w2 = piece.poly.derivatives(seg, u, orders=(1, 2))
    n1 = np.maximum(np.linalg.norm(w1, axis=1), 1e-12)
    return np.hypot(w1[:, 0], w1[:, 1]) / n1, horizontal_curvature(w1, w2)


def sharpest_segment_turn(piece: LegPiece) -> tuple[float, int]:
    """The largest |kappa| (1/m) of a leg where it flies level enough to turn (horizontal
    share of the speed over a half), sampled as :func:`segment_turns` samples, and that
    sample's index (0.0 and -1 when no sample flies so)."""
    level, turns = segment_turns(piece)
    sharp = np.where(level > 0.5, np.abs(turns), 0.0)
    k = int(np.argmax(sharp))
    return (float(sharp[k]), k) if sharp[k] > 0.0 else (0.0, -1)


ArrayOrFloat = TypeVar("ArrayOrFloat", float, np.ndarray)


def _hermite_u(
    x: ArrayOrFloat, u0: ArrayOrFloat, du: float, m0: ArrayOrFloat, m1: ArrayOrFloat
) -> ArrayOrFloat:
    """``u`` between two arc-length nodes: the cubic Hermite through ``(0, u0)`` and
    ``(1, u0 + du)`` with slopes ``m0``, ``m1`` (``du/ds`` times the interval); works on
    floats (the controller's one point) and on arrays alike."""
    x2, x3 = x * x, x * x * x
    return (
        u0 * (2 * x3 - 3 * x2 + 1)
        + m0 * (x3 - 2 * x2 + x)
        + (u0 + du) * (-2 * x3 + 3 * x2)
        + m1 * (x3 - x2)
    )
