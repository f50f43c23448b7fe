"""Compiled kernels of the 10 Hz replan: its arithmetic on tiny arrays, in one call each.

A replan of a leg of a few segments runs its assembly on arrays of tens of floats, where
numpy's fixed cost per call, not the arithmetic, is what it costs. Each kernel here does
the elementwise work and the reductions between two of the planner's matrix products in
one call; the products themselves stay numpy's (BLAS), whose order of summation a loop
would not reproduce.

Every kernel gives numpy's results to the last bit: the same operations on the same
values in the same order. numpy reduces a short inner axis (a norm over x, y, z, the
Gauss-Legendre sum) one element after the other, and so do these loops; no kernel uses
``fastmath``, so nothing is reordered or fused.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numba.core import types
from numba.extending import intrinsic

from gcs.core.jit import kernel


def _fma_intrinsic(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.fma(*args)

    return sig, codegen


#: ``a * b + c`` rounded once (``llvm.fma``), in kernels only: numpy's complex multiply
#: is fused so (``re = fma(ar, br, -(ai bi))``, ``im = fma(ar, bi, ai br)``).
_fma = cast(Callable[[float, float, float], float], intrinsic(_fma_intrinsic))


@kernel
def arc_table(
    v_nodes: np.ndarray, v_quad: np.ndarray, durations_s: np.ndarray, gl_weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speed ``|dx/du|`` at the nodes, arc length at the nodes, arc length at the junctions.

    ``v_nodes`` ``(M, K + 1, 3)`` and ``v_quad`` ``(M, K G, 3)`` are the velocity (in
    polynomial time) at the ``K + 1`` nodes of each segment and at the ``G``
    Gauss-Legendre points of each of its ``K`` intervals; times the segment's duration
    they are ``u`` derivatives. Each interval's length is the weighted sum of the speeds
    over ``K`` (the weights are for an interval of unit length).
    """
    M = v_nodes.shape[0]
    K = v_nodes.shape[1] - 1
    G = gl_weights.shape[0]
    dsdu = np.empty((M, K + 1))
    s_nodes = np.empty((M, K + 1))
    seg_start = np.empty(M + 1)
    seg_start[0] = 0.0
    for j in range(M):
        T = durations_s[j]
        for k in range(K + 1):
            x = v_nodes[j, k, 0]
            y = v_nodes[j, k, 1]
            z = v_nodes[j, k, 2]
            dsdu[j, k] = math.sqrt(x * x + y * y + z * z) * T
        s = 0.0
        s_nodes[j, 0] = 0.0
        for k in range(K):
            total = 0.0
            for g in range(G):
                x = v_quad[j, k * G + g, 0]
                y = v_quad[j, k * G + g, 1]
                z = v_quad[j, k * G + g, 2]
                term = (math.sqrt(x * x + y * y + z * z) * T) * gl_weights[g]
                total = term if g == 0 else total + term
            ds = total / K
            s = ds if k == 0 else s + ds
            s_nodes[j, k + 1] = s
        last = s_nodes[j, K]
        seg_start[j + 1] = last if j == 0 else seg_start[j] + last
    for j in range(M):
        for k in range(K + 1):
            s_nodes[j, k] = s_nodes[j, k] + seg_start[j]
    return dsdu, s_nodes, seg_start


@kernel
def right_split(ctrl: np.ndarray, u0: float) -> np.ndarray:
    """The control points of ``ctrl`` ``(n + 1, d)`` on ``[u0, 1]`` (de Casteljau), as
    :func:`gcs.planner.bernstein.split` makes its right half."""
    n1, dim = ctrl.shape
    work = ctrl.copy()
    right = np.empty((n1, dim))
    right[n1 - 1] = work[n1 - 1]
    for level in range(1, n1):
        m = n1 - level
        for i in range(m):
            for c in range(dim):
                work[i, c] = (1.0 - u0) * work[i, c] + u0 * work[i + 1, c]
        right[m - 1] = work[m - 1]
    return right


@kernel
def linearisation_ctrl(ctrl: np.ndarray, k: int, u0: float, whole: bool) -> np.ndarray:
    """Segments ``k - 1 ..`` of ``ctrl`` ``(M, n + 1, d)``, the first of them from ``u0``
    on (all of it when ``whole``)."""
    M, n1, dim = ctrl.shape
    out = np.empty((M - k + 1, n1, dim))
    out[1:] = ctrl[k:]
    if whole:
        out[0] = ctrl[k - 1]
    else:
        out[0] = right_split(ctrl[k - 1], u0)
    return out


