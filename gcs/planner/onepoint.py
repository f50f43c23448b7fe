"""The reference at one time as compiled kernels: the controller's 100 Hz lookup.

:meth:`~gcs.planner.pieces.LegPiece.evaluate_one` and
:meth:`~gcs.planner.pieces.LoiterPiece.evaluate_one` run here as machine code
(:func:`gcs.core.jit.kernel`): the arc-length lookup, the Bernstein sums of the four
derivatives and the chain rule, which took 30-40 numpy calls on 3-vectors in the
interpreter. The kernels give the interpreter's numbers to the last bit (a seeded flight
whose replans sit on their thresholds amplifies a difference of 1e-12), so every
operation is written in the order the interpreted form did it:

- ``min``/``max`` as Python's (the first argument unless the second compares past it),
  and ``bisect_right`` as CPython's, so that NaN goes the same way;
- ``x ** 2`` in Python is the C library's ``pow(x, 2.0)``, which is not ``x * x`` in
  about one case in a thousand, and LLVM rewrites a ``pow`` by a constant 2.0 as ``x * x``:
  the exponents 2, 3 and 5 are read from the data (:data:`_EXPONENTS`), never written as
  constants, so each stays a call of ``pow``;
- a Bernstein sum ``B @ D`` (``D`` of shape ``(m + 1, 3)``) is the BLAS ``gemv`` numpy
  calls (OpenBLAS's, for a matrix of three rows: columns in pairs, two pairs at a time
  into the accumulator, the rest one by one, no fused multiply-add;
  :func:`_bernstein_sum`); a dot product of 3-vectors sums from 0.0 left to right.
  A BLAS that summed otherwise (another build, another CPU's kernels) would give the
  interpreted form other last bits than these; the pinned flights
  (``tests/test_flight_pinned.py``) would tell.

The data a kernel reads are packed once per piece into one float array (one argument
costs less to pass than six): :func:`poly_data` for a polynomial leg, :func:`table_data`
for its arc-length table. They stay writable (nothing writes them): an array comes back
from a pickle writable, and a read-only one is another type to numba, compiled again.

A kernel is compiled on its first call in a process that finds no machine code for it on
disk (seconds), and loaded from disk on its first call otherwise (a third of a second for
the first, milliseconds for the others): :func:`gcs.planner.pieces.warm_up` does both
before a flight starts, never inside its control loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcs.core.jit import bisect_right, kernel

#: Where the exponents of ``pow`` sit in a leg's data (see the module docstring).
_EXPONENTS = 2
#: Where the powers' exponents 0..n, the binomials and the control points start.
_POLY_HEADER = 5


def poly_data(
    degree: int, dctrl: Sequence[np.ndarray], binomials: Sequence[np.ndarray]
) -> np.ndarray:
    """A polynomial leg's data for the kernels: degree, segments, the exponents 2, 3, 5,
    the exponents 0..n of the powers, the binomials of degrees n..n-3 and the control
    points of the derivatives 0..3 (``dctrl[r]`` of shape ``(M, n + 1 - r, 3)``)."""
    n = int(degree)
    m_segments = int(dctrl[0].shape[0])
    parts = [
        np.array([float(n), float(m_segments), 2.0, 3.0, 5.0]),
        np.arange(n + 1, dtype=float),
        *(np.asarray(binomials[n - r], dtype=float) for r in range(4)),
        *(np.ascontiguousarray(d, dtype=float).ravel() for d in dctrl[:4]),
    ]
    return np.concatenate(parts)


def table_data(seg_start: np.ndarray, s_nodes: np.ndarray, dsdu: np.ndarray) -> np.ndarray:
    """An arc-length table's data for the kernels: the junctions' arc lengths (M + 1),
    then the nodes' arc lengths and speeds ``|dx/du|``, each ``(M, K + 1)`` row by row."""
    return np.concatenate([seg_start.ravel(), s_nodes.ravel(), dsdu.ravel()]).astype(float)


@kernel
def _pmax(a: float, b: float) -> float:
    """Python's ``max(a, b)``: ``a`` unless ``b > a`` (NaN in ``a`` stays)."""
    return b if b > a else a


@kernel
def _pmin(a: float, b: float) -> float:
    """Python's ``min(a, b)``: ``a`` unless ``b < a``."""
    return b if b < a else a


@kernel
def _hermite_u(x: float, u0: float, du: float, m0: float, m1: float) -> float:
    """:func:`gcs.planner.pieces._hermite_u` for floats, term by term."""
    x2 = x * x
    x3 = x * x * x
    return (
        u0 * (2.0 * x3 - 3.0 * x2 + 1.0)
        + m0 * (x3 - 2.0 * x2 + x)
        + (u0 + du) * (-2.0 * x3 + 3.0 * x2)
        + m1 * (x3 - x2)
    )


