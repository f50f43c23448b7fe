"""How a flight is flown: clock, stop condition, rates and the controller's form."""

from __future__ import annotations

from dataclasses import dataclass

from gcs.core.vehicle import InitialCondition
from gcs.mission import Mission


@dataclass(frozen=True)
class FlightConfig:
    """How to fly: clock, stop condition, rates and the controller's form.

    ``speed=None`` runs a simulated aircraft as fast as possible; ``speed=k`` paces the
    loop at k times real time (a real vehicle always flies at 1). The flight ends after
    ``laps`` laps of a looping mission, after ``duration_s`` seconds, or, for a mission
    that does not loop, once it reaches its final loiter (and one turn of it).
    """

    speed: float | None = None
    laps: int | None = 1
    duration_s: float | None = None
    control_rate_hz: float = 100.0
    replan: bool = True
    controller_mode: str = "path"
    t_opt_margin_s: float = 0.002
    # As fast as possible, the switch time assumes this solve time instead of the one
    # measured, so that a seeded flight is the same on every run and every machine.
    t_opt_unpaced_s: float = 0.01
    # A simulated aircraft starts on the mission; given this, it starts here instead and
    # joins the mission as a real one does (to compare with a flight over MAVLink).
    start_from: InitialCondition | None = None
    # An unlimited loiter (NAV_LOITER_UNLIM) holds until `continue_mission()`, as PX4
    # does; with nobody to ask (the command line), it is flown as one turn instead.
    hold_unlimited: bool = True
    max_duration_s: float = 4 * 3600.0
    # How a flight ends badly (gcs.flight.safety): a tracking error above the bound for
    # longer than the time is `diverged`; a vehicle whose state stops changing (or whose
    # link is down) for longer than the timeout is `vehicle_lost`; a simulated aircraft
    # under the crash height above ground is `crashed`.
    divergence_bound_m: float = 50.0
    divergence_time_s: float = 10.0
    vehicle_timeout_s: float = 3.0
    crash_height_m: float = 1.0
    # Envelope protection in the controller, and the leg back onto the mission after a
    # recovery (off: the paper's controller and saturations only).
    protect_envelope: bool = True


def laps_refusal(mission: Mission, laps: int | None) -> str | None:
    """Why ``laps`` laps cannot be flown on ``mission`` (None: they can). A mission that
    does not loop is flown once, to its final loiter: more laps would quietly be one."""
    if laps is not None and laps > 1 and mission.settings.loop_to is None:
        return (
            f"the mission does not loop (no DO_JUMP back to an item): it is flown once, "
            f"not {laps} laps; add a loop or fly it for a duration"
        )
    return None


def laps_of_file(mission: Mission) -> int | None:
    """The laps a mission file's DO_JUMP asks for: its repeat count plus the first pass,
    as PX4 counts it (the jump is taken ``repeat`` times; 0: never). None where the
    file asks for none (no loop) or for ever (-1)."""
    s = mission.settings
    if s.loop_to is None or s.loop_repeat < 0:
        return None
    return s.loop_repeat + 1
