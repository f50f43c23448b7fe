"""Reports of a planned mission: per-leg length, curvature, bank, solve time; samples.

The keys here are what `gcs plan --json` prints and what scripts depend on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.core.reference import ReferenceSample

from .legs import CLIMB_TOLERANCE_DEG
from .pieces import TWO_PI, LoiterPiece, horizontal_curvature
from .plan import KAPPA_TOLERANCE, MissionPlan, bank_angle_deg
from .reference import MissionReference, Scheduled
from .replanner import ReplanDiagnostics, Replanner

#: Step of the samples behind the per-leg figures (0.28 m at 14 m/s).
METRIC_DT_S = 0.02
#: Step of the samples behind a loiter's figures.
LOITER_METRIC_DT_S = 0.4
#: A leg's ``status`` when its reference breaks the curvature bound, whatever the
#: solver said (its ``solver_status``): such a leg is not flyable as planned.
OVER_KAPPA_STATUS = "over the curvature bound"
#: Violation kinds of the report and the per-leg flag each stands for.
_VIOLATIONS = (
    ("kappa", "exceeds_kappa_max"),
    ("bank", "exceeds_bank_limit"),
    ("climb", "exceeds_climb_limit"),
    ("descent", "exceeds_descent_limit"),
)


@dataclass(frozen=True)
class LegWindow:
    """Where one report leg lies on a reference's time line."""

    number: int
    kind: str
    items: tuple[int, ...]
    t0_s: float
    t1_s: float
    entries: tuple[Scheduled, ...]


def lap_of(plan: MissionPlan) -> int:
    """Which lap of the reference the report describes: the first full cycle, if any."""
    return 1 if plan.cycle else 0


def leg_windows(plan: MissionPlan, reference: MissionReference) -> list[LegWindow]:
    """The report's legs (one lap, flight order) located on ``reference``."""
    lap = lap_of(plan)
    horizon = plan.reference().concrete_end_s + 2.0 * max(plan.lap_duration_s(), 1.0)
    ref = reference.extended(horizon)
    windows = []
    for pp in plan.legs():
        entries = tuple(e for e in ref.entries if e.info.leg == pp.info.leg and e.info.lap == lap)
        if not entries:
            continue
        t0 = entries[0].t0_s
        last = entries[-1]
        t1 = last.t1_s
        if not math.isfinite(t1):  # a final loiter: report one turn of it
            piece = last.piece
            assert isinstance(piece, LoiterPiece)
            t1 = last.t0_s + TWO_PI / piece.circle.rate_rad_s
        windows.append(LegWindow(pp.info.leg, pp.info.kind, pp.info.items, t0, t1, entries))
    return windows


def replan_legs(
    plan: MissionPlan,
    iterations: int,
    reference: MissionReference | None = None,
    check: Callable[[], None] | None = None,
) -> tuple[MissionReference, dict[int, list[ReplanDiagnostics]]]:
    """Run ``iterations`` successive replans on each Bernstein leg of the lap, as a flight.

    Replans come at the mission's replanning rate from the start of each leg; the
    expected solve time is taken as zero so that the result does not depend on the
    machine. ``check`` is called before each replan and may raise to stop: the
    replanner never raises (a flight must not fall for a planner bug), so an exception
    raised inside a replan, a deadline's included, is only one replan kept.
    """
    ref = reference or plan.reference()
    replanner = Replanner(plan.solver, t_opt_s=0.0)
    dt = 1.0 / plan.mission.settings.replan_rate_hz
    log: dict[int, list[ReplanDiagnostics]] = {}
    for w in leg_windows(plan, ref):
        if w.kind != "bernstein":
            continue
        # Windows move as earlier legs are replanned: find this leg again each time.
        window = next(x for x in leg_windows(plan, ref) if x.number == w.number)
        t = window.t0_s
        for _ in range(iterations):
            if check is not None:
                check()
            t += dt
            result = replanner.replan(ref, t)
            ref = result.reference
            log.setdefault(w.number, []).append(result.diagnostics)
    return ref, log


def sample_window(
    reference: MissionReference, t0_s: float, t1_s: float, dt_s: float
) -> tuple[np.ndarray, ReferenceSample]:
    """Samples of a reference on ``[t0, t1]`` every ``dt_s`` (end included)."""
    n = max(math.floor((t1_s - t0_s) / dt_s + 1e-9) + 1, 2)
    t = t0_s + dt_s * np.arange(n)
    return t, reference.sample(t)


