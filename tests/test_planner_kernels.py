"""The planner's kernels give the numpy forms' results to the last bit (gcs.planner.kernels).

Each kernel replaces numpy calls of the 10 Hz replan; a flight amplifies a difference of
1e-12 (tests/test_flight_pinned.py), so these compare bit patterns, not values.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs.core.reference import FlatState
from gcs.planner import bernstein, kernels
from gcs.planner.leg_qp import LegQP, scaled_curvature_rows
from gcs.planner.legs import MIN_SEGMENT_S, refined_durations
from gcs.planner.pieces import _GL_W, _GL_X, LegPiece, PolyLeg, _table_bases, horizontal_curvature


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def _legs(rng: np.random.Generator, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for i in range(count):
        M = int(rng.integers(1, 30)) if i % 10 else int(rng.integers(30, 120))
        ctrl = np.cumsum(rng.standard_normal((M, 10, 3)) * 10 ** rng.uniform(-2, 3), axis=1)
        out.append((ctrl, rng.uniform(0.4, 20.0, M)))
    return out


def test_arc_table_and_derivatives_are_numpys() -> None:
    rng = np.random.default_rng(5)
    still = FlatState(np.zeros(3), np.ones(3), np.zeros(3), np.zeros(3))
    K = 48
    for ctrl, T in _legs(rng, 60):
        M = ctrl.shape[0]
        Tc = T[:, None, None]
        dctrl = [(bernstein.derivative_matrix(9, r) @ ctrl) / Tc**r for r in range(4)]
        poly = PolyLeg(ctrl, T)
        assert all(_same(a, b) for a, b in zip(dctrl, poly.dctrl, strict=True))
        B_nodes, B_quad = _table_bases(8, K)
        dsdu = np.linalg.norm(B_nodes @ dctrl[1], axis=2) * T[:, None]
        speed_q = np.linalg.norm(B_quad @ dctrl[1], axis=2) * T[:, None]
        ds = (speed_q.reshape(M, K, _GL_X.size) * _GL_W).sum(axis=2) / K
        s_nodes = np.concatenate([np.zeros((M, 1)), np.cumsum(ds, axis=1)], axis=1)
        seg_start = np.concatenate([[0.0], np.cumsum(s_nodes[:, -1])])
        s_nodes += seg_start[:-1, None]
        table = LegPiece(poly, 14.0, still, still, np.zeros((M + 1, 3)))._table
        assert _same(table.dsdu, dsdu)
        assert _same(table.s_nodes, s_nodes)
        assert _same(table.seg_start, seg_start)


def test_replan_segments_and_linearisation_are_numpys() -> None:
    rng = np.random.default_rng(7)
    for ctrl, _ in _legs(rng, 300):
        M = ctrl.shape[0]
        k = int(rng.integers(1, M + 1))
        u = float(rng.choice([rng.random(), 0.0, 1.0]))
        whole = bool(rng.random() < 0.2)
        first = ctrl[k - 1] if whole else bernstein.split(ctrl[k - 1], u)[1]
        want = np.concatenate([first[None], ctrl[k:]], axis=0)
        assert _same(kernels.linearisation_ctrl(ctrl, k, u, whole), want)
        P = rng.standard_normal((M + 1, 3)) * 300.0
        V = float(rng.uniform(10.0, 25.0))
        J = np.cumsum(np.r_[0.0, rng.uniform(0.1, 30.0, M)]) / V
        tau = float(J[k - 1] + rng.random() * (J[k] - J[k - 1]))
        p0 = rng.standard_normal(3) * 100.0
        points = np.vstack([p0[None, :], P[k:]])
        lengths = V * np.concatenate([[J[k] - tau], np.diff(J[k:])])
        got_points, got_durations = kernels.replan_segments(p0, P, k, J, tau, V, MIN_SEGMENT_S)
        assert _same(got_points, points)
        assert _same(got_durations, refined_durations(points, lengths, V))


@pytest.mark.parametrize("n_segments", [1, 2, 5, 24])
def test_curvature_rows_and_checks_are_numpys(n_segments: int) -> None:
    rng = np.random.default_rng(n_segments)
    qp = LegQP(n_segments, 9, 16, slope_rows=False)
    d, S = qp.d, qp.S
    for trial in range(40):
        products = rng.standard_normal((n_segments, 2 * S + 20, qp._W)) * 10 ** rng.uniform(-3, 3)
        y = products[:, : 2 * S]
        lin = y[:, :, d + 3 : d + 5]
        if trial % 4 == 1:  # dropped rows: the signs of their zeros count too
            lin[:, ::2] *= 10 ** rng.uniform(-7, -2)
        if trial % 4 == 2:
            lin[rng.random(lin.shape) < 0.3] = -0.0
        row_scale = 1.0 / rng.uniform(0.005, 0.05, n_segments * S)
        va = np.ascontiguousarray(lin).view(np.complex128).reshape(-1, 2)
        kappa_s, grad = scaled_curvature_rows(va, row_scale)
        want = np.zeros_like(qp._G_rows)
        want.reshape(-1)[qp._G_idx] = grad.view(float).ravel()
        got = np.zeros_like(qp._G_rows)
        assert _same(kernels.curvature_rows(y, d + 3, row_scale, qp._G_idx, got), kappa_s)
        assert _same(got, want)
        # The check of a solution's curvature at the samples.
        ctrl = np.cumsum(rng.standard_normal((n_segments, 10, 3)), axis=1)
        T = rng.uniform(0.4, 20.0, n_segments)
        lo, hi = -rng.uniform(0.01, 0.03, n_segments * S), rng.uniform(0.01, 0.03, n_segments * S)
        v, a = qp.velocity_acceleration_xy(ctrl, T)
        kappa = horizontal_curvature(v, a)
        worst = float(np.max(np.maximum(kappa - hi / 0.98, lo / 0.98 - kappa)))
        assert qp.sample_curvature_check(ctrl, T, lo, hi, 0.98) == (
            float(np.max(np.abs(kappa))),
            worst,
        )


def test_level_check_is_numpys() -> None:
    rng = np.random.default_rng(3)
    for i in range(300):
        P = rng.standard_normal((int(rng.integers(2, 30)), 3)) * 100.0
        if i % 2:
            P[:, 2] = P[0, 2] + rng.standard_normal(len(P)) * 10 ** rng.uniform(-6, 0)
        d = np.diff(P, axis=0)
        want = float(np.max(np.abs(d[:, 2]) / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)))
        assert kernels.steepest_slope(d, np.hypot(d[:, 0], d[:, 1])) == want


def test_eased_bound_is_numpys() -> None:
    rng = np.random.default_rng(4)
    for _ in range(200):
        taus = np.sort(rng.uniform(0.0, 60.0, int(rng.integers(1, 400))))
        slope, offset = float(rng.normal() * 1e-3), float(rng.uniform(0.0, 0.05))
        floor = float(rng.uniform(0.0, 0.04))
        want = np.maximum(taus * slope + offset, floor)
        assert _same(kernels.eased_bound(taus, slope, offset, floor), want)
