"""Missions against the aircraft that flies them (issue 13).

A mission carries its own cruise airspeed and bank limit, from which its minimum turn
radius and ``kappa_max`` follow (``kappa = g tan(phi) / V^2``, DESIGN 3); the airframe
says what the aircraft can do. A mission asking for more than its airframe allows is
refused with the reason, never flown "as far as possible"; its climb and descent limits
are held to the airframe's.
"""

from __future__ import annotations

import dataclasses

from gcs.aircraft.airframe import Airframe
from gcs.core.atmosphere import true_airspeed_factor
from gcs.mission import Item, Loiter, Mission, MissionError, Problem, Waypoint

__all__ = ["airframe_problems", "check_mission", "scaled_for"]


def airframe_problems(mission: Mission, airframe: Airframe) -> list[Problem]:
    """What in ``mission`` the airframe cannot fly (empty when it can fly all of it).

    The cruise airspeed must lie within the airframe's minimum and maximum airspeed, the
    mission's bank limit within the airframe's, and so its ``kappa_max`` and loiter radii
    within the turns the airframe can fly at that airspeed.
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
    return problems


def check_mission(mission: Mission, airframe: Airframe) -> Mission:
    """The mission the airframe flies, else :class:`MissionError` with the reasons.

    Its climb and descent limits become the tighter of the mission's and the airframe's
    (``max_climb_deg``, ``max_descent_deg``): the planner never asks for a steeper
    flight-path angle than the aircraft can hold. Everything else is the mission's own.
    """
    problems = airframe_problems(mission, airframe)
    if problems:
        raise MissionError(problems)
    s, env = mission.settings, airframe.envelope
    climb = min(s.max_climb_deg, env.max_climb_deg)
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