@kernel
def replan_segments(
    p0_enu_m: np.ndarray,
    points_enu_m: np.ndarray,
    k: int,
    junction_tau_s: np.ndarray,
    tau_s: float,
    speed_m_s: float,
    min_segment_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The points of a replan from ``p0`` (then the leg's points from ``k`` on) and their
    segments' durations, refined from the last plan's arc lengths as
    :func:`gcs.planner.legs.refined_durations` does: the last plan passes point ``k`` at
    ``junction_tau_s[k]`` and is at ``p0`` at ``tau_s``."""
    n_points = points_enu_m.shape[0] - k + 1
    points = np.empty((n_points, 3))
    points[0] = p0_enu_m
    points[1:] = points_enu_m[k:]
    durations = np.empty(n_points - 1)
    for i in range(n_points - 1):
        if i == 0:
            arc_m = speed_m_s * (junction_tau_s[k] - tau_s)
        else:
            arc_m = speed_m_s * (junction_tau_s[k + i] - junction_tau_s[k + i - 1])
        dx = points[i + 1, 0] - points[i, 0]
        dy = points[i + 1, 1] - points[i, 1]
        dz = points[i + 1, 2] - points[i, 2]
        chord = math.sqrt(dx * dx + dy * dy + dz * dz) / speed_m_s
        if chord < min_segment_s:  # np.maximum: a NaN stays NaN
            chord = min_segment_s
        t = arc_m / speed_m_s
        lo = 0.8 * chord
        hi = 1.5 * chord
        # np.clip: max with the lower bound, then min with the upper, NaN kept.
        if not math.isnan(t) and not (t > lo):
            t = lo
        if not math.isnan(t) and not (t < hi):
            t = hi
        durations[i] = t
    return points, durations


@kernel
def sample_curvature_check(
    y: np.ndarray,
    durations_s: np.ndarray,
    kappa_lo: np.ndarray,
    kappa_hi: np.ndarray,
    bound_divisor: float,
) -> tuple[float, float]:
    """Worst ``|kappa|`` at the QP's samples and the worst excess over the bounds there
    (NaN if any sample's curvature is).

    ``y`` ``(M, 2 S, 2)`` holds the ``u`` derivatives of x and y at the samples, velocity
    and acceleration interleaved per sample; the curvature is
    :func:`gcs.planner.pieces.horizontal_curvature` of the time derivatives, and the
    excess at a sample ``max(kappa - hi, lo - kappa)`` with the bounds divided by
    ``bound_divisor`` (the rows' margin; 1.0 leaves them as they are).
    """
    M = y.shape[0]
    S = y.shape[1] // 2
    max_abs = 0.0
    worst = -math.inf
    for j in range(M):
        inv_T = 1.0 / durations_s[j]
        inv_T2 = inv_T * inv_T
        for s in range(S):
            vx = y[j, 2 * s, 0] * inv_T
            vy = y[j, 2 * s, 1] * inv_T
            ax = y[j, 2 * s + 1, 0] * inv_T2
            ay = y[j, 2 * s + 1, 1] * inv_T2
            s2 = vx * vx + vy * vy
            if s2 < 1e-12:  # np.maximum: a NaN stays NaN
                s2 = 1e-12
            kappa = (vx * ay - vy * ax) / (s2 * math.sqrt(s2))
            i = j * S + s
            above = kappa - kappa_hi[i] / bound_divisor
            below = kappa_lo[i] / bound_divisor - kappa
            excess = above if (above != above or above >= below) else below
            size = abs(kappa)
            if size != size or size > max_abs:
                max_abs = size
            if excess != excess or excess > worst:
                worst = excess
            if max_abs != max_abs:
                return math.nan, math.nan
    return max_abs, worst


@kernel
def structure_inputs(
    durations_s: np.ndarray,
    points_enu_m: np.ndarray,
    states: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    exponents: np.ndarray,
    feature_idx: np.ndarray,
    features: np.ndarray,
    src: np.ndarray,
    src_idx: np.ndarray,
    Y: np.ndarray,
) -> None:
    """The duration features and the local sources of :meth:`LegQP._structure`, in place.

    The features are the powers ``exponents`` (1, 2, 3) of ``rho_j = T_j / T_{j-1}``,
    ``T_0`` and ``T_{M-1}``, scattered to ``features`` by ``feature_idx``; the sources,
    the points and the six boundary vectors ``states`` (the start's v, a, j, then the
    end's), gathered by ``src_idx`` into the lower right block of ``Y``. The powers are
    the C library's ``pow``, as numpy's are (the exponents come in as an array, so no
    power is turned into products).
    """
    M = durations_s.shape[0]
    base = np.empty(M + 1)
    for j in range(M - 1):
        base[j] = durations_s[j + 1] / durations_s[j]
    base[M - 1] = durations_s[0]
    base[M] = durations_s[M - 1]
    flat = features.reshape(-1)
    n_exp = exponents.shape[0]
    for b in range(M + 1):
        for e in range(n_exp):
            flat[feature_idx[b * n_exp + e]] = base[b] ** exponents[e]
    src[: M + 1] = points_enu_m
    # One by one: the six arrays may differ in type (a read-only one, say).
    src[M + 1] = states[0]
    src[M + 2] = states[1]
    src[M + 3] = states[2]
    src[M + 4] = states[3]
    src[M + 5] = states[4]
    src[M + 6] = states[5]
    d = Y.shape[1] - src_idx.shape[1]
    for j in range(M):
        for s in range(src_idx.shape[1]):
            row = src_idx[j, s]
            for c in range(src.shape[1]):
                Y[j, d + s, d + c] = src[row, c]


@kernel
def cost_weights(
    inv_durations: np.ndarray, mean_s: float, powers: np.ndarray, accel_weight: float
) -> np.ndarray:
    """``(T_mean / T_j) ** powers`` per segment (``T_mean`` times ``1 / T_j``), the second
    column times ``accel_weight`` (the weights of :meth:`LegQP._cost_values`), ``(M, 2)``."""
    M = inv_durations.shape[0]
    r = np.empty((M, 2))
    for j in range(M):
        x = mean_s * inv_durations[j]
        r[j, 0] = x ** powers[0]
        r[j, 1] = (x ** powers[1]) * accel_weight
    return r


@kernel
def cost_scatter(
    local: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    length: int,
    p_gather: np.ndarray,
    p_nnz: int,
) -> tuple[np.ndarray, np.ndarray]:
    """P's values and q from the per-segment products: ``np.bincount(dst, weights=
    local.ravel()[src])`` (summed in the order of ``src``), then P's gathered by
    ``p_gather`` and q, the values from ``p_nnz`` on."""
    flat = local.ravel()
    vals = np.zeros(length)
    for i in range(src.shape[0]):
        vals[dst[i]] += flat[src[i]]
    px = np.empty(p_gather.shape[0])
    for i in range(p_gather.shape[0]):
        px[i] = vals[p_gather[i]]
    return px, vals[p_nnz:].copy()


@kernel
def curvature_bounds(
    kappa_s: np.ndarray,
    C: np.ndarray,
    d: int,
    kappa_lo: np.ndarray,
    row_scale: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> None:
    """The curvature rows' bounds, in place in ``lo`` and ``hi`` (their first ``N``):
    the constant part ``-2 kbar - g . y(K)`` moved to both sides (:meth:`LegQP._row_values`).
    ``C`` is the rows' values, ``(M, 2 S, W)``: sample ``i``'s two axes at rows ``2 i``
    and ``2 i + 1`` of its segment; K's x and y are columns ``d`` and ``d + 1``."""
    S2 = C.shape[1]
    S = S2 // 2
    for i in range(kappa_s.shape[0]):
        j = i // S
        s = i % S
        offset = -2.0 * kappa_s[i] - C[j, 2 * s, d] - C[j, 2 * s + 1, d + 1]
        lo[i] = kappa_lo[i] * row_scale[i] + offset
        hi[i] = offset + 1.0


@kernel
def steepest_slope(d_enu_m: np.ndarray, run_m: np.ndarray) -> float:
    """``max(|dz| / max(run, 1e-9))`` over the steps ``d_enu_m`` ``(N, 3)`` with their
    horizontal lengths ``run_m``, 0 for no step and NaN if any ratio is (``np.max`` with
    ``initial=0``)."""
    steepest = 0.0
    for i in range(d_enu_m.shape[0]):
        run = run_m[i]
        if run < 1e-9:  # np.maximum: a NaN stays NaN
            run = 1e-9
        ratio = abs(d_enu_m[i, 2]) / run
        if math.isnan(ratio):
            return ratio
        if ratio > steepest:
            steepest = ratio
    return steepest


@kernel
def divide_by_powers(
    d0: np.ndarray, d1: np.ndarray, d2: np.ndarray, d3: np.ndarray, durations_s: np.ndarray
) -> tuple[bool]:
    """``d_r / T**r`` per segment, in place, as numpy divides by ``T**r``: ``T**0`` is 1,
    ``T**2`` numpy's square ``T * T``, ``T**3`` the C library's ``pow``. Leaves every
    array as it is and says False where a power is zero (numpy's infinities there, not
    Python's ``ZeroDivisionError``, are the caller's)."""
    three = 3.0
    M = durations_s.shape[0]
    for j in range(M):
        T = durations_s[j]
        if T == 0.0 or T * T == 0.0 or T**three == 0.0:
            return (False,)
    for j in range(M):
        T = durations_s[j]
        T2 = T * T
        T3 = T**three
        for i in range(d0.shape[1]):
            for c in range(d0.shape[2]):
                d0[j, i, c] = d0[j, i, c] / 1.0
        for i in range(d1.shape[1]):
            for c in range(d1.shape[2]):
                d1[j, i, c] = d1[j, i, c] / T
        for i in range(d2.shape[1]):
            for c in range(d2.shape[2]):
                d2[j, i, c] = d2[j, i, c] / T2
        for i in range(d3.shape[1]):
            for c in range(d3.shape[2]):
                d3[j, i, c] = d3[j, i, c] / T3
    return (True,)


#: Below this squared speed (per unit of ``u``) a curvature row is dropped.
_DEGENERATE_SPEED2 = 1e-6


@kernel
def curvature_rows(
    y: np.ndarray, col: int, row_scale: np.ndarray, g_idx: np.ndarray, g_rows: np.ndarray
) -> np.ndarray:
    """:func:`gcs.planner.leg_qp.scaled_curvature_rows` of the linearisation's velocity and
    acceleration, with its gradients scattered into the block-diagonal ``g_rows`` in place
    (``g_rows.reshape(-1)[g_idx] = grad.view(float).ravel()``); returns the scaled
    curvature ``kappa_s``.

    ``y`` ``(M, 2 S, W)`` holds the ``u`` derivatives per sample (velocity, acceleration
    interleaved) of every column; the linearisation's x and y are columns ``col`` and
    ``col + 1`` (paper eq. curvature, DESIGN 3). The complex arithmetic of the numpy form
    is written out in its real and imaginary parts as numpy computes them: its complex
    products fused (``re = fma(ar, br, -(ai bi))``, ``im = fma(ar, bi, ai br)``), a real
    factor as ``w + 0j``, and ``-1j`` as Python's ``complex(-0.0, -1.0)``, so that even the
    signs of the zeros of a dropped row are numpy's.
    """
    M = y.shape[0]
    S = y.shape[1] // 2
    n = M * S
    kappa_s = np.empty(n)
    flat = g_rows.reshape(-1)
    for i in range(n):
        j = i // S
        s = i % S
        vr = y[j, 2 * s, col]
        vi = y[j, 2 * s, col + 1]
        ar = y[j, 2 * s + 1, col]
        ai = y[j, 2 * s + 1, col + 1]
        ci = -vi  # the conjugate of v: (vr, -vi)
        s2 = _fma(vr, vr, -(ci * vi))
        # (s2 > X) / np.maximum(s2, X), the bool as 1.0 or 0.0
        floor = s2 if (s2 >= _DEGENERATE_SPEED2 or math.isnan(s2)) else _DEGENERATE_SPEED2
        inv_s2 = (1.0 if s2 > _DEGENERATE_SPEED2 else 0.0) / floor
        w = (row_scale[i] * inv_s2) * math.sqrt(inv_s2)
        k = _fma(vr, ai, ci * ar) * w
        kappa_s[i] = k
        # [a, v] * (w + 0j)
        g0r = _fma(ar, w, -(ai * 0.0))
        g0i = _fma(ar, 0.0, ai * w)
        g1r = _fma(vr, w, -(vi * 0.0))
        g1i = _fma(vr, 0.0, vi * w)
        # times [-1j, 1j]: -1j is (-0.0, -1.0), 1j is (0.0, 1.0)
        h0r = _fma(g0r, -0.0, -(g0i * -1.0))
        h0i = _fma(g0r, -1.0, g0i * -0.0)
        h1r = _fma(g1r, 0.0, -(g1i * 1.0))
        h1i = _fma(g1r, 1.0, g1i * 0.0)
        # the first minus (3 kappa_s / |v|^2 + 0j) * v
        c = (3.0 * k) * inv_s2
        tr = _fma(c, vr, -(0.0 * vi))
        ti = _fma(c, vi, 0.0 * vr)
        flat[g_idx[4 * i]] = h0r - tr
        flat[g_idx[4 * i + 1]] = h0i - ti
        flat[g_idx[4 * i + 2]] = h1r
        flat[g_idx[4 * i + 3]] = h1i
    return kappa_s


@kernel
def all_finite(values: np.ndarray) -> bool:
    """``np.all(np.isfinite(values))``."""
    for x in values.ravel():  # noqa: SIM110 (a loop: no generator for all() in a kernel)
        if not math.isfinite(x):
            return False
    return True


@kernel
def all_below(values: np.ndarray, bound: float) -> bool:
    """Every ``|value|`` below ``bound`` (so finite, and so is their sum when ``bound``
    times their count is finite); False for a NaN."""
    for x in values.ravel():  # noqa: SIM110 (a loop: no generator for all() in a kernel)
        if not (abs(x) < bound):
            return False
    return True


@kernel
def all_finite_4(p: np.ndarray, v: np.ndarray, a: np.ndarray, j: np.ndarray) -> bool:
    """``np.all(np.isfinite(x))`` of four arrays (a reference sample's p, v, a, j)."""
    return all_finite(p) and all_finite(v) and all_finite(a) and all_finite(j)


@kernel
def gather_unknowns(x: np.ndarray, z_idx: np.ndarray, Z: np.ndarray) -> None:
    """``Z[:, :d, :] = x_pad[z_idx]`` with ``x_pad`` the unknowns ``x`` and a zero after
    them (a padding index is ``len(x)``), in place: the unknowns of each segment's
    dependencies, for :meth:`LegQP._control_points`."""
    nz = x.shape[0]
    for j in range(z_idx.shape[0]):
        for a in range(z_idx.shape[1]):
            for c in range(z_idx.shape[2]):
                i = z_idx[j, a, c]
                Z[j, a, c] = x[i] if i < nz else 0.0


@kernel
def eased_bound(taus: np.ndarray, slope: float, offset: float, floor: float) -> np.ndarray:
    """``np.maximum(taus * slope + offset, floor)``: a bound eased along a line in
    ``tau`` near a leg's end (:meth:`LegSolver.bounds_at`)."""
    out = np.empty(taus.shape[0])
    for i in range(taus.shape[0]):
        line = taus[i] * slope + offset
        out[i] = line if (line >= floor or math.isnan(line)) else floor
    return out


@functools.cache
def load() -> None:
    """Every kernel called once on small arrays of the types the planner gives them.

    A process loads each kernel's machine code from the disk cache on its first call
    (some milliseconds each; the compilation itself after a change of this file): done
    here when a solver is made, a flight's first replans do not pay it in the 10 Hz loop.
    Types other than these (a read-only array where these are writable) load on first use.
    """
    f3 = np.zeros((1, 4, 3))
    f1 = np.ones(2)
    i1 = np.zeros(1, dtype=np.int64)
    ro = np.ones(2)
    ro.setflags(write=False)
    all_finite(f3)
    all_below(np.zeros(3), 1.0)
    gather_unknowns(np.zeros(3), np.zeros((1, 2, 3), dtype=np.int64), np.zeros((1, 5, 3)))
    eased_bound(np.ones(2), 1.0, 0.0, 0.5)
    all_finite_4(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    arc_table(f3, np.ones((1, 5, 3)), np.ones(1), np.ones(5))
    cost_scatter(f3, i1, i1, 1, i1, 0)
    cost_weights(np.ones(1), 1.0, np.ones(2), 1.0)
    y = np.ones((1, 4, 8))
    curvature_bounds(np.zeros(2), y, 0, f1, f1, np.zeros(2), np.zeros(2))
    for rows in (y[:, :, 2:], y[:, :, :2].copy()):  # a slice, and a one-segment leg's
        curvature_rows(rows, 0, f1, np.arange(8), np.zeros((1, 4, 2)))
    divide_by_powers(
        np.zeros((1, 4, 3)), np.zeros((1, 3, 3)), f3[:, :2].copy(), f3[:, :1].copy(), np.ones(1)
    )
    ctrl = np.zeros((2, 4, 3))
    linearisation_ctrl(ctrl, 1, 0.5, False)
    replan_segments(np.zeros(3), np.zeros((2, 3)), 1, np.array([0.0, 1.0]), 0.5, 1.0, 0.1)
    v = np.ones((1, 4, 2))
    for lo, hi in ((f1, f1), (ro, ro), (ro, f1), (f1, ro)):
        sample_curvature_check(v, np.ones(1), lo, hi, 1.0)
    steepest_slope(np.zeros((1, 3)), np.ones(1))
    zero = np.zeros(3)
    structure_inputs(
        np.ones(1),
        np.zeros((2, 3)),
        (zero, zero, zero, zero, zero, zero),
        np.ones(3),
        np.arange(6),
        np.zeros((1, 1, 10)),
        np.zeros((9, 3)),
        np.full((1, 9), 8, dtype=np.int64),
        np.zeros((1, 17, 11)),
    )