def peak_abs_kappa(
    reference: MissionReference, t_s: np.ndarray, kappa: np.ndarray, window: LegWindow
) -> float:
    """Largest |kappa| of a leg: its samples' peak, refined on a 50 times finer step
    around it (a cusp is narrower than one step: 2.3 1/m on the step, 2.87 at its top)."""
    i = int(np.argmax(np.abs(kappa)))
    t = np.linspace(
        max(float(t_s[max(i - 1, 0)]), window.t0_s),
        min(float(t_s[min(i + 1, len(t_s) - 1)]), window.t1_s),
        101,
    )
    smp = reference.sample(t)
    fine = np.abs(horizontal_curvature(smp.v_enu_m_s, smp.a_enu_m_s2))
    return float(max(np.max(fine), abs(kappa[i])))


def plan_report(
    plan: MissionPlan,
    reference: MissionReference | None = None,
    replans: dict[int, list[ReplanDiagnostics]] | None = None,
    replan_iterations: int = 0,
) -> dict[str, Any]:
    """The report of `gcs plan --json` (keys are relied on by scripts)."""
    s = plan.mission.settings
    V = s.cruise_airspeed_m_s
    ref = reference or plan.reference()
    replans = replans or {}
    legs: list[dict[str, Any]] = []
    total_length = 0.0
    for w in leg_windows(plan, ref):
        # A loiter is a level circle flown at constant speed (constant |kappa|, no
        # climb): a coarser step gives the same figures for a twentieth of the samples.
        step = METRIC_DT_S if w.kind == "bernstein" else LOITER_METRIC_DT_S
        t, smp = sample_window(ref, w.t0_s, w.t1_s, step)
        kappa = horizontal_curvature(smp.v_enu_m_s, smp.a_enu_m_s2)
        # A loiter's curvature is constant: only a leg's peak needs refining.
        peak = (
            peak_abs_kappa(ref, t, kappa, w)
            if w.kind == "bernstein"
            else float(np.max(np.abs(kappa)))
        )
        vz = smp.v_enu_m_s[:, 2]
        v_xy = np.maximum(np.hypot(smp.v_enu_m_s[:, 0], smp.v_enu_m_s[:, 1]), 1e-9)
        gamma = np.degrees(np.arctan2(vz, v_xy))
        length = (w.t1_s - w.t0_s) * V
        total_length += length
        pp = next(p for p in plan.legs() if p.info.leg == w.number)
        entry: dict[str, Any] = {
            "index": len(legs),
            "kind": w.kind,
            "items": list(w.items),
            "waypoints": len(w.items) if w.kind == "bernstein" else 0,
            "length_m": round(length, 3),
            "duration_s": round(w.t1_s - w.t0_s, 3),
            "max_abs_kappa": peak,
            # Downwind in the wind planned for (at cruise in still air).
            "max_bank_deg": float(bank_angle_deg(np.array(peak), s.turn_speed_m_s)),
            # Flight-path angle up and down (deg, both >= 0), against the mission's limits.
            "max_climb_deg": max(float(np.max(gamma)), 0.0),
            "max_descent_deg": max(float(-np.min(gamma)), 0.0),
            "solve_ms": 0.0,
        }
        if w.kind == "loiter":
            piece = w.entries[0].piece
            assert isinstance(piece, LoiterPiece)
            entry["radius_m"] = piece.circle.radius_m
            entry["clockwise"] = not piece.circle.ccw
            entry["turns_flown"] = round((w.t1_s - w.t0_s) * piece.circle.rate_rad_s / TWO_PI, 3)
        else:
            history = replans.get(w.number) or []
            if history:
                last = history[-1]
                entry.update(
                    solve_ms=last.solve_ms,
                    osqp_ms=last.osqp_ms,
                    iterations=last.iterations,
                    status=last.status,
                    worst_violation=last.worst_violation,
                    replans=len(history),
                    worst_violation_by_replan=[d.worst_violation for d in history],
                )
            else:
                d = pp.diagnostics
                assert d is not None
                entry.update(
                    solve_ms=d.solve_ms,
                    osqp_ms=d.osqp_ms,
                    iterations=d.iterations,
                    status=d.status,
                    worst_violation=d.worst_violation,
                    refine_passes=len(pp.history),
                    plan_ms=sum(h.solve_ms for h in pp.history),
                )
            # The reference itself, sampled on a fine step, against the leg's bound:
            # kappa_max, eased at each end to the loiter it joins (Sec. IV; a leg into a
            # 45 m loiter ends at 0.0222 1/m). The solver's worst_violation is checked
            # on its own samples and linearisation: a leg it calls "solved" can still
            # have a cusp (a join at 19 1/m has been seen).
            bound = max(s.kappa_max, float(abs(kappa[0])), float(abs(kappa[-1])))
            entry["kappa_bound"] = bound
            entry["solver_status"] = entry["status"]
            entry["exceeds_kappa_max"] = bool(
                entry["worst_violation"] > KAPPA_TOLERANCE * s.kappa_max
                or entry["max_abs_kappa"] > bound + KAPPA_TOLERANCE * s.kappa_max
            )
            if entry["exceeds_kappa_max"]:
                entry["status"] = OVER_KAPPA_STATUS
        entry["exceeds_bank_limit"] = bool(entry["max_bank_deg"] > s.bank_limit_deg + 1e-9)
        entry["exceeds_climb_limit"] = bool(
            entry["max_climb_deg"] > s.max_climb_deg + CLIMB_TOLERANCE_DEG
        )
        entry["exceeds_descent_limit"] = bool(
            entry["max_descent_deg"] > s.max_descent_deg + CLIMB_TOLERANCE_DEG
        )
        legs.append(entry)
    duration = total_length / V
    return {
        "mission": plan.mission.name,
        "length_m": round(total_length, 3),
        "duration_s": round(duration, 3),
        "cruise_airspeed_m_s": V,
        "kappa_max": s.kappa_max,
        "kappa_bank": s.kappa_bank,
        "bank_limit_deg": s.bank_limit_deg,
        "plan_wind_m_s": s.plan_wind_m_s,
        "min_loiter_radius_m": s.min_loiter_radius_m,
        "degree": s.degree,
        "loops": bool(plan.cycle),
        "replan_iterations": replan_iterations,
        "max_abs_kappa": max((leg["max_abs_kappa"] for leg in legs), default=0.0),
        "max_bank_deg": max((leg["max_bank_deg"] for leg in legs), default=0.0),
        "max_climb_deg": max((leg["max_climb_deg"] for leg in legs), default=0.0),
        "max_descent_deg": max((leg["max_descent_deg"] for leg in legs), default=0.0),
        "climb_limit_deg": s.max_climb_deg,
        "descent_limit_deg": s.max_descent_deg,
        "solve_ms": sum(leg.get("plan_ms", leg["solve_ms"]) for leg in legs),
        "violations": [
            {"leg": leg["index"], "kind": kind}
            for leg in legs
            for kind, flag in _VIOLATIONS
            if leg.get(flag)
        ],
        "legs": legs,
    }