@kernel
def leg_locate(table: np.ndarray, n_segments: int, nodes: int, s_m: float) -> tuple[int, float]:
    """Segment and polynomial parameter at arc length ``s_m``
    (:meth:`gcs.planner.pieces.LegPiece.locate_one`); ``nodes`` intervals per segment."""
    m_seg = n_segments
    k_nodes = nodes
    row = k_nodes + 1
    s = _pmin(_pmax(s_m, 0.0), table[m_seg])
    seg = bisect_right(table, 0, m_seg + 1, s) - 1
    seg = min(max(seg, 0), m_seg - 1)
    at = m_seg + 1 + seg * row  # the segment's row of node arc lengths
    k = bisect_right(table, at, at + row, s) - at - 1
    k = min(max(k, 0), k_nodes - 1)
    s0 = table[at + k]
    s1 = table[at + k + 1]
    h = _pmax(s1 - s0, 1e-12)
    x = (s - s0) / h
    du = 1.0 / k_nodes
    u0 = k * du
    speeds = at + m_seg * row  # the same row of |dx/du|
    m0 = h / table[speeds + k]
    m1 = h / table[speeds + k + 1]
    u = _hermite_u(x, u0, du, m0, m1)
    return seg, _pmin(_pmax(u, 0.0), 1.0)


@kernel
def _bernstein_sum(
    poly: np.ndarray, m: int, bin_at: int, ctrl_at: int, upow: np.ndarray, vpow: np.ndarray
) -> tuple[float, float, float]:
    """``B @ D`` of one derivative at one point (paper eq. piecewise): ``B_i = C(m, i)
    u^i (1 - u)^(m - i)``, ``D`` the ``(m + 1, 3)`` control points at ``ctrl_at``.

    Summed as numpy's gemv sums a three-row matrix: columns in pairs, two pairs at a
    time added to the accumulator, the columns left over one by one.
    """
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    count = m + 1
    i = 0
    while i < (count & -4):
        b0 = poly[bin_at + i] * upow[i] * vpow[m - i]
        b1 = poly[bin_at + i + 1] * upow[i + 1] * vpow[m - i - 1]
        b2 = poly[bin_at + i + 2] * upow[i + 2] * vpow[m - i - 2]
        b3 = poly[bin_at + i + 3] * upow[i + 3] * vpow[m - i - 3]
        a = ctrl_at + 3 * i
        t0 += poly[a] * b0 + poly[a + 3] * b1
        t1 += poly[a + 1] * b0 + poly[a + 4] * b1
        t2 += poly[a + 2] * b0 + poly[a + 5] * b1
        t0 += poly[a + 6] * b2 + poly[a + 9] * b3
        t1 += poly[a + 7] * b2 + poly[a + 10] * b3
        t2 += poly[a + 8] * b2 + poly[a + 11] * b3
        i += 4
    while i < count:
        b = poly[bin_at + i] * upow[i] * vpow[m - i]
        a = ctrl_at + 3 * i
        t0 += poly[a] * b
        t1 += poly[a + 1] * b
        t2 += poly[a + 2] * b
        i += 1
    return t0, t1, t2


@kernel
def _powers(poly: np.ndarray, u: float) -> tuple[np.ndarray, np.ndarray]:
    """``u ** i`` and ``(1 - u) ** i`` for i = 0..n, each by ``pow`` as numpy's powers."""
    n = int(poly[0])
    upow = np.empty(n + 1)
    vpow = np.empty(n + 1)
    v = 1.0 - u
    for i in range(n + 1):
        upow[i] = u ** poly[_POLY_HEADER + i]
        vpow[i] = v ** poly[_POLY_HEADER + i]
    return upow, vpow


@kernel
def poly_derivatives(poly: np.ndarray, seg: int, u: float, out: np.ndarray) -> int:
    """Position and its first three polynomial-time derivatives at one ``(seg, u)``
    (:meth:`gcs.planner.pieces.PolyLeg.derivatives_one`), into the rows of ``out``
    (4, 3); returns 0."""
    n = int(poly[0])
    m_segments = int(poly[1])
    upow, vpow = _powers(poly, u)
    bin_at = _POLY_HEADER + n + 1
    ctrl_at = bin_at + (n + 1) + n + (n - 1) + (n - 2)
    for r in range(4):
        m = n - r
        x, y, z = _bernstein_sum(poly, m, bin_at, ctrl_at + seg * (m + 1) * 3, upow, vpow)
        out[r, 0] = x
        out[r, 1] = y
        out[r, 2] = z
        bin_at += m + 1
        ctrl_at += m_segments * (m + 1) * 3
    return 0


@kernel
def leg_position(
    poly: np.ndarray, table: np.ndarray, nodes: int, speed_m_s: float, tau_s: float, out: np.ndarray
) -> int:
    """The point alone at local time ``tau_s`` (:func:`leg_evaluate`'s first row, by the
    same operations), into ``out`` (3,). Returns 0."""
    n = int(poly[0])
    seg, u = leg_locate(table, int(poly[1]), nodes, speed_m_s * tau_s)
    upow, vpow = _powers(poly, u)
    bin_at = _POLY_HEADER + n + 1
    ctrl_at = bin_at + (n + 1) + n + (n - 1) + (n - 2)
    x, y, z = _bernstein_sum(poly, n, bin_at, ctrl_at + seg * (n + 1) * 3, upow, vpow)
    out[0] = x
    out[1] = y
    out[2] = z
    return 0


