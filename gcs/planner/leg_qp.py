"""The leg QP: minimum-jerk piecewise Bernstein legs by OSQP (paper Sec. IV-A/B, DESIGN 3).

A leg through points ``P_0 .. P_M`` is ``M`` Bernstein segments of degree ``n`` with their
own durations ``T_j``. The paper's equality constraints are all satisfied by
construction, so the QP that OSQP sees holds only the curvature rows:

- position at every point: the end control points of each segment *are* the points;
- start and end velocity, acceleration and jerk ("Endpoint constraint"): the first and
  last three control points of the leg follow from them;
- continuity of velocity, acceleration and jerk at every junction ("Continuity
  Constraints"): the first three control points of each segment follow from the last
  three of the segment before (the r-th forward difference at the start equals
  ``(T_j / T_{j-1})^r`` times the r-th backward difference at the end).

The remaining control points are the unknowns ``z``; every control point is an affine
function of at most three of them, so the cost (jerk, plus a little acceleration)
stays banded and the curvature rows stay sparse. Waypoints and C3 continuity then hold
to rounding error, whatever OSQP's tolerance, and the QP is a third of the size.

Linearised curvature rows at sample times (eq. curvature) couple x and y; at the same
samples, linearised flight-path-angle rows bound the climb and the descent (an addition
to the paper: its missions are flown level) and couple z with x and y. Each structure
(segment count, degree, samples) is one OSQP problem set up once; every solve only
updates vectors and matrix values in place with the sparsity pattern fixed (would-be
zeros stored explicitly), so OSQP warm-starts from the previous solution.

A replan runs at 10 Hz on small legs, where numpy's fixed cost per call, not the
arithmetic, is what the assembly costs. So each segment's control points are written
as one matrix that is linear in ten features of the durations (``1``, ``rho^k`` with
``rho = T_j / T_{j-1}``, and ``T_0^k``, ``T_{M-1}^k`` for the end states), and the
assembly is a handful of batched products on arrays laid out once per structure.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from math import comb, factorial, isfinite

import numpy as np
import osqp
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gcs.core.reference import FlatState

from . import bernstein, kernels

OSQP_INFINITY = 1e30
#: Weight (s^2) of the acceleration term beside the jerk. Minimum jerk alone unwinds a
#: loiter's turn slowly and lets the curve carry it on for a long way; a little
#: acceleration cost straightens legs (1 s^2 of weight against 4-s segments' jerk is
#: small). 0.5 halved the swing off the chord of 250-450 m segments against 0.01.
ACCEL_WEIGHT_S2 = 0.5

_OK_STATUS = {"solved", "solved inaccurate", "solved (direct)"}


class _Solver:
    """OSQP with the least overhead per call.

    ``osqp.OSQP.update``/``solve`` wrap the compiled solver and, on every call, clip the
    bounds, keep a derivative cache and copy every info field into a namespace: about a
    tenth of a millisecond, as much as OSQP's own solve of a small leg. The compiled
    object (``OSQP._solver`` in osqp 1.x) is driven directly when it is there, with the
    public interface as the fallback.
    """

    def __init__(self, prob: osqp.OSQP) -> None:
        self._prob = prob
        ext = getattr(prob, "_solver", None)
        needed = ("update_data_vec", "update_data_mat", "solve", "info", "solution")
        self._ext = ext if ext is not None and all(hasattr(ext, a) for a in needed) else None

    def update(
        self,
        q: np.ndarray,
        l: np.ndarray,
        u: np.ndarray,
        Px: np.ndarray,
        Ax: np.ndarray | None = None,
    ) -> None:
        if self._ext is None:
            kwargs: dict[str, np.ndarray] = {"q": q, "l": l, "u": u, "Px": Px}
            if Ax is not None:
                kwargs["Ax"] = Ax
            self._prob.update(**kwargs)
            return
        self._ext.update_data_vec(q=q, l=l, u=u)
        self._ext.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)

    def solve(self) -> tuple[np.ndarray | None, str, int, float]:
        """Solution, status text, iterations and OSQP's own run time (s)."""
        if self._ext is None:
            res = self._prob.solve(raise_error=False)
            return res.x, str(res.info.status), int(res.info.iter), float(res.info.run_time)
        self._ext.solve()
        info = self._ext.info
        return self._ext.solution.x, str(info.status), int(info.iter), float(info.run_time)


@dataclass(frozen=True)
class Linearisation:
    """Where the curvature rows are linearised, and the bounds they enforce.

    ``ctrl`` is the solution the rows are linearised around (paper Sec. IV-B), as control
    points of this structure's ``M`` segments, shape ``(M, n + 1, 3)``, timed by the
    durations of the solve. ``kappa_lo < 0 < kappa_hi`` are the curvature bounds (1/m)
    at the structure's ``M * S`` samples; ``slope_lo < 0 < slope_hi`` bound the
    flight-path angle there as ``tan(gamma) = v_z / |v_xy|`` (descent and climb).
    ``curvature=False`` keeps only the climb rows (the fallback when the curvature rows
    make the QP infeasible: a leg that banks more is flyable, one that climbs more is
    not); ``slope_lo=None`` drops the climb rows.
    """

    ctrl: np.ndarray
    kappa_lo: np.ndarray
    kappa_hi: np.ndarray
    slope_lo: np.ndarray | None = None
    slope_hi: np.ndarray | None = None
    curvature: bool = True