#: The sample arrays of :func:`samples_document` (numpy in :func:`samples_arrays`).
SAMPLE_ARRAYS = ("t", "p", "v", "a", "j", "kappa")


def samples_document(
    plan: MissionPlan, reference: MissionReference | None = None, dt_s: float = 0.05
) -> dict[str, Any]:
    """Samples of the first lap (from t = 0) for `gcs plan --samples`."""
    doc = samples_arrays(plan, reference, dt_s)
    for key in SAMPLE_ARRAYS:
        doc[key] = doc[key].tolist()
    return doc


def samples_arrays(
    plan: MissionPlan, reference: MissionReference | None = None, dt_s: float = 0.05
) -> dict[str, Any]:
    """:func:`samples_document` with its :data:`SAMPLE_ARRAYS` as numpy arrays."""
    ref = reference or plan.reference()
    windows = leg_windows(plan, ref)
    t_end = max(w.t1_s for w in windows)
    t, smp = sample_window(ref, 0.0, t_end, dt_s)
    legs = np.empty(t.size, dtype=int)
    kinds = np.empty(t.size, dtype=object)
    for entry, idx in ref.entries_at(t):
        legs[idx] = entry.info.leg
        kinds[idx] = entry.info.kind
    home = plan.mission.home
    items = plan.mission.items
    return {
        "dt_s": dt_s,
        "t": t,
        "p": smp.p_enu_m,
        "v": smp.v_enu_m_s,
        "a": smp.a_enu_m_s2,
        "j": smp.j_enu_m_s3,
        "kappa": horizontal_curvature(smp.v_enu_m_s, smp.a_enu_m_s2),
        "leg": legs.tolist(),
        "kind": kinds.tolist(),
        "home": {
            "latitude_deg": home.latitude_deg,
            "longitude_deg": home.longitude_deg,
            "altitude_amsl_m": home.altitude_amsl_m,
        },
        "waypoints": [
            {"index": i, "kind": item.kind, "p": plan.items_enu_m[i].tolist()}
            for i, item in enumerate(items)
        ],
    }
