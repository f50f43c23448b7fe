"""Continuous replanning (paper Sec. IV-B and V): re-linearise the curvature rows.

At time ``t`` the replanner plans the rest of the current leg again, starting from the
current reference's state at ``t + t_opt`` (the expected solve time), so the switch is
continuous; the curvature rows are linearised around the last solution, so violations
shrink from one replan to the next; the climb rows hold the flight-path angle within the
mission's limits. It never raises and never returns NaN: on a failed solve it keeps the
last plan (the last feasible solution, Sec. IV-B), else (if even that is unusable)
loiters around the current reference point. It does not solve again without the rows:
such a piece has no bound on its curvature (cusps of up to 1400 1/m were seen beside a
sharp corner). A new plan that climbs or descends more steeply than the limits is never
applied either (the last plan is kept).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

import numpy as np

from gcs.core.reference import FlatState, ReferenceSample

from . import kernels
from .legs import CLIMB_TOLERANCE_DEG, MIN_SEGMENT_S, LegResult, LegSolver
from .pieces import LegPiece, PolyLeg, loiter_at
from .reference import MissionReference, PieceInfo

#: The first segment of a replanned leg is at least this long; closer to a waypoint the
#: new plan starts at the waypoint itself.
MIN_FIRST_SEGMENT_S = 1.0
#: Most segments a replan solves again (its horizon). A replan re-solved the whole rest
#: of the leg, and its solve grows with the leg (paper Fig. "optimization time"): 97 ms
#: a replan, 150 ms at the 95th percentile, on a 500-waypoint survey leg, more than the
#: 10 Hz period, and a simulated flight of it ran at 0.6x real time. Beyond the horizon
#: the last plan is kept as it is, joined at a waypoint with its own position, velocity,
#: acceleration and jerk (C3); 24 segments reach 2.4 km or more ahead (a segment is 100
#: to 200 m on long legs), far beyond what the curvature rows still have to shape. The
#: paper's legs (fewer segments) are replanned whole, as before.
HORIZON_SEGMENTS = 24


@dataclass(frozen=True)
class ReplanDiagnostics:
    """One replan: when, what the solver said, and what was done."""

    t_s: float
    t_switch_s: float
    leg: int
    solve_ms: float
    core_ms: float
    osqp_ms: float
    iterations: int
    status: str
    max_abs_kappa: float
    worst_violation: float
    action: str  # "replanned" | "skipped" | "kept" | "loiter"
    fallback: str = "none"  # always "none": a replan is never solved without its rows
    reason: str = ""
    remaining_waypoints: int = 0


@dataclass(frozen=True)
class ReplanResult:
    """The new reference; ``piece`` is the rest of the leg as it now is, ``solved`` the
    part of it this replan solved (the horizon; all of it on a short leg), which is all
    a check of the new plan needs to read: beyond it the last plan is kept."""

    reference: MissionReference
    diagnostics: ReplanDiagnostics
    piece: LegPiece | None = None
    solved: LegPiece | None = None


class Replanner:
    """Replans the leg being flown; one per flight (it owns the OSQP problems)."""

    def __init__(self, solver: LegSolver, t_opt_s: float = 0.005) -> None:
        self.solver = solver
        self.t_opt_s = float(t_opt_s)

    def replan(self, reference: MissionReference, t_s: float) -> ReplanResult:
        """The next plan from the reference's state at ``t_s + t_opt``; never raises."""
        t_wall = time.perf_counter()
        t_switch = float(t_s) + self.t_opt_s
        try:
            return self._replan(reference, float(t_s), t_switch, t_wall)
        except Exception as exc:  # a planner bug must not take the flight down
            return self._keep_or_loiter(reference, float(t_s), t_switch, t_wall, f"error: {exc!r}")

    # ------------------------------------------------------------------ internals
    def _replan(
        self, reference: MissionReference, t_s: float, t_switch: float, t_wall: float
    ) -> ReplanResult:
        ref = reference.extended(t_switch + 1.0)
        entry = ref.entry_at(t_switch)
        if not _finite(ref.sample(t_switch)):
            return self._keep_or_loiter(ref, t_s, t_switch, t_wall, "non-finite reference")
        if entry.info.kind != "bernstein" or not isinstance(entry.piece, LegPiece):
            return self._skip(ref, t_s, t_switch, entry.info, t_wall, "on a loiter")
        leg: LegPiece = entry.piece
        J = leg.junction_tau_s
        tau = t_switch - entry.t0_s
        k = int(np.searchsorted(J, tau + 1e-9, side="right"))  # next point ahead
        if k < len(J) and J[k] - tau < MIN_FIRST_SEGMENT_S:
            # Too close to the next point for a well-posed first segment: start there.
            tau = float(J[k])
            t_switch = entry.t0_s + tau
            k += 1
        if k >= len(J):
            return self._skip(ref, t_s, t_switch, entry.info, t_wall, "at the end of the leg")
        start = ref.sample(t_switch)
        if not _finite(start):
            return self._keep_or_loiter(ref, t_s, t_switch, t_wall, "non-finite reference")
        start_state = FlatState(start.p_enu_m, start.v_enu_m_s, start.a_enu_m_s2, start.j_enu_m_s3)
        # The points from the start on and their durations (refined_durations of the
        # last plan's arc lengths, the first one from tau) in one kernel.
        points, durations = kernels.replan_segments(
            start.p_enu_m, leg.points_enu_m, k, J, tau, leg.speed_m_s, MIN_SEGMENT_S
        )
        lin = self._linearisation_ctrl(leg, tau, k)
        remaining = len(points) - 2
        end = leg.end
        tail: int | None = None  # the last plan's first segment kept beyond the horizon
        if len(points) - 1 > HORIZON_SEGMENTS:
            h = HORIZON_SEGMENTS
            tail = k + h - 1  # the old segment that starts at the horizon's last point
            points, durations, lin = points[: h + 1], durations[:h], lin[:h]
            # Its state there in its own polynomial time: the two join as one polynomial.
            p, v, a, j = leg.poly.derivatives_one(tail, 0.0)
            end = FlatState(p, v, a, j)
        result: LegResult = self.solver.solve(
            points,
            start_state,
            end,
            durations,
            lin,
            dense_check=False,
            retry_without_rows=False,
        )
        d = result.diagnostics
        if not result.ok:
            return self._keep_or_loiter(ref, t_s, t_switch, t_wall, f"solve failed: {d.status}")
        if d.climb_excess_deg > CLIMB_TOLERANCE_DEG:
            # The controller must never be asked for more climb than the aircraft has.
            return self._keep_or_loiter(
                ref,
                t_s,
                t_switch,
                t_wall,
                f"the new plan is {d.climb_excess_deg:.2f} deg steeper than the climb limits",
            )
        piece = result.piece
        if tail is not None:
            poly = PolyLeg(
                np.concatenate([piece.poly.ctrl, leg.poly.ctrl[tail:]]),
                np.concatenate([piece.poly.durations_s, leg.poly.durations_s[tail:]]),
            )
            kept = leg.points_enu_m[tail + 1 :]
            piece = LegPiece(poly, leg.speed_m_s, start_state, leg.end, np.vstack([points, kept]))
        new_ref = ref.spliced(t_switch, piece)
        return ReplanResult(
            reference=new_ref,
            diagnostics=ReplanDiagnostics(
                t_s=t_s,
                t_switch_s=t_switch,
                leg=entry.info.leg,
                solve_ms=(time.perf_counter() - t_wall) * 1e3,
                core_ms=d.core_ms,
                osqp_ms=d.osqp_ms,
                iterations=d.iterations,
                status=d.status,
                max_abs_kappa=d.max_abs_kappa,
                worst_violation=d.worst_violation,
                action="replanned",
                fallback=d.fallback,
                remaining_waypoints=remaining,
            ),
            piece=piece,
            solved=result.piece,
        )

    @staticmethod
    def _linearisation_ctrl(leg: LegPiece, tau: float, k: int) -> np.ndarray:
        """The last solution from ``tau`` on, as control points of the new segments."""
        ctrl = leg.poly.ctrl
        seg, u = leg.locate_one(leg.speed_m_s * tau)
        # tau lies in segment k - 1; found in an earlier one, it sits on the junction
        # where k - 1 starts (a replan that starts at a waypoint), and the whole segment
        # is what is left of it. (Splitting at its end instead would linearise around a
        # curve that does not move: zero speed, unbounded curvature.)
        whole = seg != k - 1 or u <= 0.0
        # The right half of bernstein.split and the segments after it, in one kernel.
        return kernels.linearisation_ctrl(ctrl, k, u, whole)

    def _skip(
        self,
        ref: MissionReference,
        t_s: float,
        t_switch: float,
        info: PieceInfo,
        t_wall: float,
        reason: str,
    ) -> ReplanResult:
        return ReplanResult(
            ref, _no_solve(t_s, t_switch, info.leg, t_wall, "skipped", "skipped", reason)
        )

    def _keep_or_loiter(
        self, ref: MissionReference, t_s: float, t_switch: float, t_wall: float, reason: str
    ) -> ReplanResult:
        """Keep flying the last plan if it is usable, else loiter where the reference is."""
        action = "kept"
        out = ref
        try:
            usable = _finite(ref.sample(t_switch))
        except Exception:
            usable = False
        if not usable:
            action = "loiter"
            out = safe_loiter(ref, t_switch, self.solver.kappa_max, self.solver.speed_m_s)
        leg = -1
        with contextlib.suppress(Exception):
            leg = ref.entry_at(t_switch).info.leg
        return ReplanResult(out, _no_solve(t_s, t_switch, leg, t_wall, "failed", action, reason))


