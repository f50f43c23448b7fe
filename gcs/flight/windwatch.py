"""Is the wind stronger than the mission's turns were planned for?

The planner holds a turn to the bank limit at cruise + ``plan_wind_m_s`` over the ground
(docs/design.md section 3). In more wind than that, the tightest turn needs more bank
downwind than the limit: the controller caps it and the aircraft is carried wide (the
paper mission's 45 m loiters, planned for still air, are flown an eighth of each lap
past the limit in 8 m/s; docs/campaigns.md). The vehicle's wind (the simulator's, or
PX4's estimate in WIND_COV) is averaged over tens of seconds, so that a gust does not
count, and the operator is told once per flight, with what would fly.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gcs.core.units import G_M_S2
from gcs.mission import Loiter, Mission
from gcs.planner.plan import bank_angle_deg

#: Time constant (s) of the wind's running average: a steady wind, not a gust.
AVERAGE_S = 20.0
#: Told once the average is this much (m/s) above the strongest wind the turns fly in.
MARGIN_M_S = 0.5


def tightest_turn(mission: Mission) -> tuple[float, str]:
    """The mission's tightest planned turn: its curvature (1/m) and what it is."""
    s = mission.settings
    radii = [item.radius_m for item in mission.items if isinstance(item, Loiter)]
    if radii and 1.0 / min(radii) >= s.kappa_max:
        return 1.0 / min(radii), f"the {min(radii):g} m loiter"
    return s.kappa_max, f"the legs' kappa_max {s.kappa_max:g} 1/m"


def turns_fly_up_to_m_s(mission: Mission) -> float:
    """The strongest steady wind (m/s) in which the tightest turn needs no more than the
    bank limit downwind: ``sqrt(g tan(phi) / kappa) - V``."""
    s = mission.settings
    kappa, _ = tightest_turn(mission)
    v_max = math.sqrt(G_M_S2 * math.tan(math.radians(s.bank_limit_deg)) / kappa)
    return v_max - s.cruise_airspeed_m_s


class WindWatch:
    """Feed it the vehicle's wind now and then; :meth:`update` returns the notice's text
    the first time the average wind is more than the turns fly in, else None."""

    def __init__(self, mission: Mission) -> None:
        self._mission = mission
        self._limit_m_s = turns_fly_up_to_m_s(mission)
        self._average: np.ndarray | None = None
        self._t_s = 0.0
        self.told = False

    @property
    def wind_m_s(self) -> float:
        """The averaged horizontal wind (m/s); 0 before the first update."""
        return 0.0 if self._average is None else float(np.hypot(*self._average))

    def update(self, t_s: float, wind_enu_m_s: np.ndarray) -> str | None:
        wind = np.asarray(wind_enu_m_s, dtype=float)[:2]
        if not np.all(np.isfinite(wind)):
            return None  # no estimate: nothing to say
        if self._average is None:
            self._average = wind.copy()
        else:
            k = min(max(t_s - self._t_s, 0.0) / AVERAGE_S, 1.0)
            self._average = self._average + k * (wind - self._average)
        self._t_s = t_s
        w = self.wind_m_s
        if self.told or w <= self._limit_m_s + MARGIN_M_S:
            return None
        self.told = True
        s = self._mission.settings
        if w >= s.cruise_airspeed_m_s - MARGIN_M_S:
            # No plan for this wind: it refuses a wind the aircraft cannot fly against.
            return (
                f"the wind is {w:.1f} m/s, about the {s.cruise_airspeed_m_s:g} m/s airspeed "
                "or more: upwind the aircraft makes no headway (it is carried downwind), "
                "and no turn radius flies the mission in this wind"
            )
        kappa, what = tightest_turn(self._mission)
        bank_deg = float(bank_angle_deg(np.array(kappa), s.cruise_airspeed_m_s + w))
        plan_for_m_s = float(math.ceil(w))
        if plan_for_m_s >= s.cruise_airspeed_m_s:
            plan_for_m_s = round(w, 1)  # below the airspeed, as a mission must plan for
        radius_m = dataclasses.replace(s, plan_wind_m_s=plan_for_m_s).min_loiter_radius_m
        return (
            f"the wind is {w:.1f} m/s, more than the mission's turns fly in "
            f"({max(self._limit_m_s, 0.0):.1f} m/s; planned for {s.plan_wind_m_s:g} m/s): "
            f"downwind, {what} needs {bank_deg:.0f} deg of bank, past the "
            f"{s.bank_limit_deg:g} deg limit, so the aircraft is carried wide; planned for "
            f"this wind (plan_wind_m_s {plan_for_m_s:g}), the turns need a radius of "
            f"{radius_m:.1f} m"
        )
