"""Missions against the aircraft that flies them (issue 13).

A mission carries its own cruise airspeed and bank limit, from which its minimum turn
radius and ``kappa_max`` follow (``kappa = g tan(phi) / V^2``, DESIGN 3); the airframe
says what the aircraft can do. A mission asking for more than its airframe allows is
refused with the reason, never flown "as far as possible"; its climb and descent limits
are held to the airframe's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from gcs.aircraft.aero import trim
from gcs.aircraft.airframe import Airframe
from gcs.core.atmosphere import isa_density_kg_m3, true_airspeed_factor
from gcs.core.units import G_M_S2
from gcs.mission import Item, Loiter, Mission, MissionError, Problem, Waypoint
from gcs.mission.validate import LIMITS

__all__ = [
    "CLIMB_RESERVE_DEG",
    "SteepestTurn",
    "TurnThrust",
    "airframe_problems",
    "check_mission",
    "newtons",
    "scaled_for",
    "steepest_turn",
    "thrust_climb_deg",
    "turn_thrust",
]


@dataclass(frozen=True)
class SteepestTurn:
    """The tightest turn a mission flies: the loiter of the smallest radius, or its legs'
    ``kappa_max`` if tighter, at its planned turn speed (cruise, plus the wind it is
    planned for, downwind), and the bank that takes."""

    kappa_1_m: float
    bank_deg: float
    item: int | None
    """The loiter it is flown on; None: the legs' ``kappa_max``."""

    @property
    def field(self) -> str:
        return "settings.kappa_max" if self.item is None else "radius_m"

    @property
    def where(self) -> str:
        """What the mission asks for, in its own words."""
        if self.item is None:
            return f"its kappa_max {self.kappa_1_m:g} 1/m"
        return f"its loiter of radius {1.0 / self.kappa_1_m:.0f} m"


def steepest_turn(mission: Mission) -> SteepestTurn:
    """The tightest turn of ``mission`` (:class:`SteepestTurn`)."""
    s = mission.settings
    kappa, item = s.kappa_max, None
    for i, it in enumerate(mission.items):
        if isinstance(it, Loiter) and it.radius_m > 0.0 and 1.0 / it.radius_m > kappa:
            kappa, item = 1.0 / it.radius_m, i
    bank = math.degrees(math.atan(s.turn_speed_m_s**2 * kappa / G_M_S2))
    return SteepestTurn(kappa, bank, item)


#: Climb (deg) the aircraft must still have the thrust for in the mission's tightest turn,
#: at cruise: the reserve the controller wins back lost height with. A PA-28 whose profile
#: held its 24 deg loiter with 3 % of its thrust to spare (a 0.3 deg climb) sank at
#: 0.8 m/s, thrust at its limit, into the ground; a J-3 Cub and a Cessna 182 with
#: reserves of 3.6-3.8 deg held their height.
CLIMB_RESERVE_DEG = 2.0


@dataclass(frozen=True)
class TurnThrust:
    """What the mission's tightest turn asks of the airframe's own model (its profile's
    lift, drag and thrust) at cruise, in the air of the mission's field."""

    turn: SteepestTurn
    airspeed_m_s: float
    level_n: float
    """Thrust of straight and level flight at cruise."""
    turn_n: float
    """Thrust of the tightest turn, level, at cruise."""
    reserve_n: float
    """Thrust to climb at CLIMB_RESERVE_DEG besides: ``m g sin(gamma)``."""
    available_n: float
    """The profile's most thrust at cruise (what the controller may ask for)."""
    lift_short: bool
    """The turn needs more lift than ``CL_max`` gives (at this airspeed and air)."""
    weight_n: float

    @property
    def climb_deg(self) -> float:
        """The steepest climb (deg) the thrust holds at cruise, CLIMB_RESERVE_DEG kept
        back for the controller: ``sin(gamma) = (T_max - T_level) / (m g)`` less the
        reserve (the drag of a gentle climb is the level one's)."""
        share = (self.available_n - self.level_n) / self.weight_n
        return math.degrees(math.asin(min(max(share, -1.0), 1.0))) - CLIMB_RESERVE_DEG