def _no_solve(
    t_s: float, t_switch: float, leg: int, t_wall: float, status: str, action: str, reason: str
) -> ReplanDiagnostics:
    """Diagnostics of a replan that produced no new leg."""
    return ReplanDiagnostics(
        t_s=t_s,
        t_switch_s=t_switch,
        leg=leg,
        solve_ms=(time.perf_counter() - t_wall) * 1e3,
        core_ms=0.0,
        osqp_ms=0.0,
        iterations=0,
        status=status,
        max_abs_kappa=0.0,
        worst_violation=0.0,
        action=action,
        reason=reason,
    )


def _finite(s: ReferenceSample) -> bool:
    # One kernel over the four 3-vectors: four numpy reductions cost more than the
    # replan's skip itself, and this runs on every replan (twice on one that solves).
    return kernels.all_finite_4(s.p_enu_m, s.v_enu_m_s, s.a_enu_m_s2, s.j_enu_m_s3)


def safe_loiter(
    ref: MissionReference, t_s: float, kappa_max: float, speed_m_s: float
) -> MissionReference:
    """The reference with a loiter from ``t_s`` on, around the last usable point."""
    for dt in (0.0, -0.1, -0.5, -1.0, -5.0):
        try:
            s = ref.sample(max(t_s + dt, 0.0))
            if np.all(np.isfinite(s.p_enu_m)) and np.all(np.isfinite(s.v_enu_m_s)):
                break
        except Exception:
            continue
    else:
        s = None
    if s is None:
        piece = loiter_at(
            np.zeros(3), np.array([speed_m_s, 0, 0]), np.zeros(3), 1.0 / kappa_max, speed_m_s
        )
    else:
        piece = loiter_at(s.p_enu_m, s.v_enu_m_s, s.a_enu_m_s2, 1.0 / kappa_max, speed_m_s)
    return ref.replaced_from(t_s, piece, PieceInfo("loiter", -1, ()))
