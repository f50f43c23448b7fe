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

from gcs.mission import Mission, Problem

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
