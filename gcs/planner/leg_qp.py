"""The leg QP: minimum-jerk piecewise Bernstein legs by OSQP (paper Sec. IV-A/B, DESIGN 3).

A leg through points ``P_0 .. P_M`` is ``M`` Bernstein segments of degree ``n`` with their
own durations ``T_j``. The end control points of each segment *are* the points (so every
leg passes exactly through its waypoints, and position is continuous by construction);
the unknowns are the ``n - 1`` interior control points of each segment, for x, y and z.

Constraints, all linear in the unknowns:

- start and end velocity, acceleration and jerk (paper "Endpoint constraint");
- continuity of velocity, acceleration and jerk at every junction ("Continuity
  Constraints"), so the leg is C3;
- linearised curvature rows at sample times (eq. curvature), which couple x and y.

Each structure (segment count, degree, samples) is one OSQP problem set up once; every
solve only updates vectors and matrix values in place, with the sparsity pattern fixed
(would-be zeros are stored explicitly), so OSQP warm-starts from the previous solution.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
import osqp
import scipy.sparse as sp

from . import bernstein

OSQP_INFINITY = 1e30
#: Weight (s^2) of the acceleration term beside the jerk: small against jerk on the
#: few-second segments of a typical leg, it dominates on very long ones, where minimum
#: jerk alone lets the curve carry a loiter's turn for hundreds of metres.
ACCEL_WEIGHT_S2 = 0.01

_SOLVED = {"solved"}
_SOLVED_INACCURATE = {"solved inaccurate"}


@dataclass(frozen=True)
class BoundaryState:
    """Position and its first three time derivatives at a leg's end, ENU."""

    p_enu_m: np.ndarray
    v_enu_m_s: np.ndarray
    a_enu_m_s2: np.ndarray
    j_enu_m_s3: np.ndarray


@dataclass(frozen=True)
class Linearisation:
    """Where the curvature rows are linearised: velocity and acceleration per sample.

    ``v_xy`` and ``a_xy`` have shape ``(S, 2)`` for the ``S`` samples of the structure;
    ``kappa_lo`` and ``kappa_hi`` are the curvature bounds at those samples (1/m).
    """

    v_xy: np.ndarray
    a_xy: np.ndarray
    kappa_lo: np.ndarray
    kappa_hi: np.ndarray


@dataclass(frozen=True)
class QPResult:
    """Control points ``(M, n + 1, 3)`` and what OSQP said about them."""

    ctrl: np.ndarray
    status: str
    iterations: int
    osqp_s: float
    ok: bool