@dataclass(frozen=True)
class QPResult:
    """Control points ``(M, n + 1, 3)`` and what OSQP said about them."""

    ctrl: np.ndarray
    status: str
    iterations: int
    osqp_s: float
    ok: bool


def scaled_curvature_rows(va: np.ndarray, row_scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Curvature at the linearisation point and its gradient, both times ``row_scale``.

    ``va`` holds the horizontal velocity and acceleration as complex numbers
    (``v = vx + i vy``), shape ``(..., 2)``. ``kappa = (vx ay - vy ax) / |v|^3`` (DESIGN 3,
    paper eq. curvature); its gradient with respect to ``[v, a]``, returned as complex
    numbers ``[d/dvx + i d/dvy, d/dax + i d/day]``, is ``d kappa / d v = -i a / |v|^3 -
    3 kappa v / |v|^2`` and ``d kappa / d a = i v / |v|^3``. Where the linearisation
    does not move (speed below 1 mm per unit of ``u``) curvature says nothing and its
    gradient is unbounded, so the row is dropped: zero, and zero curvature. Complex
    arithmetic halves the numpy calls, which is what this costs at 10 Hz.
    """
    v, a = va[..., 0], va[..., 1]
    vc = v.conjugate()
    s2 = (vc * v).real
    inv_s2 = (s2 > _DEGENERATE_SPEED2) / np.maximum(s2, _DEGENERATE_SPEED2)
    w = row_scale * inv_s2 * np.sqrt(inv_s2)
    kappa_s = (vc * a).imag * w
    grad = va[..., ::-1] * w[..., None] * _MINUS_I_PLUS_I
    grad[..., 0] -= (3.0 * kappa_s * inv_s2) * v
    return kappa_s, grad


_MINUS_I_PLUS_I = np.array([-1j, 1j])
_DEGENERATE_SPEED2 = 1e-6


@functools.cache
def _curvature_kernel_is_numpys() -> bool:
    """Whether :func:`~gcs.planner.kernels.curvature_rows` gives the bits of
    :func:`scaled_curvature_rows` here, checked once on rows of every kind.

    The kernel writes numpy's complex products out as fused multiply-adds, which is how
    numpy computes them where the CPU has FMA (its AVX2 and AVX-512 loops); a numpy
    built or dispatched without them rounds each product, and there the numpy form is
    kept, so the rows are numpy's wherever the planner runs.
    """
    rng = np.random.default_rng(0)
    # Laid out as _row_values passes them: a slice of the products, G of three axes.
    products = rng.standard_normal((4, 40, 5)) * 10.0
    y = products[:, :32]
    y[1, ::2] *= 1e-4  # dropped rows: the signs of their zeros count too
    y[2, ::4, 3] = 0.0
    y[2, 2::4, 4] = -0.0
    y[3] *= rng.uniform(1e-3, 1e3, (32, 1))
    row_scale = 1.0 / rng.uniform(0.005, 0.05, 64)
    va = np.ascontiguousarray(y[:, :, 3:5]).view(np.complex128).reshape(-1, 2)
    kappa_s, grad = scaled_curvature_rows(va, row_scale)
    flat = np.zeros(4 * 64)
    got = kernels.curvature_rows(y, 3, row_scale, np.arange(4 * 64), flat.reshape(4, 8, 8))
    return bool(
        np.array_equal(kappa_s.view(np.int64), got.view(np.int64))
        and np.array_equal(grad.view(np.int64).ravel(), flat.view(np.int64))
    )


def scaled_slope_rows(
    v_lin: np.ndarray, row_scale: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flight-path-angle rows at the linearisation's velocities ``v_lin`` ``(N, 3)``.

    ``f(v) = v_z / |v_xy| = tan(gamma)`` is linearised like the curvature (paper eq.
    curvature): ``f(v) ~ f_bar + grad . (v - v_bar)`` with ``grad = [-f_bar h_x, -f_bar
    h_y, 1] / |v_bar_xy|`` (``h`` the unit horizontal direction of ``v_bar``). ``f`` is
    homogeneous of degree 0, so ``grad . v_bar = 0`` and the row is ``f_bar + grad . v``;
    where it binds (``f_bar`` at the bound) it is exactly ``v_z <= tan(gamma_max) h . v_xy``,
    and ``h . v_xy <= |v_xy|``, so it is on the safe side. Like curvature the ratio is
    geometric, so ``u`` derivatives give it without the durations. Returns ``f_bar``, the
    gradient times ``row_scale`` ``(N, 3)``, and which rows are kept (a linearisation
    that does not move horizontally says nothing about the angle).
    """
    h2 = v_lin[:, 0] * v_lin[:, 0] + v_lin[:, 1] * v_lin[:, 1]
    keep = h2 > _DEGENERATE_SPEED2
    inv_h = keep / np.sqrt(np.maximum(h2, _DEGENERATE_SPEED2))
    slope = v_lin[:, 2] * inv_h
    grad = np.empty_like(v_lin)
    w = row_scale * inv_h
    grad[:, 0] = -slope * v_lin[:, 0] * inv_h * w
    grad[:, 1] = -slope * v_lin[:, 1] * inv_h * w
    grad[:, 2] = w
    return slope, grad, keep


def sample_parameters(samples_per_segment: int) -> np.ndarray:
    """Sample positions ``u`` inside each segment (never at a junction, where they'd repeat)."""
    return (np.arange(samples_per_segment) + 0.5) / samples_per_segment


#: Duration features per segment: 1, rho^1..3, T_0^1..3 (first segment), T_{M-1}^1..3 (last).
_N_FEATURES = 10
#: Local sources of a segment's constants: P_{j-1}, P_j, P_{j+1}, the start's v, a, j, the
#: end's v, a, j (zero rows where a segment has no such source).
_N_SOURCES = 9


class LegQP:
    """One OSQP problem for legs of ``n_segments`` segments of degree ``degree``.

    ``slope_rows=False`` leaves the climb rows out: a level leg (its points at one
    altitude, level at both ends) stays level by itself, since minimum jerk with every
    vertical condition zero is ``z = const``, and the rows would only cost OSQP time.

    Not thread-safe (one OSQP workspace): :class:`~gcs.planner.legs.LegSolver` serialises.
    """

    #: None when both ends' states fix every control point (nothing to solve).
    _solver: _Solver | None

    def __init__(
        self,
        n_segments: int,
        degree: int,
        samples_per_segment: int,
        accel_weight_s2: float = ACCEL_WEIGHT_S2,
        slope_rows: bool = True,
    ) -> None:
        if degree < 7:
            raise ValueError("degree must be at least 7 to hold v, a and jerk at both ends")
        self.M = n_segments
        self.n = degree
        self.S = samples_per_segment
        self.accel_weight_s2 = float(accel_weight_s2)
        self.slope_rows = bool(slope_rows)
        self._c = np.array([factorial(degree) / factorial(degree - k) for k in range(4)])
        self._build_parameterisation()
        self._build_structure_basis()
        self._build_curvature_rows()
        if self.nz_axis == 0:
            # Degree 7 on a single segment: both ends' states fix every control point.
            self._solver = None
            return
        self._build_cost()
        self._setup_solver()

    # ------------------------------------------------------------------ structure
    def _build_parameterisation(self) -> None:
        """Which control points are unknowns, and what the others depend on.

        Per segment the local dependency vector is ``[own unknowns..., the previous
        segment's c[n-1], c[n-2], c[n-3]]`` padded to ``d = n - 1`` entries; ``D[j]``
        holds their indices into one axis's unknowns (``nz_axis`` for padding).
        """
        M, n = self.M, self.n
        free: list[list[int]] = []
        for j in range(M):
            hi = n - 4 if j == M - 1 else n - 1
            free.append(list(range(4, hi + 1)))
        offsets = np.concatenate([[0], np.cumsum([len(f) for f in free])])
        self.nz_axis = int(offsets[-1])
        self.nz = 3 * self.nz_axis
        self.d = d = n - 1
        D = np.full((M, d), self.nz_axis, dtype=np.int64)
        self._L_static = np.zeros((M, n + 1, d))
        zindex: dict[tuple[int, int], int] = {}
        for j in range(M):
            for col, i in enumerate(free[j]):
                D[j, col] = offsets[j] + col
                self._L_static[j, i, col] = 1.0
                zindex[(j, i)] = int(D[j, col])
        # Columns of the previous segment's last three points, for junction rows.
        self._prev_cols = np.zeros((M, 3), dtype=np.int64)
        for j in range(1, M):
            base = len(free[j])
            for k, i in enumerate((n - 1, n - 2, n - 3)):
                D[j, base + k] = zindex[(j - 1, i)]
                self._prev_cols[j, k] = base + k
        self._D = D
        self._n_deps = np.array([len(free[j]) + (3 if j else 0) for j in range(M)])
        # Segment and position along it of every unknown: the unknowns are offsets from
        # the straight chord, so they stay metres whatever the leg's size (absolute
        # positions make OSQP's cost scaling shrink P until ADMM crawls).
        self._z_seg = np.zeros(self.nz_axis, dtype=np.int64)
        self._z_frac = np.zeros(self.nz_axis)
        for (j, i), z in zindex.items():
            self._z_seg[z] = j
            self._z_frac[z] = i / n

    def _build_structure_basis(self) -> None:
        """Every segment's ``[L_j | G_j]`` as a linear map of its duration features.

        Control points are ``c_j = L_j (z_j + zref_j) + G_j src_j``: ``z_j`` the segment's
        dependencies among the unknowns, ``zref_j`` their chord reference, ``src_j`` the
        local sources. ``L_j`` holds ``rho^k`` in its junction rows (equal r-th
        differences scaled by ``rho^r``); ``G_j`` holds ``(1 + rho)^i``, which is a
        polynomial in ``rho`` too, and the end states as k-th differences,
        ``x^(k) T^k (n - k)! / n!``. The chord reference is linear in the points, so it
        folds into ``G_j``.
        """
        M, n, d = self.M, self.n, self.d
        #: Columns of [L_j | K_j | the linearisation's x, y, z].
        self._W = d + 6
        LB = np.zeros((M, _N_FEATURES, n + 1, d))
        GB = np.zeros((M, _N_FEATURES, n + 1, _N_SOURCES))
        LB[:, 0] = self._L_static
        # c[i] <- c_prev[n-1-k] for (i, k), with coefficients of rho, rho^2, rho^3.
        junction = {
            (1, 0): (-1, 0, 0),
            (2, 0): (-2, -2, 0),
            (2, 1): (0, 1, 0),
            (3, 0): (-3, -6, -3),
            (3, 1): (0, 3, 3),
            (3, 2): (0, 0, -1),
        }
        for j in range(M):
            GB[j, 0, 0, 1] = 1.0  # c[0] = P_j
            GB[j, 0, n, 2] = 1.0  # c[n] = P_{j+1}
            if j > 0:
                for (i, k), coef in junction.items():
                    LB[j, 1:4, i, self._prev_cols[j, k]] = coef
                for i in (1, 2, 3):  # P_j (1 + rho)^i
                    for m in range(i + 1):
                        GB[j, m, i, 1] += comb(i, m)
        for i in (1, 2, 3):
            GB[0, 0, i, 1] += 1.0  # c_0[i] = P_0 + sum_k C(i, k) x^(k) T_0^k / c_k
            for k in range(1, i + 1):
                GB[0, 3 + k, i, 2 + k] += comb(i, k) / self._c[k]
            GB[M - 1, 0, n - i, 2] += 1.0  # c[n-i] = P_M + sum_k C(i,k) (-1)^k x^(k) T^k / c_k
            for k in range(1, i + 1):
                GB[M - 1, 6 + k, n - i, 5 + k] += comb(i, k) * (-1) ** k / self._c[k]
        # Chord reference of each dependency, from the local points P_{j-1}, P_j, P_{j+1}.
        FD = np.zeros((M, d, 3))
        for j in range(M):
            for a in range(self._n_deps[j]):
                z = self._D[j, a]
                col = self._z_seg[z] - j + 1
                FD[j, a, col] = 1.0 - self._z_frac[z]
                FD[j, a, col + 1] += self._z_frac[z]
        GB[:, :, :, 0:3] += LB @ FD[:, None]
        self._LGB = np.concatenate([LB, GB], axis=3).reshape(M, _N_FEATURES, -1)
        self._features = np.zeros((M, 1, _N_FEATURES))
        self._features[:, 0, 0] = 1.0
        # The features' bases rho_1..rho_{M-1}, T_0, T_{M-1}; their powers scatter to f.
        f_idx = np.ravel_multi_index(
            (
                np.repeat(np.r_[np.arange(1, M), 0, M - 1], 3),
                np.zeros(3 * (M + 1), dtype=np.int64),
                np.r_[np.tile([1, 2, 3], M - 1), 4, 5, 6, 7, 8, 9],
            ),
            self._features.shape,
        )
        self._feature_idx = f_idx
        self._k123 = np.array([1.0, 2.0, 3.0])
        # Sources: the points, the start's v, a, j, the end's v, a, j, and a zero row.
        self._src = np.zeros((M + 8, 3))
        zero = M + 7
        idx = np.full((M, _N_SOURCES), zero, dtype=np.int64)
        for j in range(M):
            idx[j, :3] = (j - 1 if j else zero, j, j + 1)
        idx[0, 3:6] = (M + 1, M + 2, M + 3)
        idx[M - 1, 6:9] = (M + 4, M + 5, M + 6)
        self._src_idx = idx
        # [[I, 0], [0, src_j]]: one product makes [L_j | K_j] from [L_j | G_j].
        self._Y = np.zeros((M, d + _N_SOURCES, d + 3))
        self._Y[:, :d, :d] = np.eye(d)
        # [L_j | K_j | the linearisation's x, y, z]: the rows evaluate all at once.
        self._E = np.zeros((M, n + 1, self._W))
        # [z_j; I]: one product makes the control points from [L_j | K_j].
        self._Z = np.zeros((M, d + 3, 3))
        self._Z[:, d:, :] = np.eye(3)
        axis = np.arange(3)
        padded = np.equal(self._D, self.nz_axis)
        self._Z_idx = np.where(
            padded[:, :, None], self.nz, self._D[:, :, None] + axis * self.nz_axis
        )

    def _build_cost(self) -> None:
        """Cost and linear term as one scatter of per-segment products into P and q."""
        n, M, d = self.n, self.M, self.d
        # Scaled to unit size: the raw matrices hold entries near 1e5 for degree 9,
        # which slows OSQP down (rho adapts too slowly). The 2 is the QP's 1/2 x'Px.
        Qj = bernstein.jerk_cost_matrix(n)
        scale = np.abs(Qj).max()
        D2 = bernstein.derivative_matrix(n, 2)
        Qa = D2.T @ bernstein.gram(n - 2) @ D2
        # One static stack multiplies [L | K | linearisation] per segment for both the
        # cost and the curvature rows: [B12; 2 Q_j; 2 Q_a].
        self._stack = np.vstack([self._B12, 2.0 * Qj / scale, 2.0 * Qa / scale])
        self._products = np.empty((M, self._stack.shape[0], self._W))
        width = self._W  # local products are (d, W): P's block beside q's columns
        rows, cols, p_src, q_src, q_dst = [], [], [], [], []
        for j in range(M):
            deps = self._D[j, : self._n_deps[j]]
            for a, za in enumerate(deps):
                for b, zb in enumerate(deps):
                    if za <= zb:
                        rows.append(za)
                        cols.append(zb)
                        p_src.append((j * d + a) * width + b)
                for axis in range(3):
                    q_src.append((j * d + a) * width + d + axis)
                    q_dst.append(axis * self.nz_axis + za)
        # Entries shared by two segments' blocks are summed: find unique (row, col).
        flat = np.array(rows) * self.nz_axis + np.array(cols)
        uniq, inverse = np.unique(flat, return_inverse=True)
        self._P_axis_rows = uniq // self.nz_axis
        self._P_axis_cols = uniq % self.nz_axis
        self._P_nnz_axis = uniq.size
        self._cost_src = np.concatenate([p_src, q_src]).astype(np.int64)
        self._cost_dst = np.concatenate([inverse, uniq.size + np.array(q_dst)]).astype(np.int64)
        self._cost_len = uniq.size + self.nz

    def _build_curvature_rows(self) -> None:
        n, S, M = self.n, self.S, self.M
        u = sample_parameters(S)
        self.u_samples = u
        self._u_minus_1 = u - 1.0
        # Sample times are linear in the durations: for small legs one product is cheaper
        # than the cumulative sum and broadcasts (and the matrix stays small).
        self._taus_map = None
        if M <= _TAUS_MAP_MAX_SEGMENTS:
            W = np.tril(np.ones((M, M)), -1)[:, None, :] + np.eye(M)[:, None, :] * u[:, None]
            self._taus_map = W.reshape(M * S, M)
        self.n_kappa = M * S
        # Velocity and acceleration bases interleaved per sample, so that one product
        # gives both and a sample's pair is adjacent (a complex number per axis pair).
        B12 = np.empty((2 * S, n + 1))
        B12[0::2] = bernstein.derivative_basis(n, 1, u)
        B12[1::2] = bernstein.derivative_basis(n, 2, u)
        self._B12 = B12
        W = self._W
        rows, cols, src = [], [], []
        for s in range(self.n_kappa):
            j = s // S
            for axis in (0, 1):
                for a in range(self._n_deps[j]):
                    rows.append(s)
                    cols.append(axis * self.nz_axis + self._D[j, a])
                    src.append((2 * s + axis) * W + a)
        # Climb rows after the curvature rows, at every SLOPE_STRIDE-th sample, over all
        # three axes; their values come after the curvature rows' in the gathered source.
        climb_base = self.n_kappa * 2 * W
        self._slope_samples = (
            np.arange(0, self.n_kappa).reshape(M, S)[:, SLOPE_OFFSET::SLOPE_STRIDE].ravel()
        )
        if not self.slope_rows:
            self._slope_samples = self._slope_samples[:0]
        self.n_slope = self._slope_samples.size
        for r, s in enumerate(self._slope_samples.tolist()):
            j = s // S
            for axis in (0, 1, 2):
                for a in range(self._n_deps[j]):
                    rows.append(self.n_kappa + r)
                    cols.append(axis * self.nz_axis + self._D[j, a])
                    src.append(climb_base + (3 * r + axis) * W + a)
        self.n_rows = self.n_kappa + self.n_slope
        self._A_rows = np.array(rows)
        self._A_cols = np.array(cols)
        self._A_src = np.array(src)
        self._A_values = np.empty(climb_base + self.n_slope * 3 * W)
        # Per segment, the gradients as one block-diagonal (2S, 2S) matrix: row (s, axis),
        # column (s, [v, a]). One product per segment instead of one per sample.
        self._G_rows = np.zeros((M, 2 * S, 2 * S))
        self._C = self._A_values[:climb_base].reshape(M, 2 * S, W)
        self._Cg = self._A_values[climb_base:].reshape(self.n_slope, 3, W)
        g = np.arange(self.n_kappa)
        seg, s_loc = g // S, g % S
        # The gradient's float layout is (k, axis).
        k_grid, axis_grid = np.meshgrid([0, 1], [0, 1], indexing="ij")
        self._G_idx = (
            seg[:, None, None] * (2 * S) ** 2
            + (2 * s_loc[:, None, None] + axis_grid) * (2 * S)
            + (2 * s_loc[:, None, None] + k_grid)
        ).ravel()
        self._minus_inf_rows = np.full(self.n_rows, -OSQP_INFINITY)
        self._plus_inf_rows = np.full(self.n_rows, OSQP_INFINITY)
        self._lo = np.empty(self.n_rows)
        self._hi = np.empty(self.n_rows)

    @staticmethod
    def _csc_permutation(
        rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]
    ) -> tuple[sp.csc_matrix, np.ndarray]:
        """CSC matrix with a fixed pattern, and where each COO entry lands in its data."""
        marker = np.arange(1, rows.size + 1, dtype=float)
        mat = sp.csc_matrix((marker, (rows, cols)), shape=shape)
        mat.sort_indices()
        if mat.nnz != rows.size:
            raise AssertionError("duplicate entries in a fixed sparsity pattern")
        perm = mat.data.astype(np.int64) - 1
        return mat, perm

    def _setup_solver(self) -> None:
        nza = self.nz_axis
        P_rows = np.concatenate([self._P_axis_rows + a * nza for a in range(3)])
        P_cols = np.concatenate([self._P_axis_cols + a * nza for a in range(3)])
        self._P, P_perm = self._csc_permutation(P_rows, P_cols, (self.nz, self.nz))
        # The three axes' blocks are identical and laid out one after the other in CSC
        # order, so one axis's values, in that axis's CSC order, tile to the whole.
        self._P_gather = np.tile(P_perm[: self._P_nnz_axis], 3)
        self._A, A_perm = self._csc_permutation(self._A_rows, self._A_cols, (self.n_rows, self.nz))
        self._A_gather = self._A_src[A_perm]
        T = np.ones(self.M)
        self._P.data[:] = self._objective(np.zeros((self.M + 1, 3)), T)[1]
        self._P.data[self._P.data == 0.0] = 1e-12
        self._A.data[:] = 1e-12
        prob = osqp.OSQP()
        prob.setup(
            self._P,
            np.zeros(self.nz),
            self._A,
            self._minus_inf_rows,
            self._plus_inf_rows,
            verbose=False,
            eps_abs=1e-6,
            eps_rel=1e-6,
            polishing=False,
            max_iter=20000,
            warm_starting=True,
            adaptive_rho=True,
        )
        self._solver = _Solver(prob)

    # ------------------------------------------------------------------ values
    def _structure(
        self,
        P: np.ndarray,
        T: np.ndarray,
        start: FlatState | None = None,
        end: FlatState | None = None,
    ) -> np.ndarray:
        """``[L_j | K_j]`` per segment, ``(M, n + 1, d + 3)``: control points are
        ``L_j z_j + K_j`` with ``z_j`` the segment's dependencies (offsets from the chord)."""
        M, d = self.M, self.d
        src = self._src
        if start is not None and end is not None:
            states = (
                start.v_enu_m_s,
                start.a_enu_m_s2,
                start.j_enu_m_s3,
                end.v_enu_m_s,
                end.a_enu_m_s2,
                end.j_enu_m_s3,
            )
        else:  # the boundary rows stay as they are
            states = (src[M + 1], src[M + 2], src[M + 3], src[M + 4], src[M + 5], src[M + 6])
        f = self._features
        # Features, sources and their gather into Y in one kernel; the products are numpy's.
        kernels.structure_inputs(
            T, P, states, self._k123, self._feature_idx, f, src, self._src_idx, self._Y
        )
        LK = self._E[:, :, : d + 3]
        np.matmul((f @ self._LGB).reshape(M, self.n + 1, -1), self._Y, out=LK)
        return LK

    def _objective(
        self,
        P: np.ndarray,
        T: np.ndarray,
        start: FlatState | None = None,
        end: FlatState | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``[L | K]``, P's values and q without curvature rows (set-up and checks)."""
        LK = self._structure(P, T, start, end)
        return LK, *self._cost_values(self._stack @ self._E, LK, T, 1.0 / T)

    def _cost_values(
        self, products: np.ndarray, LK: np.ndarray, T: np.ndarray, inv_T: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """P's values (CSC order) and q, from ``[L | K]`` and its products with the stack.

        The cost is the integral of squared jerk plus ``w_a`` times that of squared
        acceleration: per segment ``p^T Q_j p / T^5 + w_a p^T Q_a p / T^3``, here
        multiplied by ``T_mean^5`` so the numbers stay near one whatever the leg's length.
        With ``p = L z + K`` that is ``z^T (L^T Q L) z + 2 (L^T Q K)^T z`` per segment.
        """
        M, n = self.M, self.n
        Tm = sum(T.tolist()) / M
        r = kernels.cost_weights(inv_T, Tm, _COST_POWERS, self.accel_weight_s2 * Tm * Tm)
        QE = products[:, 2 * self.S :].reshape(M, 2, -1)  # (Q_j E, Q_a E) per segment
        QLK = (r[:, None, :] @ QE).reshape(M, n + 1, -1)
        local = LK[:, :, : self.d].transpose(0, 2, 1) @ QLK
        # np.bincount of the products into P's and q's entries, and P's gather, at once.
        return kernels.cost_scatter(
            local, self._cost_src, self._cost_dst, self._cost_len, self._P_gather, self._P_nnz_axis
        )

    def _row_values(
        self, products: np.ndarray, lin: Linearisation
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A's values (CSC order) and the rows' bounds, linearised around ``lin.ctrl``.

        Curvature row ``s``: ``lo <= kbar + g . (y(z) - ybar) <= hi`` with ``y = [v; a]``
        at the sample, affine in the unknowns (DESIGN 3), scaled by ``1 / hi`` so that
        every row is of unit size. Curvature is geometric: with ``v = x_u / T`` and ``a =
        x_uu / T^2`` the formula gives the same value from the ``u`` derivatives, and so
        does its linearisation (the chain rule scales ``g`` by exactly what it unscales
        ``y``), so the rows are built from ``u`` derivatives and no duration enters here.
        Climb row ``s`` (:func:`scaled_slope_rows`) is built the same way from the
        velocity alone. The linearisation's own x, y, z ride along as three more columns
        of the same product.
        """
        d, n_k = self.d, self.n_kappa
        lo, hi = self._lo, self._hi
        # u derivatives per sample of every column: L's, K's and the linearisation's x, y, z.
        y = products[:, : 2 * self.S]  # (M, 2S: (sample, [v, a]), column)
        C = self._C
        if lin.curvature:
            row_scale = 1.0 / lin.kappa_hi
            G = self._G_rows
            if _curvature_kernel_is_numpys():
                # scaled_curvature_rows of the linearisation's v and a (columns d + 3,
                # d + 4) with its gradients scattered into G: one kernel, the same bits.
                kappa_s = kernels.curvature_rows(y, d + 3, row_scale, self._G_idx, G)
            else:
                va = np.ascontiguousarray(y[:, :, d + 3 : d + 5]).view(np.complex128)
                kappa_s, grad = scaled_curvature_rows(va.reshape(-1, 2), row_scale)
                G.reshape(-1)[self._G_idx] = grad.view(float).ravel()
            np.matmul(G, y, out=C)
            # The constant part, moved to the bounds: g . ybar - kbar - g . y(K), where
            # g . ybar = -kbar (kappa is homogeneous of degree -2 in v and 1 in a: Euler's
            # theorem; a dropped row has g = 0 and kbar = 0, so it holds there too).
            kernels.curvature_bounds(kappa_s, C, d, lin.kappa_lo, row_scale, lo, hi)
        else:
            C.fill(0.0)
            lo[:n_k] = -OSQP_INFINITY
            hi[:n_k] = OSQP_INFINITY
        Cg = self._Cg
        if not self.n_slope:  # a level leg's QP: no climb rows to fill
            return self._A_values[self._A_gather], lo, hi
        if lin.slope_lo is not None and lin.slope_hi is not None:
            # Velocity of every column at the climb rows' samples.
            yv = y[:, 2 * SLOPE_OFFSET :: 2 * SLOPE_STRIDE, :].reshape(self.n_slope, self._W)
            slope_scale = 1.0 / lin.slope_hi
            slope, grad3, keep = scaled_slope_rows(yv[:, d + 3 : d + 6], slope_scale)
            np.multiply(grad3[:, :, None], yv[:, None, :], out=Cg)
            const = Cg[:, 0, d] + Cg[:, 1, d + 1] + Cg[:, 2, d + 2]
            # Rows say f_bar + grad . v(z) in [slope_lo, slope_hi], times 1 / slope_hi.
            base = slope * slope_scale + const
            lo[n_k:] = np.where(keep, lin.slope_lo * slope_scale - base, -OSQP_INFINITY)
            hi[n_k:] = np.where(keep, 1.0 - base, OSQP_INFINITY)
        else:
            Cg.fill(0.0)
            lo[n_k:] = -OSQP_INFINITY
            hi[n_k:] = OSQP_INFINITY
        return self._A_values[self._A_gather], lo, hi

    def _control_points(self, LK: np.ndarray, x: np.ndarray) -> np.ndarray:
        Z = self._Z
        kernels.gather_unknowns(x, self._Z_idx, Z)  # Z[:, :d] = [x, 0][Z_idx]
        return LK @ Z

    def sample_taus(self, durations_s: np.ndarray) -> np.ndarray:
        """Local times of the curvature samples, shape (M * S,)."""
        T = np.asarray(durations_s, dtype=float)
        if self._taus_map is not None:
            return self._taus_map @ T
        return (T[:, None] * self._u_minus_1 + T.cumsum()[:, None]).ravel()

    def slope_taus(self, durations_s: np.ndarray) -> np.ndarray:
        """Local times of the climb rows' samples, shape (n_slope,)."""
        return self.sample_taus(durations_s)[self._slope_samples]

    def sample_slopes(self, ctrl: np.ndarray) -> np.ndarray:
        """``tan(gamma) = v_z / |v_xy|`` of ``ctrl`` at every curvature sample (geometric)."""
        v = (self._B12[0::2] @ ctrl).reshape(-1, 3)
        return v[:, 2] / np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-9)

    def velocity_acceleration_xy(
        self, ctrl: np.ndarray, durations_s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal velocity and acceleration of ``ctrl`` at the curvature samples."""
        inv_T = 1.0 / np.asarray(durations_s, dtype=float)
        y = (self._B12 @ ctrl[:, :, :2]).reshape(self.M, self.S, 2, 2)
        v = y[:, :, 0] * inv_T[:, None, None]
        a = y[:, :, 1] * (inv_T * inv_T)[:, None, None]
        return v.reshape(-1, 2), a.reshape(-1, 2)

    def sample_curvature_check(
        self,
        ctrl: np.ndarray,
        durations_s: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        bound_divisor: float = 1.0,
    ) -> tuple[float, float]:
        """Worst ``|kappa|`` of ``ctrl`` at the curvature samples and its worst excess over
        the bounds ``lo / bound_divisor``, ``hi / bound_divisor`` there
        (:meth:`velocity_acceleration_xy` and
        :func:`~gcs.planner.pieces.horizontal_curvature`, in one kernel after the product)."""
        y = self._B12 @ ctrl[:, :, :2]
        return kernels.sample_curvature_check(y, durations_s, lo, hi, bound_divisor)

    def _unconstrained(self, Px: np.ndarray, q: np.ndarray) -> np.ndarray | None:
        upper = sp.csc_matrix((Px, self._P.indices, self._P.indptr), shape=self._P.shape)
        full = (upper + sp.triu(upper, k=1).T).tocsc()
        try:
            x = spla.spsolve(full, -q)
        except Exception:
            return None
        return x if np.all(np.isfinite(x)) else None

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        points_enu_m: np.ndarray,
        start: FlatState,
        end: FlatState,
        durations_s: np.ndarray,
        linearisation: Linearisation | None,
    ) -> QPResult:
        """Solve for the free control points; ``linearisation=None`` drops every row."""
        P = np.asarray(points_enu_m, dtype=float)
        T = np.asarray(durations_s, dtype=float)
        LK = self._structure(P, T, start, end)
        if self._solver is None:
            ctrl = LK[:, :, self.d :].copy()
            return QPResult(ctrl, "determined", 0, 0.0, bool(np.isfinite(ctrl.sum())))
        E = self._E  # [LK | the linearisation's x, y, z]
        if linearisation is not None:
            E[:, :, self.d + 3 :] = linearisation.ctrl[:, :, :3]
        products = np.matmul(self._stack, E, out=self._products)
        Px, q = self._cost_values(products, LK, T, 1.0 / T)
        if linearisation is not None:
            Ax, lo, hi = self._row_values(products, linearisation)
        else:
            Ax, lo, hi = None, self._minus_inf_rows, self._plus_inf_rows
        self._solver.update(q, lo, hi, Px, Ax)
        x, status, iterations, run_time_s = self._solver.solve()
        ok = status in _OK_STATUS
        if not ok and linearisation is None:
            # Without rows the QP is unconstrained: its solution is one sparse
            # linear solve, which cannot run out of iterations.
            x = self._unconstrained(Px, q)
            status = "solved (direct)" if x is not None else status
            ok = x is not None
        # A solution of values below 1e300 has a finite sum (numpy's sum is the fallback
        # check, for the values that could overflow it).
        if x is None or not (kernels.all_below(x, 1e300) or isfinite(float(x.sum()))):
            ok = False
            x = np.zeros(self.nz)
        ctrl = self._control_points(LK, x)
        return QPResult(ctrl=ctrl, status=status, iterations=iterations, osqp_s=run_time_s, ok=ok)


_COST_POWERS = np.array([5.0, 3.0])
#: Climb rows sit at every SLOPE_STRIDE-th curvature sample from SLOPE_OFFSET: the
#: flight-path angle changes far more slowly along a leg than the curvature does, and
#: each climb row costs OSQP one and a half curvature rows (three axes instead of two).
SLOPE_STRIDE = 2
SLOPE_OFFSET = 1
_TAUS_MAP_MAX_SEGMENTS = 16
