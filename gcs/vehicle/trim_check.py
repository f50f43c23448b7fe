"""Before a simulated flight: can the simulator's aircraft fly the mission at all?

The mission's airframe check (:func:`gcs.planner.airframe.check_mission`) holds the
mission to the profile: its envelope, and its own model's lift and thrust in the
mission's tightest turn. The JSBSim aircraft is another model, the one that flies: a
profile written by hand can promise more than its JSBSim model gives, and a model's
engine may not run at all over a high field. So JSBSim trims the aircraft as its flight
would start, in still air at the mission's cruise airspeed over its field, straight and
level; what the tightest turn adds to that thrust, and the reserve to climb back lost
height, is the profile's (:func:`gcs.planner.airframe.turn_thrust`: JSBSim's own
coordinated-turn trim gave up on a PA-28 at any bank, with its rudder at the stop, while
the aircraft flew its turns). A mission it cannot trim, or whose turn with that reserve
needs more thrust than the model gives at full throttle or than the profile lets the
controller ask for, is refused before it flies, with the reason, as any other mission
the aircraft cannot fly. The point mass flies the profile's own model, which the airframe
check covers.

Whatever flies it, the controller keeps a lift margin: a mission flown so close to the
stall that its turns need more bank than that margin allows is refused too
(:func:`envelope_problem`).
"""

from __future__ import annotations

import math

from gcs.aircraft.airframe import Airframe
from gcs.control import EnvelopeLimits, aircraft_over_field
from gcs.mission import Mission, Problem
from gcs.planner.airframe import CLIMB_RESERVE_DEG, newtons, steepest_turn, turn_thrust

from .registry import kind_of

__all__ = ["TRIM_HEIGHT_MIN_M", "envelope_problem", "flight_problem", "simulator_problem"]

#: Least height above home the trim is asked at: clear of a light aircraft's gear.
TRIM_HEIGHT_MIN_M = 30.0


def flight_problem(spec: str, mission: Mission, airframe: Airframe) -> Problem | None:
    """Why ``mission`` cannot be flown with ``airframe`` on the vehicle ``spec`` names:
    the controller's envelope (:func:`envelope_problem`, every vehicle), then JSBSim's
    trim (:func:`simulator_problem`); None when neither stands in the way."""
    return envelope_problem(mission, airframe) or simulator_problem(spec, mission, airframe)


def envelope_problem(mission: Mission, airframe: Airframe) -> Problem | None:
    """The mission's tightest turn needs more bank than the controller's envelope gives
    at its cruise airspeed over its field, or None.

    The controller holds the load factor under ``(V / V_stall)^2 / 1.2`` (the lift margin
    of :class:`gcs.control.EnvelopeLimits`, the stall a true airspeed at the field's air),
    so a mission flown close to the stall cannot bank as its turns need: the path gives
    way, airspeed first, and a Cessna 182 at 30 m/s (its stall 26.6 m/s: 19.5 deg of bank
    for loiters of 23.9 deg) sank into the ground within 15 s.
    """
    field_m = mission.home.altitude_amsl_m
    v = mission.settings.cruise_airspeed_m_s
    env = airframe.envelope
    aircraft = aircraft_over_field(airframe.aero, field_m)
    limits = EnvelopeLimits.from_aircraft(
        aircraft,
        bank_limit_rad=math.radians(env.bank_limit_deg),
        load_factor_max=env.load_factor_max,
    )
    bank_deg = math.degrees(limits.bank_available_rad(v))
    turn = steepest_turn(mission)
    if turn.bank_deg <= bank_deg + 1e-6:
        return None
    return Problem(
        turn.item,
        turn.field,
        f"the {airframe.name} banks at most {bank_deg:.1f} deg at {v:g} m/s over a field "
        f"{field_m:.0f} m above sea level (a load factor within (V / V_stall)^2 / "
        f"{limits.lift_margin_ratio:g}, its stall {limits.stall_speed_m_s:.1f} m/s there): "
        f"the mission's tightest turn, {turn.where}, needs {turn.bank_deg:.1f} deg",
        "loiter" if turn.item is not None else None,
    )


def simulator_problem(spec: str, mission: Mission, airframe: Airframe) -> Problem | None:
    """Why the simulator ``spec`` names cannot fly ``mission`` with ``airframe``, or None;
    None for a vehicle that is not simulated by JSBSim."""
    if kind_of(spec).name != "jsbsim":
        return None
    from .jsbsim_vehicle import JsbsimVehicle

    home = mission.home
    field_m = home.altitude_amsl_m
    v = mission.settings.cruise_airspeed_m_s
    first_up_m = float(mission.enu_positions()[0, 2]) if mission.items else 0.0
    height_m = max(TRIM_HEIGHT_MIN_M, first_up_m)
    vehicle = JsbsimVehicle((home.latitude_deg, home.longitude_deg, field_m), airframe=airframe)
    try:
        where = f"at {v:g} m/s over a field {field_m:.0f} m above sea level"
        level = vehicle.trim_check(v, height_m)
        full_n = vehicle.throttle_map.thrust_for(1.0, v)
        if level is None:
            why = (
                "its engine does not run there"
                if not vehicle.engines_running
                else f"its full throttle gives {newtons(full_n)} there"
            )
            return Problem(
                None,
                "settings.cruise_airspeed_m_s",
                f"JSBSim cannot trim the {airframe.name} in level flight {where}: {why}",
            )
    finally:
        vehicle.close()
    t = turn_thrust(mission, airframe)
    # JSBSim's level thrust, grown by what the turn adds in the profile's model.
    turn_n = level.thrust_n * (t.turn_n / t.level_n if t.level_n > 0.0 else 1.0)
    need_n = turn_n + t.reserve_n
    if need_n <= min(full_n, t.available_n):
        return None
    if full_n < t.available_n:
        limit = f"its JSBSim model's full throttle gives {newtons(full_n)}"
    else:
        limit = f"its profile lets the controller ask for {newtons(t.available_n)}"
    return Problem(
        t.turn.item,
        t.turn.field,
        f"the {airframe.name} cannot hold the mission's tightest turn, {t.turn.where}: "
        f"{t.turn.bank_deg:.1f} deg of bank {where}. JSBSim trims its model level there at "
        f"{newtons(level.thrust_n)} ({level.throttle:.0%} throttle); the turn takes about "
        f"{newtons(turn_n)}, and climbing back lost height at {CLIMB_RESERVE_DEG:g} deg "
        f"{newtons(t.reserve_n)} more, but {limit}",
        "loiter" if t.turn.item is not None else None,
    )
