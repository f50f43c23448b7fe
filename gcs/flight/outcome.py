"""How a flight ended: one status and a one-line reason, the same everywhere.

The report (``status``, ``reason``), the flight log, the server's flight record and the
History page all carry these words. ``completed`` means the laps were flown inside the
envelope; only ``completed`` and ``aborted`` are a good end for `gcs fly` (exit 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Outcome(StrEnum):
    """The status a flight ends with."""

    COMPLETED = "completed"
    """The mission was flown to its end (or the requested duration) inside the envelope."""
    ABORTED = "aborted"
    """The operator aborted; the aircraft was left in a loiter or the autopilot's Hold."""
    CRASHED = "crashed"
    """A simulated aircraft reached the ground (under 1 m above it, or in ground contact)."""
    LOST_CONTROL = "lost_control"
    """Airspeed under stall for over 1 s, or attitude beyond the envelope, not recovered."""
    DIVERGED = "diverged"
    """Off the mission and not coming back: tracking error above the bound (default 50 m)
    for longer than the allowed time, or no leg back onto the mission planned after a
    recovery (the aircraft holding a loiter, for an operator to take over)."""
    VEHICLE_LOST = "vehicle_lost"
    """The vehicle stopped answering (link lost, telemetry stale)."""
    ERROR = "error"
    """The ground station failed (planner, runner, disk); the reason names what."""
    REFUSED = "refused"
    """Not flown: the mission cannot be flown as asked (an airframe's limits, the field's
    altitude, a leg the planner cannot make); the reason says why. A campaign's grid can
    hold such combinations; `gcs fly` and the server refuse them before any flight."""

    @property
    def ok(self) -> bool:
        """A good end: `gcs fly` exits 0 for these and non-zero for every other."""
        return self in (Outcome.COMPLETED, Outcome.ABORTED)


@dataclass(frozen=True)
class FlightOutcome:
    """A flight's status and the one-line reason behind it (empty for ``completed``)."""

    status: Outcome
    reason: str = ""
    t_s: float | None = None
    """Flight clock when the status was decided, if the flight decided it itself."""
