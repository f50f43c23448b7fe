"""Joining a mission from wherever the aircraft is (a real vehicle is not placed on it).

A Bernstein leg from the aircraft's position and heading, at cruise speed, to the start
of the mission reference, matching its velocity, acceleration and jerk there; the
reference then goes on as planned, shifted in time.

The joining leg is bounded: a vehicle farther than the mission's
``max_join_distance_m`` from the start is refused (a simulator left at its default
home 6,300 km away once had the planner split a leg into 31,000 segments, 8 s a
replan), and its planning stops refining at a deadline (the first solve is kept).
:func:`join_refusal` tells the reason before a flight starts, so the command line and
the server can refuse it without taking control of the aircraft.

An aircraft too far above or below the start for the straight line (PX4's Hold
circles 100 m up; the mission starts at 50 m, 200 m away) joins by a detour: one more
point off to the side makes the leg long enough to climb or descend within the limits
(at 60 or 45 % of them, off to either side or ahead), as a pilot would fly a wider
pattern rather than dive.
"""

from __future__ import annotations

import math
import time

import numpy as np

from gcs.core.reference import FlatState
from gcs.mission import Mission

from .legs import CLIMB_TOLERANCE_DEG, LegSolver
from .pieces import LegPiece
from .plan import PlanningError, refine_leg
from .reference import MissionReference, PieceInfo, Scheduled

#: ``PieceInfo.leg`` of the joining leg (the pause/abort loiter is -1).
JOIN_LEG = -2
#: Planning time (s, of the planning thread's CPU) after which the joining leg's
#: refinement stops and keeps its best pass: a 20 km leg (100 segments) takes about half
#: a second on a laptop. CPU, not wall, time: on a loaded machine (other processes, the
#: server's other threads) the same work takes longer by the clock, and a deadline on
#: the clock cut the detours short and refused joins an idle machine flew.
JOIN_DEADLINE_S = 2.0


class JoinRefusedError(PlanningError):
    """The aircraft cannot join the mission from where it is (the reason is the message)."""


def join_refusal(mission: Mission, reference: MissionReference, p_enu_m: np.ndarray) -> str | None:
    """Why a vehicle at ``p_enu_m`` (the mission's world frame) cannot join, or None.

    Too far from the mission's start (more than ``max_join_distance_m``); a climb or
    descent is flown by a detour (:func:`joined`), so it is no reason.
    """
    s = mission.settings
    target = np.asarray(reference.sample(0.0).p_enu_m, dtype=float).reshape(3)
    p = np.asarray(p_enu_m, dtype=float).reshape(3)
    if not np.all(np.isfinite(p)):
        return "the vehicle's position is unknown (no position estimate yet)"
    d = target - p
    distance_m = float(np.linalg.norm(d))
    if distance_m > s.max_join_distance_m:
        return (
            f"the vehicle is {_km(distance_m)} from the start of the mission, farther than "
            f"max_join_distance_m {_km(s.max_join_distance_m)}: check the mission's home "
            "and the vehicle's position"
        )
    return None


def joined(
    reference: MissionReference,
    solver: LegSolver,
    p_enu_m: np.ndarray,
    v_enu_m_s: np.ndarray,
    refine_iterations: int = 6,
    mission: Mission | None = None,
    deadline_s: float = JOIN_DEADLINE_S,
) -> MissionReference:
    """``reference`` preceded by a leg from ``p`` (flying along ``v``) to its start.

    Raises :class:`JoinRefusedError` when ``mission`` is given and :func:`join_refusal` has
    a reason, or when the leg planned climbs more steeply than the limits; PlanningError
    when no leg can be planned. The leg starts level-ish: the aircraft's heading, with
    its flight-path angle clipped to the limits (the feedback takes up the rest); it
    goes by a detour point when the straight line is too steep (:func:`detour_candidates`),
    the first way within the limits, while the deadline lasts.
    """
    if mission is not None:
        reason = join_refusal(mission, reference, p_enu_m)
        if reason is not None:
            raise JoinRefusedError(reason)
    V = reference.speed_m_s
    target = reference.sample(0.0)
    p = np.asarray(p_enu_m, dtype=float).reshape(3)
    v = np.asarray(v_enu_m_s, dtype=float).reshape(3)
    speed = float(np.linalg.norm(v))
    direction = (
        v / speed
        if speed > 1.0
        else (target.p_enu_m - p) / max(np.linalg.norm(target.p_enu_m - p), 1e-6)
    )
    start = FlatState(p, V * _within_slopes(direction, solver), np.zeros(3), np.zeros(3))
    end = target.flat_state()
    deadline = time.thread_time() + deadline_s
    piece: LegPiece | None = None
    excess_deg = math.inf
    for points in detour_candidates(p, target.p_enu_m, direction, solver):
        if piece is not None and time.thread_time() > deadline:
            break
        candidate, _ = refine_leg(
            solver,
            points,
            start,
            end,
            refine_iterations,
            label="joining leg",
            deadline=deadline,
            earth=None if mission is None else mission.home,
        )
        candidate_excess_deg = solver.climb_excess_deg(candidate)
        if candidate_excess_deg < excess_deg:
            piece, excess_deg = candidate, candidate_excess_deg
        if excess_deg <= CLIMB_TOLERANCE_DEG:
            break
    if piece is None or excess_deg > CLIMB_TOLERANCE_DEG:
        raise JoinRefusedError(
            f"the joining leg would climb or descend {excess_deg:.1f} deg more steeply than "
            "the limits by every way tried: bring the vehicle nearer the mission's start "
            "altitude first"
        )
    d = piece.duration_s
    entries = (
        Scheduled(0.0, d, piece, PieceInfo("bernstein", JOIN_LEG, ())),
        *(Scheduled(e.t0_s + d, e.duration_s, e.piece, e.info) for e in reference.entries),
    )
    return MissionReference(entries, reference.cycle, V)


