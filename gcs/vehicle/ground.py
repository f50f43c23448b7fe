"""The simulators' ground: the mission's home altitude, everywhere.

Neither simulator has terrain. JSBSim's ground is the field's elevation everywhere
(``ic/terrain-elevation-ft``, set from home) on its round Earth, the point mass's the
same surface (its ground curves away below the world frame's plane as the Earth does),
and both count a flight under it as a crash. So a mission with an item at or below home
(an AMSL altitude under the field's, a negative relative one: legitimate over a valley
for a real aircraft) would be flown in the ground: JSBSim could not even trim there, and
the point mass "crashed" at its first tick. Such a mission is refused for a simulator
before it flies, with the item.
"""

from __future__ import annotations

import numpy as np

from gcs.core.geodesy import geodetic_from_enu
from gcs.mission import Mission, Problem
from gcs.planner.plan import MissionPlan

#: Least height (m) above the simulators' ground an item may have: the flight's judge
#: calls a simulated aircraft under 1 m above it crashed (``crash_height_m``).
CLEARANCE_M = 1.0


def ground_problem(mission: Mission) -> Problem | None:
    """The first item a simulator would fly in the ground, or None.

    By the item's height above home, not its up in the world frame: 50 km out the
    Earth's curve puts an item 50 m above home 146 m below the frame's plane, and both
    simulators' ground curves away with it.
    """
    if not mission.items:
        return None
    home_m = float(mission.home.altitude_amsl_m)
    up_m = [mission.altitude_amsl_m(item) - home_m for item in mission.items]
    index = next((i for i, up in enumerate(up_m) if up < CLEARANCE_M), None)
    if index is None:
        return None
    height_m = up_m[index]
    where = f"{-height_m:.0f} m below home" if height_m < 0.0 else f"{height_m:.1f} m above home"
    return Problem(
        index,
        "altitude_m",
        f"{where}, in the simulators' ground (home's "
        f"{mission.home.altitude_amsl_m:g} m AMSL everywhere): check home's altitude against the "
        "field's, or the item's altitude and frame",
        mission.items[index].kind,
    )


#: Step (s) at which a plan's path is checked against the ground: 1.4 m at cruise, less
#: than the low point of a leg's dip is wide.
_PATH_STEP_S = 0.1


def path_ground_problem(plan: MissionPlan) -> Problem | None:
    """Where a simulator would fly a planned path in the ground, or None.

    Its items can all be above the ground and the path still dip into it: a smooth leg
    coming down to a waypoint 2 m above home and levelling off there passes 1.4 m
    under it (minimum jerk overshoots a descent's end), and the simulated aircraft
    "crashed" in a mission its items had let through. The path is checked over one lap
    (the part before a loop and one turn of it), by its height above home on the
    Earth's curve; the problem names the item nearest the lowest point.
    """
    mission = plan.mission
    ref = plan.reference()
    prefix_s = sum(pp.piece.duration_s for pp in plan.prefix if np.isfinite(pp.piece.duration_s))
    span_s = prefix_s + plan.lap_duration_s()
    t = np.arange(0.0, span_s + _PATH_STEP_S, _PATH_STEP_S)
    p = ref.sample(t).p_enu_m
    _, _, alt = geodetic_from_enu(mission.home, p[:, 0], p[:, 1], p[:, 2])
    heights_m = np.asarray(alt, dtype=float) - float(mission.home.altitude_amsl_m)
    k = int(np.argmin(heights_m))
    lowest_m = float(heights_m[k])
    if lowest_m >= CLEARANCE_M:
        return None
    enu = mission.enu_positions()
    index = int(np.argmin(np.linalg.norm(enu[:, :2] - p[k, :2], axis=1)))
    items_m = [
        mission.altitude_amsl_m(item) - mission.home.altitude_amsl_m for item in mission.items
    ]
    return Problem(
        index,
        "altitude_m",
        f"the path as planned goes down to {lowest_m:.1f} m above home near here (the "
        f"lowest item is {min(items_m):.1f} m above home: a leg dips below a descent's "
        f"end), in the simulators' ground (home's {mission.home.altitude_amsl_m:g} m AMSL "
        f"everywhere, and {CLEARANCE_M:g} m above it is a crash): raise the low items or "
        "make the descent to them gentler",
        mission.items[index].kind,
    )