@kernel
def leg_evaluate(
    poly: np.ndarray, table: np.ndarray, nodes: int, speed_m_s: float, tau_s: float, out: np.ndarray
) -> int:
    """Flat output at local time ``tau_s`` of a leg flown at ``speed_m_s``, by the chain
    rule through ``sigma = dt_poly/dt`` (:meth:`gcs.planner.pieces.LegPiece.evaluate`),
    into the rows of ``out`` (4, 3): p, v, a, j. Returns 0."""
    two = poly[_EXPONENTS]
    three = poly[_EXPONENTS + 1]
    five = poly[_EXPONENTS + 2]
    V = speed_m_s
    seg, u = leg_locate(table, int(poly[1]), nodes, V * tau_s)
    poly_derivatives(poly, seg, u, out)
    px, py, pz = out[0, 0], out[0, 1], out[0, 2]
    ax, ay, az = out[1, 0], out[1, 1], out[1, 2]
    bx, by, bz = out[2, 0], out[2, 1], out[2, 2]
    jx, jy, jz = out[3, 0], out[3, 1], out[3, 2]
    n1 = _pmax(math.sqrt(0.0 + ax * ax + ay * ay + az * az), 1e-9)
    w12 = 0.0 + ax * bx + ay * by + az * bz
    w22 = 0.0 + bx * bx + by * by + bz * bz
    w13 = 0.0 + ax * jx + ay * jy + az * jz
    sigma = V / n1
    sigma_p = -V * w12 / n1**three
    sigma_pp = -V * ((w22 + w13) / n1**three - 3.0 * w12**two / n1**five)
    sigma_dot = sigma_p * sigma
    sigma_ddot = sigma * (sigma_p**two + sigma * sigma_pp)
    s2 = sigma**two
    s3 = sigma**three
    c = sigma * sigma_dot
    out[0, 0] = px
    out[0, 1] = py
    out[0, 2] = pz
    out[1, 0] = ax * sigma
    out[1, 1] = ay * sigma
    out[1, 2] = az * sigma
    out[2, 0] = bx * s2 + ax * sigma_dot
    out[2, 1] = by * s2 + ay * sigma_dot
    out[2, 2] = bz * s2 + az * sigma_dot
    out[3, 0] = jx * s3 + 3.0 * bx * c + ax * sigma_ddot
    out[3, 1] = jy * s3 + 3.0 * by * c + ay * sigma_ddot
    out[3, 2] = jz * s3 + 3.0 * bz * c + az * sigma_ddot
    return 0


@kernel
def _loiter_angle(circle: np.ndarray, tau_s: float) -> tuple[float, float]:
    """Cosine and sine of the polar angle at local time ``tau_s``."""
    theta = circle[0] + circle[1] * circle[2] * tau_s
    if math.isinf(theta):  # Python's math.cos refuses it; the C library's gives NaN
        raise ValueError("math domain error")
    return math.cos(theta), math.sin(theta)


@kernel
def loiter_position(circle: np.ndarray, tau_s: float, out: np.ndarray) -> int:
    """The point alone on a circle at local time ``tau_s`` (:func:`loiter_evaluate`'s
    first row), into ``out`` (3,). Returns 0."""
    ct, st = _loiter_angle(circle, tau_s)
    r = circle[6]
    out[0] = circle[3] + r * ct
    out[1] = circle[4] + r * st
    out[2] = circle[5]
    return 0


@kernel
def loiter_evaluate(circle: np.ndarray, tau_s: float, out: np.ndarray) -> int:
    """Flat output on a circle at local time ``tau_s``
    (:meth:`gcs.planner.pieces.LoiterPiece.evaluate_one`), into the rows of ``out``
    (4, 3). ``circle``: angle at the start, sense (+-1), rate (rad/s), centre (3),
    radius, speed, and the exponent 3.0 (read, not written: see the module docstring)."""
    ct, st = _loiter_angle(circle, tau_s)
    sg = circle[1]
    r = circle[6]
    V = circle[7]
    a = V * V / r
    jm = V ** circle[8] / (r * r)
    out[0, 0] = circle[3] + r * ct
    out[0, 1] = circle[4] + r * st
    out[0, 2] = circle[5]
    out[1, 0] = -sg * V * st
    out[1, 1] = sg * V * ct
    out[1, 2] = 0.0
    out[2, 0] = -a * ct
    out[2, 1] = -a * st
    out[2, 2] = 0.0
    out[3, 0] = sg * jm * st
    out[3, 1] = -sg * jm * ct
    out[3, 2] = 0.0
    return 0