#: Fractions of the climb and descent limits a detour is laid out for, tried in turn:
#: the smooth leg through the detour point needs more than the straight average, and
#: how much depends on the turns (0.8 left a join from 100 m up, 190 m away, 26 deg too
#: steep where 0.6 flew it within the limits).
DETOUR_SLOPE_FRACTIONS = (0.6, 0.45)


def detour_candidates(
    p_enu_m: np.ndarray, target_enu_m: np.ndarray, direction: np.ndarray, solver: LegSolver
) -> list[np.ndarray]:
    """The joining leg's points to try, in order: straight there, else by a detour.

    A detour is one more point making the leg long enough to climb or descend at
    :data:`DETOUR_SLOPE_FRACTIONS` of the limit: off to the side on the chord's
    perpendicular bisector (the side the aircraft heads towards first), or ahead along
    the aircraft's heading (fly on, then turn back); its altitude is in proportion.
    Which one the smooth leg flies within the limits depends on where the aircraft
    heads, so :func:`joined` tries them in turn.
    """
    p = np.asarray(p_enu_m, dtype=float)
    q = np.asarray(target_enu_m, dtype=float)
    d = q - p
    chord_m = float(np.hypot(d[0], d[1]))
    rise_m = float(d[2])
    slope = solver.slope_climb if rise_m > 0 else solver.slope_descent
    if abs(rise_m) / (DETOUR_SLOPE_FRACTIONS[0] * slope) <= chord_m:
        return [np.vstack([p, q])]
    along = d[:2] / chord_m if chord_m > 1e-6 else np.array([1.0, 0.0])
    heading = np.asarray(direction[:2], dtype=float)
    norm = float(np.hypot(heading[0], heading[1]))
    heading = heading / norm if norm > 1e-6 else along
    side = np.array([-along[1], along[0]])
    if float(np.dot(side, heading)) < 0.0:
        side = -side
    mid = 0.5 * (p[:2] + q[:2])
    out = []
    for fraction in DETOUR_SLOPE_FRACTIONS:
        needed_m = abs(rise_m) / (fraction * slope)
        offset_m = math.sqrt(max((needed_m / 2.0) ** 2 - (chord_m / 2.0) ** 2, 0.0))
        for w_xy in (mid + offset_m * side, mid - offset_m * side):
            out.append(_via(p, q, w_xy))
        out.append(_via(p, q, p[:2] + 0.5 * (needed_m + chord_m) * heading))
    return out


def _via(p: np.ndarray, q: np.ndarray, w_xy: np.ndarray) -> np.ndarray:
    """``p``, a point over ``w_xy`` at the altitude in proportion of the way, ``q``."""
    first = float(np.hypot(*(w_xy - p[:2])))
    second = float(np.hypot(*(q[:2] - w_xy)))
    z = p[2] + (q[2] - p[2]) * first / max(first + second, 1e-9)
    return np.vstack([p, [w_xy[0], w_xy[1], z], q])


def _within_slopes(direction: np.ndarray, solver: LegSolver) -> np.ndarray:
    """A unit direction with its flight-path angle clipped to the solver's limits."""
    h = float(np.hypot(direction[0], direction[1]))
    if h < 1e-6:  # straight up or down: no heading to keep, so level towards east
        return np.array([1.0, 0.0, 0.0])
    slope = min(max(float(direction[2]) / h, -solver.slope_descent), solver.slope_climb)
    out = np.array([direction[0] / h, direction[1] / h, slope])
    return out / float(np.linalg.norm(out))


def _km(distance_m: float) -> str:
    return f"{distance_m / 1000.0:,.1f} km" if distance_m >= 1000.0 else f"{distance_m:.0f} m"