def curvature_and_gradient(v_xy: np.ndarray, a_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal curvature ``kappa = (vx ay - vy ax) / (vx^2 + vy^2)^1.5`` and its gradient.

    The gradient is with respect to ``[vx, vy, ax, ay]`` (paper eq. curvature), shape
    ``(S, 4)``. Speeds are floored so that a degenerate sample cannot produce inf.
    """
    vx, vy = v_xy[:, 0], v_xy[:, 1]
    ax, ay = a_xy[:, 0], a_xy[:, 1]
    s2 = np.maximum(vx * vx + vy * vy, 1e-6)
    s3 = s2 * np.sqrt(s2)
    kappa = (vx * ay - vy * ax) / s3
    grad = np.empty((v_xy.shape[0], 4))
    grad[:, 0] = ay / s3 - 3.0 * vx * kappa / s2
    grad[:, 1] = -ax / s3 - 3.0 * vy * kappa / s2
    grad[:, 2] = -vy / s3
    grad[:, 3] = vx / s3
    return kappa, grad


def sample_parameters(samples_per_segment: int) -> np.ndarray:
    """Sample positions ``u`` inside each segment (never at a junction, where they'd repeat)."""
    return (np.arange(samples_per_segment) + 0.5) / samples_per_segment


class LegQP:
    """One OSQP problem for legs of ``n_segments`` segments of degree ``degree``."""

    def __init__(
        self,
        n_segments: int,
        degree: int,
        samples_per_segment: int,
        accel_weight_s2: float = ACCEL_WEIGHT_S2,
    ) -> None:
        self.accel_weight_s2 = float(accel_weight_s2)
        if degree < 7:
            raise ValueError(
                "degree must be at least 7 to hold position, v, a and jerk at both ends"
            )
        self.M = M = n_segments
        self.n = n = degree
        self.S = samples_per_segment
        self.n_int = n - 1
        self.nv_axis = M * self.n_int
        self.nv = 3 * self.nv_axis
        self._c = np.array([factorial(n) / factorial(n - k) for k in range(4)])
        self._build_equalities()
        self._build_curvature_rows()
        self._build_cost()
        self._setup_solver()

    # ------------------------------------------------------------------ structure
    def _var(self, axis: int, seg: int, i: int) -> int:
        return axis * self.nv_axis + seg * self.n_int + (i - 1)

    def _build_equalities(self) -> None:
        M, n = self.M, self.n
        # Signed binomial weights of the k-th difference at u = 0 (indices 0..k) and at
        # u = 1 (indices n-k..n); the factor n!/(n-k)! is divided out by the row scaling.
        terms = []  # (row, seg, cp, k, weight)
        rhs_kind = []  # per row: ("start", k) | ("end", k) | ("junction", k)
        tref_pair = []  # per row: segments whose mean duration scales the row
        row = 0

        def add_derivative(row: int, seg: int, at_end: bool, k: int, sign: float) -> None:
            w = bernstein.derivative_matrix(k, k)[0] / self._c_k(k)  # (-1)^(k-i) C(k, i)
            for m in range(k + 1):
                cp = n - k + m if at_end else m
                terms.append((row, seg, cp, k, sign * w[m]))

        for k in (1, 2, 3):
            add_derivative(row, 0, False, k, 1.0)
            rhs_kind.append(("start", k))
            tref_pair.append((0, 0))
            row += 1
        for j in range(M - 1):
            for k in (1, 2, 3):
                add_derivative(row, j, True, k, 1.0)
                add_derivative(row, j + 1, False, k, -1.0)
                rhs_kind.append(("junction", k))
                tref_pair.append((j, j + 1))
                row += 1
        for k in (1, 2, 3):
            add_derivative(row, M - 1, True, k, 1.0)
            rhs_kind.append(("end", k))
            tref_pair.append((M - 1, M - 1))
            row += 1
        self.n_eq_axis = row
        t = np.array(terms, dtype=float)
        rows, segs, cps, ks, ws = (
            t[:, 0].astype(int),
            t[:, 1].astype(int),
            t[:, 2].astype(int),
            t[:, 3],
            t[:, 4],
        )
        interior = (cps > 0) & (cps < n)
        self._eq_rows = rows[interior]
        self._eq_seg = segs[interior]
        self._eq_k = ks[interior]
        self._eq_w = ws[interior]
        self._eq_cols = segs[interior] * self.n_int + (cps[interior] - 1)
        fixed = ~interior
        self._eqf_rows = rows[fixed]
        self._eqf_seg = segs[fixed]
        self._eqf_k = ks[fixed]
        self._eqf_w = ws[fixed]
        self._eqf_pt = np.where(cps[fixed] == 0, segs[fixed], segs[fixed] + 1)
        self._eqf_lin = self._eqf_rows * (M + 1) + self._eqf_pt
        self._k123 = np.array([1.0, 2.0, 3.0])
        self._tref_pair = np.array(tref_pair)
        self._row_k = np.array([k for _, k in rhs_kind], dtype=float)
        self._start_rows = np.array([i for i, (kind, _) in enumerate(rhs_kind) if kind == "start"])
        self._end_rows = np.array([i for i, (kind, _) in enumerate(rhs_kind) if kind == "end"])

    def _c_k(self, k: int) -> float:
        # derivative_matrix(k, k) carries k!; divide it back out to get plain binomials.
        return float(factorial(k))

    def _build_curvature_rows(self) -> None:
        n, S, M = self.n, self.S, self.M
        u = sample_parameters(S)
        self._b1 = bernstein.derivative_basis(n, 1, u)  # (S, n+1)
        self._b2 = bernstein.derivative_basis(n, 2, u)
        self.n_kappa = M * S
        self._kappa_seg = np.repeat(np.arange(M), S)
        sidx = np.tile(np.arange(S), M)
        self._b1_all = self._b1[sidx]
        self._b2_all = self._b2[sidx]
        self._b1_int = self._b1_all[:, 1:n]
        self._b2_int = self._b2_all[:, 1:n]
        # Weights of each segment's fixed end points in v and a at every sample.
        self._W_ends = np.zeros((2 * self.n_kappa, M + 1))
        rows = np.arange(self.n_kappa)
        seg = self._kappa_seg
        self._W_ends[rows, seg] = self._b1_all[:, 0]
        self._W_ends[rows, seg + 1] = self._b1_all[:, n]
        self._W_ends[self.n_kappa + rows, seg] = self._b2_all[:, 0]
        self._W_ends[self.n_kappa + rows, seg + 1] = self._b2_all[:, n]
        self._zero_grad = np.zeros((self.n_kappa, 4))
        self._ones_kappa = np.ones(self.n_kappa)
        self._minus_inf_kappa = np.full(self.n_kappa, -OSQP_INFINITY)
        self._plus_inf_kappa = np.full(self.n_kappa, OSQP_INFINITY)
        self.u_samples = u

    def _build_cost(self) -> None:
        n, M = self.n, self.M
        # Scaled to unit size: the raw matrix holds entries near 1e5 for degree 9, which
        # slows OSQP's first solve by two orders of magnitude (rho adapts too slowly).
        Q = bernstein.jerk_cost_matrix(n)
        scale = np.abs(Q).max()
        Q = Q / scale
        D2 = bernstein.derivative_matrix(n, 2)
        Qa = D2.T @ bernstein.gram(n - 2) @ D2 / scale
        self._Q_ii, self._Qa_ii = Q[1:n, 1:n], Qa[1:n, 1:n]
        self._Q_i0, self._Qa_i0 = Q[1:n, 0], Qa[1:n, 0]
        self._Q_in, self._Qa_in = Q[1:n, n], Qa[1:n, n]
        iu, ju = np.triu_indices(self.n_int)
        rows, cols = [], []
        for axis in range(3):
            for seg in range(M):
                base = axis * self.nv_axis + seg * self.n_int
                rows.append(base + iu)
                cols.append(base + ju)
        self._P_rows = np.concatenate(rows)
        self._P_cols = np.concatenate(cols)
        self._P_tri = self._Q_ii[iu, ju]
        self._Pa_tri = self._Qa_ii[iu, ju]

    def _A_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = [], []
        for axis in range(3):
            rows.append(self._eq_rows + axis * self.n_eq_axis)
            cols.append(self._eq_cols + axis * self.nv_axis)
        base = 3 * self.n_eq_axis
        s_idx = np.arange(self.n_kappa)
        seg = self._kappa_seg
        i_int = np.arange(self.n_int)
        for axis in (0, 1):
            rows.append(np.repeat(base + s_idx, self.n_int))
            cols.append((axis * self.nv_axis + seg[:, None] * self.n_int + i_int[None, :]).ravel())
        return np.concatenate(rows), np.concatenate(cols)

    @staticmethod
    def _csc_permutation(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
        """CSC matrix with a fixed pattern, and where each COO entry lands in its data."""
        marker = np.arange(1, rows.size + 1, dtype=float)
        mat = sp.csc_matrix((marker, (rows, cols)), shape=shape)
        mat.sort_indices()
        if mat.nnz != rows.size:
            raise AssertionError("duplicate entries in a fixed sparsity pattern")
        perm = mat.data.astype(np.int64) - 1
        return mat, perm

    def _setup_solver(self) -> None:
        self.n_rows = 3 * self.n_eq_axis + self.n_kappa
        A_rows, A_cols = self._A_pattern()
        self._A, self._A_perm = self._csc_permutation(A_rows, A_cols, (self.n_rows, self.nv))
        self._P, self._P_perm = self._csc_permutation(
            self._P_rows, self._P_cols, (self.nv, self.nv)
        )
        self._prepare_csc_values()
        # Placeholder values of the right pattern; the first solve overwrites every one.
        durations = np.ones(self.M)
        self._A.data[:] = self._A_csc(durations, np.zeros((self.n_kappa, 4)), self._ones_kappa)
        self._A.data[self._A.data == 0.0] = 1e-12
        self._P.data[:] = self._P_csc(durations)
        self._P.data[self._P.data == 0.0] = 1e-12
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._P,
            np.zeros(self.nv),
            self._A,
            -np.ones(self.n_rows),
            np.ones(self.n_rows),
            verbose=False,
            eps_abs=1e-6,
            eps_rel=1e-6,
            polishing=True,
            polish_refine_iter=5,
            max_iter=20000,
            warm_starting=True,
            adaptive_rho=True,
        )
        self._first = True

    def sample_taus(self, durations_s: np.ndarray) -> np.ndarray:
        """Local times of the curvature samples, shape (M * S,)."""
        T = np.asarray(durations_s, dtype=float)
        t0 = np.concatenate([[0.0], np.cumsum(T)[:-1]])
        return (t0[:, None] + self.u_samples[None, :] * T[:, None]).ravel()

    def velocity_acceleration_xy(
        self, ctrl: np.ndarray, durations_s: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal velocity and acceleration of ``ctrl`` at the curvature samples.

        This is where each replan re-linearises: the previous solution's control points,
        timed by the new allocation (paper Sec. IV-B, continuous linearisation).
        """
        T = np.asarray(durations_s, dtype=float)[:, None, None]
        v = (self._b1[None, :, :] @ ctrl[:, :, :2]) / T  # (M, S, 2)
        a = (self._b2[None, :, :] @ ctrl[:, :, :2]) / (T * T)
        return v.reshape(-1, 2), a.reshape(-1, 2)

    def _prepare_csc_values(self) -> None:
        """Per CSC data position: what each stored value is made of.

        Matrix values are recomputed on every solve; doing it directly in CSC order
        (instead of building COO values and permuting) keeps the numpy call count low.
        """
        n_eq = self._eq_w.size
        inv = np.empty_like(self._A_perm)
        inv[self._A_perm] = np.arange(self._A_perm.size)
        # COO order: eq entries for x, y, z, then kappa x entries, then kappa y entries.
        eq_pos = [inv[a * n_eq : (a + 1) * n_eq] for a in range(3)]
        self._Aeq_pos = np.concatenate(eq_pos)
        self._Aeq_w = np.tile(self._eq_w, 3)
        self._Aeq_row = np.tile(self._eq_rows, 3)
        self._Aeq_seg = np.tile(self._eq_seg, 3)
        self._Aeq_k = np.tile(self._eq_k, 3)
        nk = self.n_kappa * self.n_int
        base = 3 * n_eq
        self._Ak_pos = inv[base : base + 2 * nk]
        s_idx = np.repeat(np.arange(self.n_kappa), self.n_int)
        self._Ak_sample = np.tile(s_idx, 2)
        self._Ak_seg = self._kappa_seg[self._Ak_sample]
        self._Ak_b1 = np.tile(self._b1_int.ravel(), 2)
        self._Ak_b2 = np.tile(self._b2_int.ravel(), 2)
        axis = np.repeat([0, 1], nk)
        self._Ak_gv = self._Ak_sample * 4 + axis  # flat index of dkappa/dv_axis
        self._Ak_ga = self._Ak_gv + 2  # and of dkappa/da_axis
        # Cost: value of each stored entry before the per-segment weight.
        tri = np.tile(self._P_tri, 3 * self.M)
        tri_a = np.tile(self._Pa_tri, 3 * self.M)
        seg = np.tile(np.repeat(np.arange(self.M), self._P_tri.size), 3)
        self._Px_base = 2.0 * tri[self._P_perm]
        self._Pax_base = 2.0 * tri_a[self._P_perm]
        self._Px_seg = seg[self._P_perm]
        self._Ax = np.empty(self._A_perm.size)

    def _A_csc(self, durations: np.ndarray, grad: np.ndarray, row_scale: np.ndarray) -> np.ndarray:
        """A's values in CSC order (same as ``_A_values(...)[_A_perm]``, faster)."""
        Ax = self._Ax
        tref = self._tref(durations)
        Ax[self._Aeq_pos] = (
            self._Aeq_w * (tref[self._Aeq_row] / durations[self._Aeq_seg]) ** self._Aeq_k
        )
        inv_T = 1.0 / durations[self._Ak_seg]
        g = grad.ravel()
        Ax[self._Ak_pos] = (
            g[self._Ak_gv] * self._Ak_b1 * inv_T + g[self._Ak_ga] * self._Ak_b2 * (inv_T * inv_T)
        ) * row_scale[self._Ak_sample]
        return Ax.copy()

    def _cost_weights(self, durations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-segment weights of the jerk and acceleration terms of the cost.

        The cost is the integral of squared jerk plus ``w_a`` times that of squared
        acceleration: per segment ``p^T Q_j p / T^5 + w_a p^T Q_a p / T^3``, here
        multiplied by ``T_mean^5`` so the numbers stay near one whatever the leg's length.
        """
        Tm = np.sum(durations) / self.M
        r = Tm / durations
        r3 = r * r * r
        return r3 * r * r, self.accel_weight_s2 * Tm * Tm * r3

    def _P_csc(self, durations: np.ndarray) -> np.ndarray:
        wj, wa = self._cost_weights(durations)
        return self._Px_base * wj[self._Px_seg] + self._Pax_base * wa[self._Px_seg]

    # ------------------------------------------------------------------ values
    def _tref(self, durations: np.ndarray) -> np.ndarray:
        return 0.5 * (durations[self._tref_pair[:, 0]] + durations[self._tref_pair[:, 1]])

    def _A_values(
        self, durations: np.ndarray, grad: np.ndarray, row_scale: np.ndarray
    ) -> np.ndarray:
        tref = self._tref(durations)
        eq = self._eq_w * (tref[self._eq_rows] / durations[self._eq_seg]) ** self._eq_k
        T = durations[self._kappa_seg][:, None]
        dv = self._b1_int / T
        da = self._b2_int / (T * T)
        rs = row_scale[:, None]
        kx = (grad[:, 0:1] * dv + grad[:, 2:3] * da) * rs
        ky = (grad[:, 1:2] * dv + grad[:, 3:4] * da) * rs
        return np.concatenate([eq, eq, eq, kx.ravel(), ky.ravel()])

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        points_enu_m: np.ndarray,
        start: BoundaryState,
        end: BoundaryState,
        durations_s: np.ndarray,
        linearisation: Linearisation | None,
    ) -> QPResult:
        """Solve for the interior control points; ``linearisation=None`` drops curvature rows."""
        M, n = self.M, self.n
        P = np.asarray(points_enu_m, dtype=float)
        T = np.asarray(durations_s, dtype=float)
        tref = self._tref(T)

        # Equality rows: right-hand side minus the fixed end points' contribution.
        coef_f = self._eqf_w * (tref[self._eqf_rows] / T[self._eqf_seg]) ** self._eqf_k
        F = np.bincount(self._eqf_lin, weights=coef_f, minlength=self.n_eq_axis * (M + 1))
        rhs = -(F.reshape(self.n_eq_axis, M + 1) @ P)
        rhs[self._start_rows] += (
            np.array([start.v_enu_m_s, start.a_enu_m_s2, start.j_enu_m_s3])
            * (T[0] ** self._k123 / self._c[1:])[:, None]
        )
        rhs[self._end_rows] += (
            np.array([end.v_enu_m_s, end.a_enu_m_s2, end.j_enu_m_s3])
            * (T[-1] ** self._k123 / self._c[1:])[:, None]
        )
        b_eq = rhs.T.ravel()

        # Curvature rows (eq. curvature): kappa_bar + grad . ([v; a] - [v_bar; a_bar]).
        if linearisation is not None:
            kbar, grad = curvature_and_gradient(linearisation.v_xy, linearisation.a_xy)
            row_scale = 1.0 / np.maximum(np.abs(linearisation.kappa_hi), 1e-6)
            inv_T = 1.0 / T[self._kappa_seg]
            # The fixed end points' share of v and a at each sample, x and y.
            fixed = self._W_ends @ P[:, :2]  # (2S, 2): rows of v then rows of a, before 1/T^k
            dev = np.empty((self.n_kappa, 4))
            dev[:, :2] = linearisation.v_xy - fixed[: self.n_kappa] * inv_T[:, None]
            dev[:, 2:] = linearisation.a_xy - fixed[self.n_kappa :] * (inv_T * inv_T)[:, None]
            offset = (grad * dev).sum(axis=1) - kbar
            k_lo = (linearisation.kappa_lo + offset) * row_scale
            k_hi = (linearisation.kappa_hi + offset) * row_scale
        else:
            grad = self._zero_grad
            row_scale = self._ones_kappa
            k_lo = self._minus_inf_kappa
            k_hi = self._plus_inf_kappa

        # Cost: linear term from the fixed end points of every segment.
        wj, wa = self._cost_weights(T)
        p0, p1 = P[:-1, None, :], P[1:, None, :]
        q = (2.0 * wj)[:, None, None] * (
            p0 * self._Q_i0[None, :, None] + p1 * self._Q_in[None, :, None]
        ) + (2.0 * wa)[:, None, None] * (
            p0 * self._Qa_i0[None, :, None] + p1 * self._Qa_in[None, :, None]
        )
        self._solver.update(
            q=q.transpose(2, 0, 1).ravel(),
            l=np.concatenate([b_eq, k_lo]),
            u=np.concatenate([b_eq, k_hi]),
            Px=self._P_csc(T),
            Ax=self._A_csc(T, grad, row_scale),
        )
        res = self._solver.solve(raise_error=False)
        info = res.info
        status = str(info.status)
        x = res.x
        ok = status in _SOLVED or status in _SOLVED_INACCURATE
        if x is None or not np.all(np.isfinite(x)):
            ok = False
            x = np.zeros(self.nv)
        ctrl = np.empty((M, n + 1, 3))
        ctrl[:, 0, :] = P[:-1]
        ctrl[:, n, :] = P[1:]
        ctrl[:, 1:n, :] = x.reshape(3, M, self.n_int).transpose(1, 2, 0)
        return QPResult(
            ctrl=ctrl, status=status, iterations=int(info.iter), osqp_s=float(info.run_time), ok=ok
        )