def newtons(force_n: float) -> str:
    """A force as a pilot reads it: ``1400 N``, ``2.15 N``."""
    return f"{force_n:.0f} N" if abs(force_n) >= 100.0 else f"{force_n:.3g} N"


def turn_thrust(mission: Mission, airframe: Airframe) -> TurnThrust:
    """:class:`TurnThrust` of ``mission`` flown with ``airframe``."""
    v = mission.settings.cruise_airspeed_m_s
    turn = steepest_turn(mission)
    available = airframe.max_thrust_n(v)
    # Unbounded thrust, so that the trim says what the turn needs, not what is there.
    params = dataclasses.replace(
        airframe.aero,
        air_density_kg_m3=isa_density_kg_m3(mission.home.altitude_amsl_m),
        thrust_max_n=1e3 * available + 1e3 * airframe.aero.mass_kg * G_M_S2,
    )
    level = trim(params, v)
    banked = trim(params, v, 0.0, math.radians(turn.bank_deg))
    reserve = params.mass_kg * G_M_S2 * math.sin(math.radians(CLIMB_RESERVE_DEG))
    return TurnThrust(
        turn=turn,
        airspeed_m_s=v,
        level_n=level.thrust_n,
        turn_n=banked.thrust_n,
        reserve_n=reserve,
        available_n=available,
        lift_short=banked.alpha_saturated,
        weight_n=params.mass_kg * G_M_S2,
    )


def _turn_problem(mission: Mission, airframe: Airframe, t: TurnThrust) -> Problem | None:
    """The airframe's own model cannot hold the mission's tightest turn level at cruise
    over its field, or not with the thrust to climb at CLIMB_RESERVE_DEG besides. The
    profile is checked for level flight at cruise at sea level when it is read; a turn
    needs ``1 / cos(bank)`` times the lift, and so more induced drag, a high field's
    thinner air more angle of attack, and the controller thrust to correct with."""
    s = mission.settings
    field_m = mission.home.altitude_amsl_m
    what = (
        f"the {airframe.name}'s profile cannot hold {t.turn.where}: "
        f"{t.turn.bank_deg:.1f} deg of bank at {t.airspeed_m_s:g} m/s{s.wind_note} over a "
        f"field {field_m:.0f} m above sea level "
    )
    if t.lift_short:
        why = f"needs more lift than its CL_max {airframe.aero.CL_max:g} gives"
    elif t.turn_n + t.reserve_n > t.available_n:
        why = (
            f"needs {newtons(t.turn_n)} of thrust level, and {newtons(t.reserve_n)} more to "
            f"climb back lost height at {CLIMB_RESERVE_DEG:g} deg: over its "
            f"{newtons(t.available_n)}"
        )
    else:
        return None
    kind = "loiter" if t.turn.item is not None else None
    return Problem(t.turn.item, t.turn.field, what + why, kind)


def thrust_climb_deg(mission: Mission, airframe: Airframe) -> float:
    """The steepest climb (deg) the profile's thrust holds at the mission's cruise over its
    field (:attr:`TurnThrust.climb_deg`). The built-ins climb 10.9-13 deg (the Bixler at
    sea level, the Aerosonde at 3000 m); a J-3 Cub's 700 N, about 5 deg, not the 7 deg of
    a profile's default."""
    return turn_thrust(mission, airframe).climb_deg


