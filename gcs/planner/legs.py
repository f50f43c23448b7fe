"""Solving one Bernstein leg: time allocation, curvature and climb bounds, fallbacks (Sec. IV).

:class:`LegSolver` owns one :class:`~gcs.planner.leg_qp.LegQP` per problem structure and
turns a leg's points, boundary states and durations into an arc-length
:class:`~gcs.planner.pieces.LegPiece` with its diagnostics.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gcs.core.reference import FlatState
from gcs.mission.model import DEFAULT_MAX_CLIMB_DEG, DEFAULT_MAX_DESCENT_DEG

from . import bernstein, kernels
from .leg_qp import LegQP, Linearisation
from .pieces import LegPiece, PolyLeg, horizontal_curvature

#: Samples per segment for the curvature rows: dense enough that |kappa| between samples
#: exceeds the bound by about 1% at most on legs like the paper's.
SAMPLES_PER_SEGMENT = 16
#: Fraction of the curvature bound the rows enforce at their samples.
ROW_MARGIN = 0.98
#: Fraction of the climb and descent slopes (tan gamma) the rows enforce at their samples:
#: the angle between samples and the linearisation's error stay below the rest.
SLOPE_ROW_MARGIN = 0.97
#: A leg is over its climb or descent limit when its flight-path angle exceeds the limit
#: by more than this (deg): what rows at samples and a linearisation can promise.
CLIMB_TOLERANCE_DEG = 0.1
#: Shortest segment the QP is asked to plan; shorter ones make the problem ill-conditioned.
MIN_SEGMENT_S = 0.4
#: OSQP problems (one per segment count) a solver keeps set up.
MAX_STRUCTURES = 16


@dataclass(frozen=True)
class LegDiagnostics:
    """What one leg solve did and how good its result is."""

    solve_ms: float
    core_ms: float
    osqp_ms: float
    iterations: int
    status: str
    curvature_rows: bool
    max_abs_kappa: float
    worst_violation: float
    fallback: str = "none"  # "none" | "no-curvature" | "no-rows"
    max_climb_deg: float = 0.0
    max_descent_deg: float = 0.0
    #: Worst excess (deg) of the flight-path angle over the climb or descent limit.
    climb_excess_deg: float = 0.0


@dataclass(frozen=True)
class LegResult:
    piece: LegPiece
    diagnostics: LegDiagnostics
    ok: bool


def chord_durations(points_enu_m: np.ndarray, speed_m_s: float) -> np.ndarray:
    """First time allocation: straight-line distance over cruise speed."""
    d = np.linalg.norm(np.diff(points_enu_m, axis=0), axis=1)
    return np.maximum(d / speed_m_s, MIN_SEGMENT_S)


def refined_durations(
    points_enu_m: np.ndarray, arc_lengths_m: np.ndarray, speed_m_s: float
) -> np.ndarray:
    """Segment times from the last solution's arc lengths, so speed stays near cruise.

    Bounded to [0.8, 1.5] times the chord's time: on long segments more time lets the
    curve swing wider, which lengthens it, which asks for more time; the bound stops
    that feedback (the arc-length reference flies at cruise whatever the allocation).
    """
    chord = chord_durations(points_enu_m, speed_m_s)
    return np.clip(np.asarray(arc_lengths_m) / speed_m_s, 0.8 * chord, 1.5 * chord)


class LegSolver:
    """Plans legs for one mission's settings; one OSQP problem per structure."""

    def __init__(
        self,
        speed_m_s: float,
        kappa_max: float,
        degree: int = 9,
        samples_per_segment: int = SAMPLES_PER_SEGMENT,
        easement_s: float = 2.0,
        max_climb_deg: float = DEFAULT_MAX_CLIMB_DEG,
        max_descent_deg: float = DEFAULT_MAX_DESCENT_DEG,
    ) -> None:
        self.speed_m_s = float(speed_m_s)
        self.kappa_max = float(kappa_max)
        self.max_climb_deg = float(max_climb_deg)
        self.max_descent_deg = float(max_descent_deg)
        self.slope_climb = math.tan(math.radians(self.max_climb_deg))
        self.slope_descent = math.tan(math.radians(self.max_descent_deg))
        self.degree = int(degree)
        self.samples_per_segment = int(samples_per_segment)
        self.easement_m = easement_s * self.speed_m_s
        # Least recently used first. A long leg flown to its end passes through one
        # structure per waypoint; each holds its OSQP workspace and bases (about 17 MB
        # at 200 segments), so only the recent ones are kept.
        self._problems: OrderedDict[tuple[int, bool], LegQP] = OrderedDict()
        self._constants: dict[tuple[tuple[int, ...], float], np.ndarray] = {}
        # One OSQP workspace per structure: the replanner's thread and a resume on the
        # control thread may both plan with this solver.
        self._lock = threading.Lock()
        # The kernels' machine code, loaded once per process before any leg is solved.
        kernels.load()

    def __getstate__(self) -> dict[str, Any]:
        # A plan made in a worker process travels pickled: the OSQP workspaces cannot
        # (nor need to: they are rebuilt on the first solve of each structure).
        state = dict(self.__dict__)
        state["_problems"] = OrderedDict()
        del state["_lock"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    def problem(self, n_segments: int, slope_rows: bool = True) -> LegQP:
        """The OSQP problem of legs of ``n_segments`` segments, with or without climb rows."""
        key = (n_segments, slope_rows)
        qp = self._problems.get(key)
        if qp is None:
            qp = LegQP(n_segments, self.degree, self.samples_per_segment, slope_rows=slope_rows)
            self._problems[key] = qp
            while len(self._problems) > MAX_STRUCTURES:
                self._problems.popitem(last=False)
        else:
            self._problems.move_to_end(key)
        return qp

    # ------------------------------------------------------------------ bounds
    def kappa_bounds(
        self,
        qp: LegQP,
        durations_s: np.ndarray,
        start: FlatState,
        end: FlatState,
        scale: float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Curvature bounds at the samples: ``kappa_max``, eased near the leg's ends.

        A leg joins its loiters with matching acceleration, so at a junction it has the
        loiter's curvature, which may exceed ``kappa_max`` (the paper's 45 m loiters have
        0.0222 1/m against legs bounded at 0.02). Within ``easement_m`` of such an end the
        bound relaxes linearly to the end's curvature, which keeps the QP feasible.
        Both bounds are multiplied by ``scale``.
        """
        kmax = self.kappa_max
        k_start, k_end = _curvature_of(start), _curvature_of(end)
        if abs(k_start) * 1.02 - kmax <= 0.0 and abs(k_end) * 1.02 - kmax <= 0.0:
            # Neither end to ease: the bounds are bounds_at's constants, and the samples'
            # times, which only the easement reads, are not needed.
            shape = (qp.n_kappa,)
            return self._constant(shape, -kmax * scale), self._constant(shape, kmax * scale)
        return self._eased_bounds(qp.sample_taus(durations_s), durations_s, k_start, k_end, scale)

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        points_enu_m: np.ndarray,
        start: FlatState,
        end: FlatState,
        durations_s: np.ndarray,
        linearise_ctrl: np.ndarray | None,
        dense_check: bool = True,
        retry_without_rows: bool = True,
    ) -> LegResult:
        """One solve; curvature rows when ``linearise_ctrl`` (the previous solution) is given.

        On a failed solve with curvature rows, retries once without them (DESIGN 3) when
        ``retry_without_rows``: planning a mission refines the leg it gets and checks it
        densely, so a leg that banks more than planned is brought back. The replanner
        turns it off: a replan that fails with its rows keeps the last plan (paper
        Sec. IV-B) rather than fly a piece with no bound on its curvature.
        ``core_ms`` in the diagnostics covers assembly, OSQP's update and solve, and the
        extraction of the control points; ``solve_ms`` adds the arc-length table and the
        curvature check (dense along the curve, or at the QP's samples when
        ``dense_check`` is off, as the replanner does at 10 Hz).
        """
        with self._lock:
            return self._solve(
                points_enu_m,
                start,
                end,
                durations_s,
                linearise_ctrl,
                dense_check,
                retry_without_rows,
            )

    def _solve(
        self,
        points_enu_m: np.ndarray,
        start: FlatState,
        end: FlatState,
        durations_s: np.ndarray,
        linearise_ctrl: np.ndarray | None,
        dense_check: bool,
        retry_without_rows: bool,
    ) -> LegResult:
        t_wall = time.perf_counter()
        points = np.asarray(points_enu_m, dtype=float)
        T = np.maximum(np.asarray(durations_s, dtype=float), MIN_SEGMENT_S)
        level = _is_level(points, start, end, min(self.slope_climb, self.slope_descent))
        qp = self.problem(points.shape[0] - 1, slope_rows=not level)
        lin = None
        if linearise_ctrl is not None:
            # The rows hold at the samples only; between them |kappa| can overshoot by
            # about 2%, so the rows ask for a little less than the bound that is checked.
            lo, hi = self.kappa_bounds(qp, T, start, end, ROW_MARGIN)
            if level:  # no climb rows: the leg stays level by itself
                lin = Linearisation(linearise_ctrl, lo, hi)
            else:
                s_lo, s_hi = self.slope_bounds_at(qp.slope_taus(T), T, start, end, SLOPE_ROW_MARGIN)
                lin = Linearisation(linearise_ctrl, lo, hi, s_lo, s_hi)
        res = qp.solve(points, start, end, T, lin)
        fallback = "none"
        osqp_s, iters = res.osqp_s, res.iterations
        if not res.ok and lin is not None and retry_without_rows:
            # A leg that banks more than planned is still flyable (the replans bring the
            # curvature back, Sec. IV-B); one that climbs more is not: drop the curvature
            # rows first, and every row only as the last resort (then checked below).
            retries: tuple[tuple[Linearisation | None, str], ...] = (
                ((None, "no-curvature"),)
                if level
                else ((replace(lin, curvature=False), "no-curvature"), (None, "no-rows"))
            )
            for retry, name in retries:
                res = qp.solve(points, start, end, T, retry)
                osqp_s += res.osqp_s
                iters += res.iterations
                fallback = name
                if res.ok:
                    break
        poly = PolyLeg(res.ctrl, T)
        core_ms = (time.perf_counter() - t_wall) * 1e3
        piece = LegPiece(poly, self.speed_m_s, start, end, points)
        if dense_check:
            max_k, worst = self.check_curvature(piece, T, start, end)
        else:
            if lin is None:
                max_k, worst = qp.sample_curvature_check(
                    res.ctrl, T, *self.kappa_bounds(qp, T, start, end)
                )
            else:  # the rows' bounds, without their margin
                max_k, worst = qp.sample_curvature_check(
                    res.ctrl, T, lin.kappa_lo, lin.kappa_hi, ROW_MARGIN
                )
            worst = max(worst, 0.0)
        if level:
            # Minimum jerk with every vertical condition (near) zero: z is constant to
            # the millimetres of the points' altitudes, nothing to check.
            climb = descent = excess = 0.0
        else:
            if dense_check:
                slopes, taus_c = self.dense_slopes(piece, T)
            else:
                slopes, taus_c = qp.sample_slopes(res.ctrl), qp.sample_taus(T)
            climb, descent, excess = self.check_slopes(slopes, taus_c, T, start, end)
        solve_ms = (time.perf_counter() - t_wall) * 1e3
        ok = res.ok and kernels.all_finite(res.ctrl)
        return LegResult(
            piece=piece,
            diagnostics=LegDiagnostics(
                solve_ms=solve_ms,
                core_ms=core_ms,
                osqp_ms=osqp_s * 1e3,
                iterations=iters,
                status=res.status,
                curvature_rows=lin is not None and fallback == "none",
                max_abs_kappa=max_k,
                worst_violation=worst,
                fallback=fallback,
                max_climb_deg=climb,
                max_descent_deg=descent,
                climb_excess_deg=excess,
            ),
            ok=ok,
        )

    def check_curvature(
        self,
        piece: LegPiece,
        durations_s: np.ndarray,
        start: FlatState,
        end: FlatState,
        per_segment: int = 64,
    ) -> tuple[float, float]:
        """Worst |kappa| of the planned curve, and its worst excess over the bound (1/m).

        Curvature is geometric, so the polynomial's own parameterisation gives the same
        value as the arc-length reference; this avoids re-parameterising every sample.
        """
        poly = piece.poly
        u = np.linspace(0.0, 1.0, per_segment + 1)
        n = poly.degree
        B1 = _dense_basis(n - 1, per_segment)
        B2 = _dense_basis(n - 2, per_segment)
        v = B1 @ poly.dctrl[1]  # (M, K+1, 3)
        a = B2 @ poly.dctrl[2]
        kappa = horizontal_curvature(v, a)
        max_abs = float(np.max(np.abs(kappa))) if kappa.size else 0.0
        # Bound at the same points, interpolated from the sample bounds by arc position.
        T = np.asarray(durations_s, dtype=float)
        t0 = np.concatenate([[0.0], np.cumsum(T)[:-1]])
        taus = (t0[:, None] + u[None, :] * T[:, None]).ravel()
        lo, hi = self.bounds_at(taus, T, start, end)
        k = kappa.ravel()
        worst = float(np.max(np.maximum(k - hi, lo - k), initial=0.0))
        return max_abs, max(worst, 0.0)

    def dense_slopes(
        self, piece: LegPiece, durations_s: np.ndarray, per_segment: int = 64
    ) -> tuple[np.ndarray, np.ndarray]:
        """``tan(gamma)`` along the planned curve and the local times where it was taken."""
        poly = piece.poly
        u = np.linspace(0.0, 1.0, per_segment + 1)
        v = (_dense_basis(poly.degree - 1, per_segment) @ poly.dctrl[1]).reshape(-1, 3)
        slopes = v[:, 2] / np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-9)
        T = np.asarray(durations_s, dtype=float)
        t0 = np.concatenate([[0.0], np.cumsum(T)[:-1]])
        return slopes, (t0[:, None] + u[None, :] * T[:, None]).ravel()

    def climb_excess_deg(self, piece: LegPiece) -> float:
        """Worst excess (deg) of a planned leg's flight-path angle over the limits."""
        T = piece.poly.durations_s
        slopes, taus = self.dense_slopes(piece, T)
        return self.check_slopes(slopes, taus, T, piece.start, piece.end)[2]

    def check_slopes(
        self,
        slopes: np.ndarray,
        taus: np.ndarray,
        durations_s: np.ndarray,
        start: FlatState,
        end: FlatState,
    ) -> tuple[float, float, float]:
        """Steepest climb and descent (deg, both >= 0) and the worst excess over the limits.

        The limits are those of :meth:`slope_bounds_at` (eased at an end that is itself
        steeper, as a replan from a state past the limit is).
        """
        if slopes.size == 0:
            return 0.0, 0.0, 0.0
        gamma = np.degrees(np.arctan(slopes))
        lo, hi = self.slope_bounds_at(taus, durations_s, start, end)
        excess = np.maximum(gamma - np.degrees(np.arctan(hi)), np.degrees(np.arctan(lo)) - gamma)
        return (
            max(float(gamma.max()), 0.0),
            max(float(-gamma.min()), 0.0),
            max(float(excess.max()), 0.0),
        )

    def slope_bounds_at(
        self,
        taus: np.ndarray,
        durations_s: np.ndarray,
        start: FlatState,
        end: FlatState,
        scale: float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on ``tan(gamma)`` at local times ``taus``: descent below, climb above.

        Loiters are level and a replan starts from a plan within the limits, so the ends
        are normally inside them. An end that is not (a joining leg from an aircraft
        climbing hard, a replan started just past the limit) is eased as the curvature
        is (:meth:`bounds_at`): within ``easement_m`` of it the bound relaxes linearly
        to the end's own slope, which keeps the QP feasible. Both bounds times ``scale``.
        """
        hi = np.full(taus.shape, self.slope_climb * scale)
        lo = np.full(taus.shape, -self.slope_descent * scale)
        rate = self.speed_m_s / self.easement_m
        total_s = float(np.sum(durations_s))
        for state, at_end in ((start, False), (end, True)):
            slope = _slope_of(state)
            distance = (total_s - taus) if at_end else taus
            fade = np.maximum(0.0, 1.0 - rate * distance)
            if slope > self.slope_climb:
                hi = np.maximum(
                    hi, scale * (self.slope_climb + (slope * 1.02 - self.slope_climb) * fade)
                )
            elif slope < -self.slope_descent:
                lo = np.minimum(
                    lo, scale * (-self.slope_descent + (slope * 1.02 + self.slope_descent) * fade)
                )
        return lo, hi

    def bounds_at(
        self,
        taus: np.ndarray,
        durations_s: np.ndarray,
        start: FlatState,
        end: FlatState,
        scale: float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Curvature bounds at local times ``taus`` of a leg with these durations.

        The eased bound ``kappa_max + excess * max(0, 1 - distance / easement)`` is the
        larger of ``kappa_max`` and a line in ``tau``, which is how it is computed: this
        runs on every replan.
        """
        return self._eased_bounds(
            taus, durations_s, _curvature_of(start), _curvature_of(end), scale
        )

    def _eased_bounds(
        self,
        taus: np.ndarray,
        durations_s: np.ndarray,
        kappa_start: float,
        kappa_end: float,
        scale: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`bounds_at` from the ends' curvatures (1/m)."""
        kmax = self.kappa_max * scale
        rate = self.speed_m_s / self.easement_m  # 1/s: the easement's slope in tau
        eased: dict[bool, np.ndarray] = {}  # by side: True for the positive bound
        for k_end, at_end in ((kappa_start, False), (kappa_end, True)):
            excess = abs(k_end) * 1.02 - self.kappa_max
            if excess <= 0.0:  # the usual case: the end is within the bound, nothing to ease
                continue
            total_s = sum(np.asarray(durations_s, dtype=float).tolist())
            excess *= scale
            # start: kmax + excess (1 - rate tau); end: kmax + excess (1 - rate (total - tau))
            slope = excess * rate if at_end else -excess * rate
            offset = kmax + excess - (excess * rate * total_s if at_end else 0.0)
            side = k_end > 0
            floor: np.ndarray | float = eased.get(side, kmax)
            if isinstance(floor, float) and taus.ndim == 1 and taus.dtype == np.float64:
                eased[side] = kernels.eased_bound(taus, slope, offset, floor)
            else:  # both ends ease one side: the larger of the two lines
                eased[side] = np.maximum(taus * slope + offset, floor)
        hi = eased[True] if True in eased else self._constant(taus.shape, kmax)
        lo = -eased[False] if False in eased else self._constant(taus.shape, -kmax)
        return lo, hi

    def _constant(self, shape: tuple[int, ...], value: float) -> np.ndarray:
        """A read-only array of one value, made once per shape and value."""
        key = (shape, value)
        out = self._constants.get(key)
        if out is None:
            out = np.full(shape, value)
            out.setflags(write=False)
            self._constants[key] = out
        return out


#: A leg is level (no climb rows) when its points' slopes and its ends' are below this
#: fraction of the climb and descent limits: item altitudes from geodetic coordinates
#: differ by the Earth's curvature (8 mm over 300 m), which is no climb.
_LEVEL_FRACTION = 0.01
#: Vertical acceleration (m/s^2) and jerk (m/s^3) below which an end is level.
_LEVEL_ACCEL = 1e-3


def _is_level(
    points_enu_m: np.ndarray, start: FlatState, end: FlatState, slope_limit: float
) -> bool:
    """Points nearly at one altitude and both ends nearly level: the leg stays level."""
    d = points_enu_m[1:] - points_enu_m[:-1]
    tolerance = _LEVEL_FRACTION * slope_limit
    if kernels.steepest_slope(d, np.hypot(d[:, 0], d[:, 1])) > tolerance:
        return False
    return all(
        abs(_slope_of(state)) <= tolerance
        and abs(float(state.a_enu_m_s2[2])) <= _LEVEL_ACCEL
        and abs(float(state.j_enu_m_s3[2])) <= _LEVEL_ACCEL
        for state in (start, end)
    )


def _slope_of(state: FlatState) -> float:
    """``tan(gamma)`` of a state's velocity (0 when it does not move horizontally)."""
    vx, vy, vz = state.v_enu_m_s[:3].tolist()
    h = math.hypot(vx, vy)
    return vz / h if h > 1e-6 else 0.0


def _curvature_of(state: FlatState) -> float:
    vx, vy = state.v_enu_m_s[:2].tolist()
    ax, ay = state.a_enu_m_s2[:2].tolist()
    s2 = max(vx * vx + vy * vy, 1e-12)
    return (vx * ay - vy * ax) / (s2 * s2**0.5)


_DENSE_CACHE: dict[tuple[int, int], np.ndarray] = {}


def _dense_basis(m: int, per_segment: int) -> np.ndarray:
    key = (m, per_segment)
    B = _DENSE_CACHE.get(key)
    if B is None:
        B = bernstein.basis(m, np.linspace(0.0, 1.0, per_segment + 1))
        _DENSE_CACHE[key] = B
    return B
