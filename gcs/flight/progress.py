"""Where a flight is in its mission, and when it is over.

Two clocks: the flight clock ``t_s`` measures durations (``--duration``, the safety
limit); the reference time ``t_ref_s`` measures mission progress (equal to the clock in
time mode, ``s / V`` in path mode, where the reference point follows the aircraft).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gcs.planner.join import JOIN_LEG
from gcs.planner.pieces import LoiterPiece
from gcs.planner.reference import MissionReference, Scheduled

from .config import FlightConfig

#: After an abort, a real aircraft keeps the abort loiter this long (reference seconds)
#: before the loop hands it to the autopilot's own hold; a simulated one stops at once.
ABORT_LINGER_S = 1.0


@dataclass(frozen=True)
class FlightStatus:
    """Mission progress at a tick."""

    t_s: float
    lap: int
    laps_completed: int
    leg: int
    kind: str
    items: tuple[int, ...]
    paused: bool = False
    aborted: bool = False
    done: bool = False
    completed: bool = False
    error: str = ""
    envelope: str = "normal"
    """The controller's envelope mode (normal, airspeed, recovery)."""
    outcome: str = ""
    """The flight's status once done (gcs.flight.outcome.Outcome), else empty."""
    reason: str = ""
    """The one-line reason of ``outcome`` (empty for completed)."""


#: ``kind`` of the pieces off the mission, by ``PieceInfo.leg``.
_OFF_MISSION_KINDS = {-1: "hold", JOIN_LEG: "join"}


def flight_status(
    entry: Scheduled,
    t_ref_s: float,
    loops: bool,
    paused: bool,
    aborted: bool,
    envelope: str = "normal",
) -> FlightStatus:
    """The status of flying ``entry`` at ``t_ref_s``; ``loops``: the mission has a cycle.

    ``kind`` names the pause/abort loiter "hold" and the leg onto the mission "join".
    """
    lap = entry.info.lap
    return FlightStatus(
        t_s=t_ref_s,
        lap=lap,
        laps_completed=max(lap - 1, 0) if loops else 0,
        leg=entry.info.leg,
        kind=_OFF_MISSION_KINDS.get(entry.info.leg, entry.info.kind),
        items=entry.info.items,
        paused=paused,
        aborted=aborted,
        envelope=envelope,
    )


def status_changed(before: FlightStatus, after: FlightStatus) -> bool:
    """A change listeners hear of: another leg, another lap, paused or not, another
    envelope mode."""
    return (after.leg, after.lap, after.paused, after.envelope) != (
        before.leg,
        before.lap,
        before.paused,
        before.envelope,
    )


def should_stop(
    config: FlightConfig,
    t_s: float,
    t_ref_s: float,
    entry: Scheduled,
    status: FlightStatus,
    loops: bool,
    aborted_at_s: float | None,
    simulated: bool,
) -> bool:
    """Whether the loop ends after this tick.

    ``aborted_at_s`` is the reference time of an abort (None: not aborted). A mission
    that does not loop is done one turn into its final loiter (of infinite duration).
    """
    if aborted_at_s is not None and (simulated or t_ref_s > aborted_at_s + ABORT_LINGER_S):
        return True
    if config.duration_s is not None:
        return t_s >= config.duration_s
    if t_s >= config.max_duration_s:
        return True
    if loops:
        return config.laps is not None and status.laps_completed >= config.laps
    if math.isinf(entry.duration_s) and isinstance(entry.piece, LoiterPiece):
        turn = 2 * math.pi / entry.piece.circle.rate_rad_s
        return t_ref_s >= entry.t0_s + turn and entry.info.leg >= 0
    return False


def is_completed(
    config: FlightConfig,
    t_s: float,
    t_ref_s: float,
    reference: MissionReference,
    status: FlightStatus,
    loops: bool,
) -> bool:
    """Whether a flight that ended at ``t_s`` (without error or abort) did what was asked:
    its duration, its laps, or (no loop) reached the final loiter."""
    if config.duration_s is not None:
        return t_s >= config.duration_s - 1e-9
    if loops:
        return config.laps is None or status.laps_completed >= config.laps
    return reached_end(reference, t_ref_s)


def reached_end(reference: MissionReference, t_ref_s: float) -> bool:
    """Whether a mission that does not loop is at its end at ``t_ref_s``: in its final
    loiter, the one of infinite duration."""
    return math.isinf(reference.entry_at(t_ref_s).duration_s)
