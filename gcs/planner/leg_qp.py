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

Linearised curvature rows at sample times (eq. curvature) couple x and y. Each structure
(segment count, degree, samples) is one OSQP problem set up once; every solve only
updates vectors and matrix values in place with the sparsity pattern fixed (would-be
zeros stored explicitly), so OSQP warm-starts from the previous solution.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
import osqp
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import bernstein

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

    def update(self, q, l, u, Px, Ax=None) -> None:
        if self._ext is None:
            kwargs = {"q": q, "l": l, "u": u, "Px": Px}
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
    ``(S, 4)``: ``d kappa / d v = (ay, -ax) / s^3 - 3 kappa v / s^2`` and
    ``d kappa / d a = (-vy, vx) / s^3``. Speeds are floored so that a degenerate sample
    cannot produce inf. Written with complex numbers (``v = vx + i vy``) because this
    runs on every replan and each numpy call costs more than its arithmetic here.
    """
    v = np.ascontiguousarray(v_xy, dtype=float).view(np.complex128)[:, 0]
    a = np.ascontiguousarray(a_xy, dtype=float).view(np.complex128)[:, 0]
    s2 = np.maximum(v.real * v.real + v.imag * v.imag, 1e-6)
    inv_s3 = 1.0 / (s2 * np.sqrt(s2))
    kappa = (v.conjugate() * a).imag * inv_s3
    grad = np.empty((v.shape[0], 2), dtype=np.complex128)
    grad[:, 0] = -1j * a * inv_s3 - (3.0 * kappa / s2) * v
    grad[:, 1] = 1j * v * inv_s3
    return kappa, grad.view(float)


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
        if degree < 7:
            raise ValueError("degree must be at least 7 to hold v, a and jerk at both ends")
        self.M = n_segments
        self.n = degree
        self.S = samples_per_segment
        self.accel_weight_s2 = float(accel_weight_s2)
        self._c = np.array([factorial(degree) / factorial(degree - k) for k in range(4)])
        self._build_parameterisation()
        self._build_value_maps()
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
        segment's c[n-1], c[n-2], c[n-3]]`` padded to ``d = n - 1`` entries; ``L[j]``
        maps it to the segment's ``n + 1`` control points, ``K[j]`` adds the constants.
        """
        M, n = self.M, self.n
        free: list[list[int]] = []
        for j in range(M):
            lo = 4
            hi = n - 4 if j == M - 1 else n - 1
            free.append(list(range(lo, hi + 1)))
        offsets = np.concatenate([[0], np.cumsum([len(f) for f in free])])
        self.nz_axis = int(offsets[-1])
        self.nz = 3 * self.nz_axis
        d = n - 1
        self.d = d
        pad = self.nz_axis  # index of a zero appended to z when gathering
        D = np.full((M, d), pad, dtype=np.int64)
        L = np.zeros((M, n + 1, d))
        self._zindex: dict[tuple[int, int], int] = {}
        for j in range(M):
            for col, i in enumerate(free[j]):
                z = int(offsets[j] + col)
                D[j, col] = z
                L[j, i, col] = 1.0
                self._zindex[(j, i)] = z
        # Columns of the previous segment's last three points, for junction rows.
        self._prev_cols = np.zeros((M, 3), dtype=np.int64)
        for j in range(1, M):
            base = len(free[j])
            for k, i in enumerate((n - 1, n - 2, n - 3)):
                D[j, base + k] = self._zindex[(j - 1, i)]
                self._prev_cols[j, k] = base + k
        self._D = D
        self._L_static = L
        # Segment and position along it of every unknown: the unknowns are offsets from
        # the straight chord, so they stay metres whatever the leg's size (absolute
        # positions make OSQP's cost scaling shrink P until ADMM crawls).
        self._z_seg = np.zeros(self.nz_axis, dtype=np.int64)
        self._z_frac = np.zeros(self.nz_axis)
        for (j, i), z in self._zindex.items():
            self._z_seg[z] = j
            self._z_frac[z] = i / n
        self._n_deps = np.array([len(free[j]) + (3 if j else 0) for j in range(M)])

    def _build_cost(self) -> None:
        n = self.n
        # Scaled to unit size: the raw matrices hold entries near 1e5 for degree 9,
        # which slows OSQP down (rho adapts too slowly).
        Qj = bernstein.jerk_cost_matrix(n)
        scale = np.abs(Qj).max()
        D2 = bernstein.derivative_matrix(n, 2)
        self._Qj = Qj / scale
        self._Qa = D2.T @ bernstein.gram(n - 2) @ D2 / scale
        # Upper triangle of each segment's local d x d block, scattered into P's CSC data.
        M, d = self.M, self.d
        rows, cols, targets = [], [], []
        for j in range(M):
            for a in range(self._n_deps[j]):
                for b in range(self._n_deps[j]):
                    za, zb = self._D[j, a], self._D[j, b]
                    if za <= zb:
                        rows.append(za)
                        cols.append(zb)
                        targets.append(j * d * d + a * d + b)
        rows, cols = np.array(rows), np.array(cols)
        # Entries shared by two segments' blocks are summed: find unique (row, col).
        key = rows * self.nz_axis + cols
        uniq, inverse = np.unique(key, return_inverse=True)
        self._P_axis_rows = uniq // self.nz_axis
        self._P_axis_cols = uniq % self.nz_axis
        self._P_block_src = np.array(targets)
        self._P_block_dst_unsorted = inverse
        self._P_nnz_axis = uniq.size

    def _build_curvature_rows(self) -> None:
        n, S, M = self.n, self.S, self.M
        u = sample_parameters(S)
        self.u_samples = u
        self._b1 = bernstein.derivative_basis(n, 1, u)  # (S, n+1)
        self._b2 = bernstein.derivative_basis(n, 2, u)
        self.n_kappa = M * S
        self._kappa_seg = np.repeat(np.arange(M), S)
        sidx = np.tile(np.arange(S), M)
        self._B1 = self._b1[sidx]  # (M*S, n+1)
        self._B2 = self._b2[sidx]
        d = self.d
        rows, cols, src = [], [], []
        for s in range(self.n_kappa):
            j = self._kappa_seg[s]
            for axis in (0, 1):
                for a in range(self._n_deps[j]):
                    rows.append(s)
                    cols.append(axis * self.nz_axis + self._D[j, a])
                    src.append(s * 2 * d + axis * d + a)
        self._A_rows = np.array(rows)
        self._A_cols = np.array(cols)
        self._A_src = np.array(src)
        self._zero_grad = np.zeros((self.n_kappa, 4))
        self._ones_kappa = np.ones(self.n_kappa)
        self._minus_inf_kappa = np.full(self.n_kappa, -OSQP_INFINITY)
        self._plus_inf_kappa = np.full(self.n_kappa, OSQP_INFINITY)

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
        nza = self.nz_axis
        P_rows = np.concatenate([self._P_axis_rows + a * nza for a in range(3)])
        P_cols = np.concatenate([self._P_axis_cols + a * nza for a in range(3)])
        self._P, P_perm = self._csc_permutation(P_rows, P_cols, (self.nz, self.nz))
        # The three axes' blocks are identical and laid out one after the other in CSC
        # order, so one axis's values, in that axis's CSC order, tile to the whole.
        self._P_axis_perm = P_perm[: self._P_nnz_axis]
        self._A, self._A_perm = self._csc_permutation(
            self._A_rows, self._A_cols, (self.n_kappa, self.nz)
        )
        T = np.ones(self.M)
        self._P.data[:] = self._P_csc(self._L_values(T), T)
        self._P.data[self._P.data == 0.0] = 1e-12
        self._A.data[:] = 1e-12
        prob = osqp.OSQP()
        prob.setup(
            self._P,
            np.zeros(self.nz),
            self._A,
            self._minus_inf_kappa,
            self._plus_inf_kappa,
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
    def _build_value_maps(self) -> None:
        """Static pieces of ``L`` and ``K`` so that each solve fills them in a few calls."""
        M, n = self.M, self.n
        j = np.arange(1, M)
        pc = self._prev_cols[1:]
        # Junction entries of L, as rho, rho^2, rho^3 times these coefficients: from equal
        # r-th differences scaled by rho^r (C1, C2, C3 at the junction).
        entries = [(1, 0), (2, 0), (2, 1), (3, 0), (3, 1), (3, 2)]
        self._L_rho_coef = np.array(
            [
                [-1, 0, 0],  # c[1] <- c_prev[n-1]
                [-2, -2, 0],  # c[2] <- c_prev[n-1]
                [0, 1, 0],  # c[2] <- c_prev[n-2]
                [-3, -6, -3],  # c[3] <- c_prev[n-1]
                [0, 3, 3],  # c[3] <- c_prev[n-2]
                [0, 0, -1],  # c[3] <- c_prev[n-3]
            ],
            dtype=float,
        ).T  # (3 powers, 6 entries)
        shape = self._L_static.shape
        idx = [np.ravel_multi_index((j, np.full_like(j, i), pc[:, k]), shape) for i, k in entries]
        self._L_idx = np.stack(idx, axis=1).ravel()  # (M-1)*6, row-major like vals
        # K = G @ [P_0..P_M, s1, s2, s3, e1, e2, e3]; junction entries P_j (1 + rho)^i
        # are filled per solve.
        G = np.zeros((M * (n + 1), M + 7))
        row = lambda jj, i: jj * (n + 1) + i  # noqa: E731
        for jj in range(M):
            G[row(jj, 0), jj] = 1.0
            G[row(jj, n), jj + 1] = 1.0
        s0 = M + 1
        G[row(0, 1), [0, s0]] = [1, 1]
        G[row(0, 2), [0, s0, s0 + 1]] = [1, 2, 1]
        G[row(0, 3), [0, s0, s0 + 1, s0 + 2]] = [1, 3, 3, 1]
        e0 = M + 4
        G[row(M - 1, n - 1), [M, e0]] = [1, -1]
        G[row(M - 1, n - 2), [M, e0, e0 + 1]] = [1, -2, 1]
        G[row(M - 1, n - 3), [M, e0, e0 + 1, e0 + 2]] = [1, -3, 3, -1]
        self._G_static = G
        self._G_idx = np.array(
            [[row(jj, i) * (M + 7) + jj for i in (1, 2, 3)] for jj in range(1, M)], dtype=np.int64
        ).ravel()
        # Chord interpolation of the unknowns' reference values, with a zero pad row.
        F = np.zeros((self.nz_axis + 1, M + 1))
        F[np.arange(self.nz_axis), self._z_seg] = 1.0 - self._z_frac
        F[np.arange(self.nz_axis), self._z_seg + 1] += self._z_frac
        self._F_pad = F
        self._scales2 = np.tile(1.0 / self._c[1:], 2)
        self._k123 = np.array([1.0, 2.0, 3.0])
        self._q_index = np.concatenate([self._D.ravel() + a * (self.nz_axis + 1) for a in range(3)])

    def _L_values(self, durations: np.ndarray) -> np.ndarray:
        """``L`` for these durations: the junction rows depend on ``T_j / T_{j-1}``."""
        L = self._L_static.copy()
        if self.M > 1:
            rho = durations[1:] / durations[:-1]
            powers = rho[:, None] ** self._k123  # (M-1, 3)
            L.reshape(-1)[self._L_idx] = (powers @ self._L_rho_coef).ravel()
        return L

    def _K_values(
        self, P: np.ndarray, start: BoundaryState, end: BoundaryState, T: np.ndarray
    ) -> np.ndarray:
        """Constant part of every control point, ``(M, n + 1, 3)``.

        ``s_k`` and ``e_k`` are the start and end derivatives as k-th differences of
        control points: ``x^(k) T^k (n - k)! / n!``.
        """
        G = self._G_static.copy()
        if self.M > 1:
            rho = T[1:] / T[:-1]
            G.reshape(-1)[self._G_idx] = ((1.0 + rho)[:, None] ** self._k123).ravel()
        states = np.array(
            [
                start.v_enu_m_s,
                start.a_enu_m_s2,
                start.j_enu_m_s3,
                end.v_enu_m_s,
                end.a_enu_m_s2,
                end.j_enu_m_s3,
            ],
            dtype=float,
        )
        t0, t1 = float(T[0]), float(T[-1])
        scale = np.array([t0, t0 * t0, t0**3, t1, t1 * t1, t1**3]) * self._scales2
        sources = np.concatenate([P, states * scale[:, None]])
        return (G @ sources).reshape(self.M, self.n + 1, 3)

    def _segment_costs(self, T: np.ndarray) -> np.ndarray:
        """Per-segment cost matrices, ``(M, n + 1, n + 1)``.

        The cost is the integral of squared jerk plus ``w_a`` times that of squared
        acceleration: per segment ``p^T Q_j p / T^5 + w_a p^T Q_a p / T^3``, here
        multiplied by ``T_mean^5`` so the numbers stay near one whatever the leg's length.
        """
        Tm = np.sum(T) / self.M
        r = Tm / T
        r3 = r * r * r
        wj, wa = r3 * r * r, self.accel_weight_s2 * Tm * Tm * r3
        return wj[:, None, None] * self._Qj + wa[:, None, None] * self._Qa

    def _P_csc(self, L: np.ndarray, T: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
        Q = self._segment_costs(T) if Q is None else Q
        local = 2.0 * (L.transpose(0, 2, 1) @ Q @ L)  # (M, d, d)
        vals = np.bincount(
            self._P_block_dst_unsorted,
            weights=local.ravel()[self._P_block_src],
            minlength=self._P_nnz_axis,
        )
        v = vals[self._P_axis_perm]
        return np.concatenate((v, v, v))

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
        start: BoundaryState,
        end: BoundaryState,
        durations_s: np.ndarray,
        linearisation: Linearisation | None,
    ) -> QPResult:
        """Solve for the free control points; ``linearisation=None`` drops curvature rows."""
        P = np.asarray(points_enu_m, dtype=float)
        T = np.asarray(durations_s, dtype=float)
        L = self._L_values(T)
        if self._solver is None:
            ctrl = self._K_values(P, start, end, T)
            ok = bool(np.all(np.isfinite(ctrl)))
            return QPResult(ctrl, "determined", 0, 0.0, ok)
        # Constants, plus the unknowns' chord reference (they are offsets from it).
        K = self._K_values(P, start, end, T) + L @ (self._F_pad @ P)[self._D]
        Q = self._segment_costs(T)
        QK = Q @ K
        # q = 2 L^T Q K per segment, scattered to each axis's unknowns.
        qloc = 2.0 * (L.transpose(0, 2, 1) @ QK)  # (M, d, 3)
        q = np.bincount(
            self._q_index, weights=qloc.transpose(2, 0, 1).ravel(), minlength=3 * (self.nz_axis + 1)
        ).reshape(3, -1)[:, :-1]
        update = {"q": q.ravel(), "Px": self._P_csc(L, T, Q)}

        if linearisation is not None:
            kbar, grad = curvature_and_gradient(linearisation.v_xy, linearisation.a_xy)
            row_scale = 1.0 / np.maximum(np.abs(linearisation.kappa_hi), 1e-6)
            # v and a at each sample as weights on the unknowns and constants: the
            # sample grid is the same on every segment, so one batched product each.
            inv_T = np.repeat(1.0 / T, self.S)[:, None]
            inv_T2 = inv_T * inv_T
            d = self.d
            vL = (self._b1 @ L).reshape(-1, d) * inv_T
            aL = (self._b2 @ L).reshape(-1, d) * inv_T2
            gs = grad * row_scale[:, None]
            coef = np.concatenate(
                [gs[:, 0:1] * vL + gs[:, 2:3] * aL, gs[:, 1:2] * vL + gs[:, 3:4] * aL], axis=1
            )
            Kxy = K[:, :, :2]
            v_K = (self._b1 @ Kxy).reshape(-1, 2) * inv_T
            a_K = (self._b2 @ Kxy).reshape(-1, 2) * inv_T2
            dev = np.concatenate([linearisation.v_xy - v_K, linearisation.a_xy - a_K], axis=1)
            offset = (gs * dev).sum(axis=1) - kbar * row_scale
            update["Ax"] = coef.ravel()[self._A_src][self._A_perm]
            update["l"] = linearisation.kappa_lo * row_scale + offset
            update["u"] = linearisation.kappa_hi * row_scale + offset
        else:
            update["l"] = self._minus_inf_kappa
            update["u"] = self._plus_inf_kappa
        self._solver.update(**update)
        x, status, iterations, run_time_s = self._solver.solve()
        ok = status in _OK_STATUS
        if not ok and linearisation is None:
            # Without curvature rows the QP is unconstrained: its solution is one sparse
            # linear solve, which cannot run out of iterations.
            x = self._unconstrained(update["Px"], update["q"])
            status = "solved (direct)" if x is not None else status
            ok = x is not None
        if x is None or not np.all(np.isfinite(x)):
            ok = False
            x = np.zeros(self.nz)
        z = np.concatenate([x.reshape(3, self.nz_axis), np.zeros((3, 1))], axis=1)  # pad slot
        Z = z[:, self._D].transpose(1, 2, 0)  # (M, d, 3)
        ctrl = L @ Z + K
        return QPResult(ctrl=ctrl, status=status, iterations=iterations, osqp_s=run_time_s, ok=ok)
