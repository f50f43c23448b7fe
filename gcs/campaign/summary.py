"""What a campaign's rows say: counts by status, figures by condition, the worst flights.

A flight that did not complete (crashed, lost control, diverged, failed) is worse than
any that did, however far off its path the latter flew; among flights of the same kind,
the larger position RMSE is worse. A refused flight (the mission cannot be flown with
that aircraft at that field) was never in the air: it is no one's worst case and no loss,
and the summary lists the refusals apart, one line per reason.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from gcs.flight import Outcome

from .grid import FlightSpec

__all__ = ["LOSS_STATUSES", "refusals", "summarise", "worst_cases"]

#: The ends counted as "crash or loss" in the plots and the summary.
LOSS_STATUSES = frozenset(
    {Outcome.CRASHED, Outcome.LOST_CONTROL, Outcome.DIVERGED, Outcome.VEHICLE_LOST}
)


def _finite(values: Iterable[Any]) -> np.ndarray:
    out = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return np.array(out, dtype=float)


def _stats(values: np.ndarray) -> dict[str, float | None]:
    if values.size == 0:
        return {"min": None, "median": None, "p95": None, "max": None}
    return {
        "min": float(values.min()),
        "median": float(np.median(values)),
        "p95": float(np.percentile(values, 95)),
        "max": float(values.max()),
    }


def _badness(row: dict[str, Any]) -> tuple[int, float]:
    status = Outcome(row["status"])
    rank = 0 if status is Outcome.COMPLETED else (2 if status in LOSS_STATUSES else 1)
    rmse = row.get("rmse_pos_m")
    return rank, float(rmse) if rmse is not None and math.isfinite(float(rmse)) else math.inf


def worst_cases(
    specs: Sequence[FlightSpec],
    rows: dict[str, dict[str, Any]],
    n: int = 10,
) -> list[dict[str, Any]]:
    """The ``n`` worst flights, worst first, each with the `gcs fly` command that repeats it."""
    flown = [
        (s, rows[s.flight_id])
        for s in specs
        if s.flight_id in rows and rows[s.flight_id]["status"] != Outcome.REFUSED.value
    ]
    flown.sort(key=lambda sr: _badness(sr[1]), reverse=True)
    out = []
    for spec, row in flown[:n]:
        out.append(
            {
                "flight_id": spec.flight_id,
                **spec.axes(),
                "status": row["status"],
                "reason": row.get("reason", ""),
                "rmse_pos_m": row.get("rmse_pos_m"),
                "roll_min_rad": row.get("roll_min_rad"),
                "roll_max_rad": row.get("roll_max_rad"),
                "airspeed_min_m_s": row.get("airspeed_min_m_s"),
                "fly_command": spec.fly_command(),
            }
        )
    return out


def refusals(specs: Sequence[FlightSpec], rows: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The refused flights by reason, most first: how many, and the first one's command."""
    groups: dict[str, list[FlightSpec]] = defaultdict(list)
    for spec in specs:
        row = rows.get(spec.flight_id)
        if row is not None and row["status"] == Outcome.REFUSED.value:
            groups[str(row.get("reason", ""))].append(spec)
    return [
        {"reason": reason, "flights": len(members), "fly_command": members[0].fly_command()}
        for reason, members in sorted(groups.items(), key=lambda g: -len(g[1]))
    ]


def summarise(
    specs: Sequence[FlightSpec],
    rows: dict[str, dict[str, Any]],
    wall_s: float | None = None,
) -> dict[str, Any]:
    """The campaign's ``summary.json``: totals, and per (turbulence, wind speed) figures."""
    flown = [rows[s.flight_id] for s in specs if s.flight_id in rows]
    statuses = Counter(r["status"] for r in flown)
    completed = [r for r in flown if r["status"] == Outcome.COMPLETED.value]
    groups: dict[tuple[str, float], list[dict[str, Any]]] = defaultdict(list)
    for r in flown:
        groups[(r["turbulence"], float(r["wind_speed_m_s"]))].append(r)
    conditions = []
    for (turbulence, speed), members in sorted(groups.items()):
        ok = [m for m in members if m["status"] == Outcome.COMPLETED.value]
        losses = sum(Outcome(m["status"]) in LOSS_STATUSES for m in members)
        in_air = sum(m["status"] != Outcome.REFUSED.value for m in members)
        conditions.append(
            {
                "turbulence": turbulence,
                "wind_speed_m_s": speed,
                "flights": len(members),
                "refused": len(members) - in_air,
                "completed": len(ok),
                "losses": losses,
                # Of the flights that took off; None when every one was refused.
                "loss_rate": losses / in_air if in_air else None,
                "rmse_pos_m": _stats(_finite(m["rmse_pos_m"] for m in ok)),
                "roll_max_abs_rad": _stats(
                    _finite(
                        max(abs(m["roll_min_rad"]), abs(m["roll_max_rad"]))
                        for m in ok
                        if m["roll_min_rad"] is not None
                    )
                ),
                "over_bank_fraction": _stats(_finite(m.get("over_bank_fraction") for m in ok)),
                "airspeed_min_m_s": _stats(_finite(m["airspeed_min_m_s"] for m in ok)),
            }
        )
    flight_s = float(sum(float(r.get("flight_time_s") or 0.0) for r in flown))
    cpu_s = float(sum(float(r.get("wall_time_s") or 0.0) for r in flown))
    return {
        "flights": len(specs),
        "flown": len(flown),
        "by_status": dict(sorted(statuses.items())),
        "losses": sum(n for s, n in statuses.items() if Outcome(s) in LOSS_STATUSES),
        "rmse_pos_m": _stats(_finite(r["rmse_pos_m"] for r in completed)),
        "rmse_pos_timetable_m": _stats(_finite(r["rmse_pos_timetable_m"] for r in completed)),
        "simulated_s": flight_s,
        "flight_wall_s": cpu_s,
        "realtime_factor_per_flight": flight_s / cpu_s if cpu_s > 0 else None,
        "campaign_wall_s": wall_s,
        "conditions": conditions,
        "worst": worst_cases(specs, rows),
        "refused": refusals(specs, rows),
    }
