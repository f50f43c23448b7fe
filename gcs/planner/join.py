"""Joining a mission from wherever the aircraft is (a real vehicle is not placed on it).

A Bernstein leg from the aircraft's position and heading, at cruise speed, to the start
of the mission reference, matching its velocity, acceleration and jerk there; the
reference then goes on as planned, shifted in time.
"""

from __future__ import annotations

import numpy as np

from gcs.core.reference import FlatState

from .legs import LegSolver
from .plan import refine_leg
from .reference import MissionReference, PieceInfo, Scheduled

#: ``PieceInfo.leg`` of the joining leg (the pause/abort loiter is -1).
JOIN_LEG = -2


def joined(
    reference: MissionReference,
    solver: LegSolver,
    p_enu_m: np.ndarray,
    v_enu_m_s: np.ndarray,
    refine_iterations: int = 6,
) -> MissionReference:
    """``reference`` preceded by a leg from ``p`` (flying along ``v``) to its start.

    Raises PlanningError when no leg can be planned.
    """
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
    start = FlatState(p, V * direction, np.zeros(3), np.zeros(3))
    end = target.flat_state()
    points = np.vstack([p, target.p_enu_m])
    piece, _ = refine_leg(solver, points, start, end, refine_iterations, label="joining leg")
    d = piece.duration_s
    entries = (
        Scheduled(0.0, d, piece, PieceInfo("bernstein", JOIN_LEG, ())),
        *(Scheduled(e.t0_s + d, e.duration_s, e.piece, e.info) for e in reference.entries),
    )
    return MissionReference(entries, reference.cycle, V)
