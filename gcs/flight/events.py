"""What a flight tells the world: events to its listeners, a snapshot to whoever polls.

Listeners get a :data:`FlightEvent`, one of four frozen dataclasses; match on the type:

    match event:
        case ReplanEvent(diagnostics=d): ...
        case StatusEvent(status=s) | DoneEvent(status=s): ...
        case NoticeEvent(kind=k, detail=d): ...
"""

from __future__ import annotations

from dataclasses import dataclass

from gcs.core.reference import ReferenceSample
from gcs.core.vehicle import AttitudeCommand, VehicleState
from gcs.planner.replanner import ReplanDiagnostics

from .progress import FlightStatus


@dataclass(frozen=True)
class ReplanEvent:
    """A replan that produced a new plan (skipped ones are not told)."""

    diagnostics: ReplanDiagnostics


@dataclass(frozen=True)
class StatusEvent:
    """Mission progress changed: another leg or lap, paused or resumed, a request handled."""

    status: FlightStatus


@dataclass(frozen=True)
class DoneEvent:
    """The flight ended; ``status.completed`` and ``status.error`` say how."""

    status: FlightStatus


@dataclass(frozen=True)
class NoticeEvent:
    """The vehicle said something (a PX4 STATUSTEXT, a link loss, a failsafe warning) at
    flight time ``t_s``; ``kind`` and ``detail`` as :class:`gcs.core.vehicle.VehicleEvent`."""

    t_s: float
    kind: str
    detail: str


#: The kind of the notice a resume that found no leg back onto the mission leaves: the
#: flight is still paused, in its pause loiter (not a vehicle's; the server's record
#: goes back to paused on it).
RESUME_REFUSED = "resume_refused"

#: The kind of the notice a flight leaves, once, when the vehicle's wind is more than the
#: mission's tightest turn flies in within the bank limit (:mod:`gcs.flight.windwatch`).
WIND_OVER_PLAN = "wind_over_plan"

#: Everything a listener of :class:`gcs.flight.FlightRunner` receives.
FlightEvent = ReplanEvent | StatusEvent | DoneEvent | NoticeEvent


@dataclass(frozen=True)
class FlightSnapshot:
    """The latest tick, for telemetry: state, reference, command, progress.

    ``t_s`` is the flight clock; ``t_ref_s`` the reference time flown (equal to it in
    time mode; ``s / V`` in path mode, where the aircraft keeps its airspeed and the
    reference point follows it along the path).
    """

    t_s: float
    t_ref_s: float
    wall_s: float
    state: VehicleState
    reference: ReferenceSample
    command: AttitudeCommand | None
    status: FlightStatus
    last_replan: ReplanDiagnostics | None
    replan_count: int
    ticks: int
    late_ticks: int