def _climb_problem(mission: Mission, airframe: Airframe, t: TurnThrust) -> Problem | None:
    """The first climb between consecutive items steeper than :func:`thrust_climb_deg`
    (where that is under the mission's and the airframe's climb limits), or None.

    The leg between two items cannot be flatter than its straight line, so such a climb
    is flown at full thrust below its path, the aircraft falling behind the reference.
    """
    s, env = mission.settings, airframe.envelope
    cap_deg = t.climb_deg
    if cap_deg >= min(s.max_climb_deg, env.max_climb_deg):
        return None
    enu = mission.enu_positions()
    for i, j in mission.flight_order():
        rise_m = mission.altitude_amsl_m(mission.items[j]) - mission.altitude_amsl_m(
            mission.items[i]
        )
        run_m = float(math.hypot(*(enu[j, :2] - enu[i, :2])))
        angle_deg = math.degrees(math.atan2(rise_m, run_m))
        if rise_m > 0.0 and angle_deg > cap_deg:
            return Problem(
                j,
                "altitude_m",
                f"climbs {rise_m:.0f} m over {run_m:.0f} m from item {i}: {angle_deg:.1f} deg, "
                f"more than the {airframe.name}'s thrust holds at {s.cruise_airspeed_m_s:g} "
                f"m/s over a field {mission.home.altitude_amsl_m:.0f} m above sea level: "
                f"{max(cap_deg, 0.0):.1f} deg ({newtons(t.available_n)} at most, "
                f"{newtons(t.level_n)} to fly level, {CLIMB_RESERVE_DEG:g} deg kept in "
                "reserve); spread the climb over more distance",
                mission.items[j].kind,
            )
    return None


def airframe_problems(mission: Mission, airframe: Airframe) -> list[Problem]:
    """What in ``mission`` the airframe cannot fly (empty when it can fly all of it).

    The cruise airspeed must lie within the airframe's minimum and maximum airspeed, the
    mission's bank limit within the airframe's, and so its ``kappa_max`` and loiter radii
    within the turns the airframe can fly at that airspeed; and its profile's model must
    hold the mission's tightest turn level at cruise over the mission's field, with the
    thrust to climb at CLIMB_RESERVE_DEG besides (:func:`turn_thrust`).
    """
    s = mission.settings
    env = airframe.envelope
    name = airframe.name
    problems: list[Problem] = []
    v = s.cruise_airspeed_m_s
    if not env.min_airspeed_m_s <= v <= env.max_airspeed_m_s:
        problems.append(
            Problem(
                None,
                "settings.cruise_airspeed_m_s",
                f"cruise airspeed {v:g} m/s is outside the {name}'s "
                f"{env.min_airspeed_m_s:g}..{env.max_airspeed_m_s:g} m/s",
            )
        )
        return problems
    # The envelope's airspeeds are at sea level; a field's thinner air needs more true
    # airspeed for the same lift (the Aerosonde's 21 m/s is 27 m/s at a 5000 m field, where
    # JSBSim cannot trim it at its 25 m/s cruise).
    field_m = mission.home.altitude_amsl_m
    v_min_field = env.min_airspeed_m_s * true_airspeed_factor(field_m)
    if v < v_min_field * (1.0 - 1e-9):
        problems.append(
            Problem(
                None,
                "settings.cruise_airspeed_m_s",
                f"cruise airspeed {v:g} m/s is under the {name}'s minimum at a field "
                f"{field_m:.0f} m above sea level: {v_min_field:.1f} m/s true airspeed "
                f"({env.min_airspeed_m_s:g} m/s at sea level, where the air is denser)",
            )
        )
        return problems
    if s.bank_limit_deg > env.bank_limit_deg:
        problems.append(
            Problem(
                None,
                "settings.bank_limit_deg",
                f"bank limit {s.bank_limit_deg:g} deg is above the {name}'s "
                f"{env.bank_limit_deg:g} deg",
            )
        )
    # Over the ground downwind, in the wind the mission is planned for.
    v_turn = s.turn_speed_m_s
    kappa_air = env.kappa_max(v_turn)
    if s.kappa_max > kappa_air * (1.0 + 1e-9):
        problems.append(
            Problem(
                None,
                "settings.kappa_max",
                f"kappa_max {s.kappa_max:g} 1/m is above {kappa_air:.4f}, the tightest turn "
                f"the {name} flies at {v:g} m/s{s.wind_note} within "
                f"{env.bank_limit_deg:g} deg of bank",
            )
        )
    r_min = env.min_turn_radius_m(v_turn)
    for i, item in enumerate(mission.items):
        if isinstance(item, Loiter) and item.radius_m < r_min * (1.0 - 1e-9):
            problems.append(
                Problem(
                    i,
                    "radius_m",
                    f"loiter radius {item.radius_m:g} m is below the {name}'s minimum turn "
                    f"radius {r_min:.1f} m at {v:g} m/s{s.wind_note} "
                    f"({env.bank_limit_deg:g} deg of bank)",
                    "loiter",
                )
            )
    if problems:
        return problems
    # The profile's model at cruise over the field, for the turn and the climbs alike.
    t = turn_thrust(mission, airframe)
    problem = _turn_problem(mission, airframe, t) or _climb_problem(mission, airframe, t)
    return [problem] if problem is not None else []


def check_mission(mission: Mission, airframe: Airframe) -> Mission:
    """The mission the airframe flies, else :class:`MissionError` with the reasons.

    Its climb and descent limits become the tighter of the mission's and the airframe's
    (``max_climb_deg``, ``max_descent_deg``), and the climb limit no steeper than the
    profile's thrust holds (:func:`thrust_climb_deg`): the planner never asks for a
    steeper flight-path angle than the aircraft can hold. Everything else is the
    mission's own.
    """
    problems = airframe_problems(mission, airframe)
    if problems:
        raise MissionError(problems)
    s, env = mission.settings, airframe.envelope
    # Nor a steeper climb than its thrust holds (with its reserve): the legs' shaping too.
    thrust_deg = max(thrust_climb_deg(mission, airframe), LIMITS.min_path_angle_deg)
    climb = min(s.max_climb_deg, env.max_climb_deg, thrust_deg)
    descent = min(s.max_descent_deg, env.max_descent_deg)
    if climb == s.max_climb_deg and descent == s.max_descent_deg:
        return mission
    return mission.with_settings(max_climb_deg=climb, max_descent_deg=descent)


def scaled_for(mission: Mission, airframe: Airframe) -> Mission:
    """The same mission flown at the airframe's cruise airspeed with the same bank angles.

    A turn of radius ``r`` at ``V`` needs ``tan(phi) = V^2 / (g r)``: scaling every
    horizontal distance from home (and every loiter radius) by ``(V_air / V_mission)^2``
    and ``kappa_max`` by its inverse keeps every bank angle of the plan, so a mission
    drawn for one aircraft can be compared on another of a different speed class.
    Altitudes are kept; the flight takes ``V_air / V_mission`` times longer.
    """
    v0 = mission.settings.cruise_airspeed_m_s
    v1 = airframe.envelope.cruise_airspeed_m_s
    k = (v1 / v0) ** 2
    enu = mission.enu_positions()
    items: list[Item] = []
    for item, p in zip(mission.items, enu, strict=True):
        if isinstance(item, Loiter):
            moved: Item = Loiter.at_enu(
                mission.home,
                k * float(p[0]),
                k * float(p[1]),
                item.altitude_m,
                k * item.radius_m,
                item.altitude_frame,
                clockwise=item.clockwise,
                exit=item.exit,
                turns=item.turns,
                time_s=item.time_s,
                heading_required=item.heading_required,
            )
        else:
            assert isinstance(item, Waypoint)
            fresh = Waypoint.at_enu(
                mission.home, k * float(p[0]), k * float(p[1]), item.altitude_m,
                item.altitude_frame,
            )  # fmt: skip
            moved = dataclasses.replace(
                item, latitude_deg=fresh.latitude_deg, longitude_deg=fresh.longitude_deg
            )
        items.append(moved)
    scaled = mission.with_items(items).with_settings(
        cruise_airspeed_m_s=v1, kappa_max=mission.settings.kappa_max / k
    )
    return dataclasses.replace(scaled, name=f"{mission.name} ({airframe.name})")
