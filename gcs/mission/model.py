"""The mission model: home, pass-through waypoints, loiter circles and settings (DESIGN 4).

Everything here is a frozen dataclass: a mission is a value. Change one with
:func:`dataclasses.replace` or :meth:`Mission.with_items`. Constructors do not check
anything (so that :func:`gcs.mission.validate` can report every problem at once);
loading a file always validates.

Flight order: the aircraft flies ``items[0]``, ``items[1]``, ... ``items[-1]`` and then,
when ``settings.loop_to`` is set, jumps back to ``items[loop_to]`` (a MAVLink DO_JUMP).
Waypoints are the Bernstein waypoints of paper Sec. IV; loiters are the circles the
Bernstein legs leave and join at tangent points (paper Sec. V, Fig. "planned mission").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum
from typing import ClassVar, TypedDict, Unpack

import numpy as np

from gcs.core.geodesy import enu_from_geodetic, geodetic_from_enu
from gcs.core.units import G_M_S2

__all__ = [
    "DEFAULT_MAX_CLIMB_DEG",
    "DEFAULT_MAX_DESCENT_DEG",
    "DEFAULT_MAX_JOIN_DISTANCE_M",
    "AltitudeFrame",
    "Home",
    "Item",
    "Loiter",
    "LoiterExit",
    "Mission",
    "MissionSettings",
    "Waypoint",
]


class AltitudeFrame(StrEnum):
    """What an item's ``altitude_m`` is measured from."""

    RELATIVE = "relative"  # above home (MAVLink MAV_FRAME_GLOBAL_RELATIVE_ALT)
    AMSL = "amsl"  # above mean sea level (MAVLink MAV_FRAME_GLOBAL)


class LoiterExit(StrEnum):
    """When the aircraft leaves a loiter for the next leg."""

    TURNS = "turns"  # after ``turns`` full circles (NAV_LOITER_TURNS)
    TIME = "time"  # after ``time_s`` seconds on the circle (NAV_LOITER_TIME)
    UNLIMITED = "unlimited"  # never by itself; the operator moves on (NAV_LOITER_UNLIM)
    ALTITUDE = "altitude"  # once at the loiter's altitude (NAV_LOITER_TO_ALT)


@dataclass(frozen=True)
class Home:
    """Origin of the world frame W (local ENU) and the datum of relative altitudes."""

    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float


@dataclass(frozen=True)
class Waypoint:
    """A point the Bernstein leg passes through (MAVLink NAV_WAYPOINT).

    ``hold_s`` and ``acceptance_radius_m`` are kept so a mission survives a round trip
    through QGroundControl; the planner passes through the point without stopping.
    """

    kind: ClassVar[str] = "waypoint"

    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    altitude_frame: AltitudeFrame = AltitudeFrame.RELATIVE
    hold_s: float = 0.0
    acceptance_radius_m: float = 0.0

    @classmethod
    def at_enu(
        cls,
        home: Home,
        e_m: float,
        n_m: float,
        altitude_m: float,
        altitude_frame: AltitudeFrame = AltitudeFrame.RELATIVE,
        **fields: float,
    ) -> Waypoint:
        """A waypoint placed in the world frame: ``e_m``, ``n_m`` east and north of home.

        The editor and tests think in metres around home; ``altitude_m`` is in
        ``altitude_frame`` as usual. :meth:`Mission.enu_positions` gives back ``e_m`` and
        ``n_m`` (to well under a millimetre); its up is the altitude above home less the
        Earth's curvature drop (about 8 mm at 300 m).
        """
        lat, lon = _lat_lon_at(home, e_m, n_m, altitude_m, altitude_frame)
        return cls(lat, lon, altitude_m, altitude_frame, **fields)


@dataclass(frozen=True)
class Loiter:
    """A circle flown at constant speed (MAVLink NAV_LOITER_*).

    ``radius_m`` is always positive; the direction is ``clockwise`` seen from above
    (MAVLink and QGroundControl encode it as the sign of the radius: positive is CW).
    ``turns`` applies to ``exit == TURNS``, ``time_s`` to ``exit == TIME``.
    ``heading_required`` is NAV_LOITER_TO_ALT's param1 (leave only when heading to the
    next waypoint).
    """

    kind: ClassVar[str] = "loiter"

    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    radius_m: float
    clockwise: bool = True
    exit: LoiterExit = LoiterExit.TURNS
    turns: float = 1.0
    time_s: float = 0.0
    altitude_frame: AltitudeFrame = AltitudeFrame.RELATIVE
    heading_required: bool = False

    @classmethod
    def at_enu(
        cls,
        home: Home,
        e_m: float,
        n_m: float,
        altitude_m: float,
        radius_m: float,
        altitude_frame: AltitudeFrame = AltitudeFrame.RELATIVE,
        **fields: Unpack[LoiterOptions],
    ) -> Loiter:
        """A loiter centred ``e_m``, ``n_m`` east and north of home (see Waypoint.at_enu)."""
        lat, lon = _lat_lon_at(home, e_m, n_m, altitude_m, altitude_frame)
        return cls(
            lat,
            lon,
            altitude_m,
            radius_m,
            altitude_frame=altitude_frame,
            **fields,
        )


class LoiterOptions(TypedDict, total=False):
    """The optional fields of :class:`Loiter`, as keywords of :meth:`Loiter.at_enu`."""

    clockwise: bool
    exit: LoiterExit
    turns: float
    time_s: float
    heading_required: bool


def _lat_lon_at(
    home: Home, e_m: float, n_m: float, altitude_m: float, frame: AltitudeFrame
) -> tuple[float, float]:
    # Convert at the item's own height: ENU "up" is not the local vertical away from
    # home, so a point 50 m up would otherwise land a fraction of a millimetre off.
    up_m = altitude_m - home.altitude_amsl_m if frame is AltitudeFrame.AMSL else altitude_m
    lat, lon, _ = geodetic_from_enu(home, e_m, n_m, up_m)
    return float(lat), float(lon)


Item = Waypoint | Loiter


#: Steepest climb (deg) the planner may ask of the aircraft, flight-path angle at cruise.
#: The Bixler-3-class model (gcs.aircraft.AircraftParams: 1.2 kg, L/D 5.7, 4.3 N of
#: thrust at full throttle and 14 m/s) climbs steadily at about 10.9 deg flat out
#: (sin(gamma) = (T_max - D) / W = (4.3 - 2.08) / 11.8 N), 10.4 deg in a 35 deg bank.
#: 7 deg takes 3.5 N of the 4.3 (82 % throttle), which leaves about 0.8 N, a fifth of
#: full thrust, to the feedback for gusts and tracking errors, in a turn too.
#: One constant so an airframe profile can supply it.
DEFAULT_MAX_CLIMB_DEG = 7.0
#: Steepest descent (deg) at cruise. Held at cruise speed the aircraft glides at
#: atan(D / L) = 10.2 deg with the motor off; 6 deg still needs 0.85 N of thrust, the
#: same margin to cut as the climb has to add. Steeper, airspeed would build up.
DEFAULT_MAX_DESCENT_DEG = 6.0
#: Farthest (m) a vehicle may be from where it joins the mission when a flight starts.
#: 20 km is an hour's return in 3 m/s of headwind at cruise, and beyond the range of a
#: small aircraft's radio link; anything farther is a wrong home, not a flight.
DEFAULT_MAX_JOIN_DISTANCE_M = 20_000.0


#: The curvature the default bank limit allows at the default cruise airspeed (1/m).
_DEFAULT_KAPPA_BANK = G_M_S2 * math.tan(math.radians(35.0)) / 14.0**2


@dataclass(frozen=True)
class MissionSettings:
    """How the mission is flown and planned.

    ``kappa_max`` bounds the horizontal curvature of the Bernstein legs (paper Sec. IV-B,
    1/m); ``degree`` is the Bernstein degree per segment; ``replan_rate_hz`` the rate of
    the re-linearised replans (paper: 10 Hz). ``loop_to`` is the 0-based index of the
    item flown after the last one (DO_JUMP), None for no loop; ``loop_repeat`` is the
    DO_JUMP repeat count, -1 for forever. ``max_climb_deg`` and ``max_descent_deg`` bound
    the flight-path angle of every leg (positive angles, deg); ``max_join_distance_m`` is
    how far from the mission a vehicle may start a flight (the joining leg's length).
    ``plan_wind_m_s`` is the strongest steady wind (m/s) the turns are planned for: the
    bank limit bounds the curvature of the *ground* path, which downwind the aircraft
    covers at cruise + wind, so a turn needs ``(V + w)^2 / V^2`` times the bank it needs
    in still air (0, the paper's bound: still air).
    ``airframe`` names the airframe profile the mission is for (docs/airframes.md: a
    built-in or a stored profile); None, as in every mission from before missions named
    one, is the Bixler-3. A flight or a command's ``--aircraft`` may fly another.
    """

    cruise_airspeed_m_s: float = 14.0
    bank_limit_deg: float = 35.0
    kappa_max: float = 0.02
    degree: int = 9
    replan_rate_hz: float = 10.0
    loop_to: int | None = None
    loop_repeat: int = -1
    max_climb_deg: float = DEFAULT_MAX_CLIMB_DEG
    max_descent_deg: float = DEFAULT_MAX_DESCENT_DEG
    max_join_distance_m: float = DEFAULT_MAX_JOIN_DISTANCE_M
    airframe: str | None = None
    plan_wind_m_s: float = 0.0

    @property
    def turn_speed_m_s(self) -> float:
        """The ground speed (m/s) the turns are planned at: cruise, plus the wind planned
        for (the worst case, downwind)."""
        return self.cruise_airspeed_m_s + self.plan_wind_m_s

    @property
    def kappa_bank(self) -> float:
        """Largest curvature (1/m) of the ground path the bank limit allows at the turn
        speed: g tan(phi) / (V + w)^2 (paper Sec. IV-B, with w = 0)."""
        return G_M_S2 * math.tan(math.radians(self.bank_limit_deg)) / self.turn_speed_m_s**2

    def fitted_kappa_max(self) -> float:
        """The curvature bound a mission gets when its file names none: the default 0.02
        1/m, or less where the bank limit at the turn speed allows less, keeping the
        default's share of what it allows (0.02 of 0.035 1/m at 14 m/s and 35 deg) as
        the margin the linearised bound and the controller's feedback fly in. A
        QGroundControl plan at 19 m/s has no room for 0.02 (the bank limit allows 0.019)
        and would otherwise be refused for a setting its author never saw."""
        default = MissionSettings.kappa_max
        try:
            bank = self.kappa_bank
        except (ArithmeticError, TypeError, ValueError):
            return default  # the speeds themselves are wrong: validation says which
        if not (math.isfinite(bank) and bank > 0.0):
            return default
        return min(default, bank * default / _DEFAULT_KAPPA_BANK)

    @property
    def min_loiter_radius_m(self) -> float:
        """Smallest circle (m) flyable within the bank limit at the turn speed:
        (V + w)^2 / (g tan(phi))."""
        return self.turn_speed_m_s**2 / (G_M_S2 * math.tan(math.radians(self.bank_limit_deg)))

    @property
    def wind_note(self) -> str:
        """What a turn limit's message adds when wind is planned for ("" in still air):
        " and 8 m/s of wind (22 m/s over the ground downwind)"."""
        if self.plan_wind_m_s == 0.0:
            return ""
        return (
            f" and {self.plan_wind_m_s:g} m/s of wind "
            f"({self.turn_speed_m_s:g} m/s over the ground downwind)"
        )


class SettingsChanges(TypedDict, total=False):
    """Fields of :class:`MissionSettings`, as keywords of :meth:`Mission.with_settings`."""

    cruise_airspeed_m_s: float
    bank_limit_deg: float
    kappa_max: float
    degree: int
    replan_rate_hz: float
    loop_to: int | None
    loop_repeat: int
    max_climb_deg: float
    max_descent_deg: float
    max_join_distance_m: float
    airframe: str | None
    plan_wind_m_s: float


@dataclass(frozen=True)
class KeptItem:
    """An item of a mission file this planner does not fly (take-off, land, return to
    launch, a speed change, a camera command, a QGroundControl survey, ...), kept so
    that it goes back out in the file, in its place.

    ``before`` is the index of the flown item it stood before (``len(items)``: after
    the last one). ``command`` is its MAVLink command (0 for a ``ComplexItem``) and
    ``label`` what it is, for showing. ``raw`` is the item as read, as canonical JSON
    text of a ``.plan`` item object (``QGC WPL`` lines are turned into the same
    ``SimpleItem`` form), so that a mission stays an immutable value.
    """

    before: int
    command: int
    label: str
    raw: str


@dataclass(frozen=True)
class Kept:
    """What a mission file holds besides the flown items, kept verbatim (issue 15):
    the items not flown, and a ``.plan``'s ``geoFence`` and ``rallyPoints`` objects as
    JSON text (None: the file had none). The planner ignores all of it."""

    items: tuple[KeptItem, ...] = ()
    geofence: str | None = None
    rally_points: str | None = None

    def __bool__(self) -> bool:
        return bool(self.items) or self.geofence is not None or self.rally_points is not None

    def file_position(self, flown_index: int) -> int:
        """Where flown item ``flown_index`` stood among the file's items: after every
        kept item that stood before it or before an earlier one."""
        return flown_index + sum(1 for k in self.items if k.before <= flown_index)

    def warnings(self) -> list[str]:
        """One line per kept item: what it is, and that the flight skips it."""
        return [
            f"{k.label} (before flown item {k.before}) is not flown by this planner: "
            "kept in the file, skipped in flight"
            for k in self.items
        ]


@dataclass(frozen=True)
class Mission:
    """A named mission: home, items in flight order, and settings.

    ``kept`` carries what the mission's file had besides (:class:`Kept`), so that an
    import, an edit and an export lose nothing a ground station or autopilot needs.
    """

    name: str
    home: Home
    items: tuple[Item, ...]
    settings: MissionSettings = dataclasses.field(default_factory=MissionSettings)
    kept: Kept = dataclasses.field(default_factory=Kept)

    def __post_init__(self) -> None:
        # Accept any iterable (a list from a form, a generator) but store a tuple, so the
        # mission stays hashable-in-spirit and compares equal however it was built.
        if not isinstance(self.items, tuple):
            object.__setattr__(self, "items", tuple(self.items))

    def with_items(self, items: Iterable[Item]) -> Mission:
        """The same mission with other items."""
        return dataclasses.replace(self, items=tuple(items))

    def with_settings(self, **changes: Unpack[SettingsChanges]) -> Mission:
        """The same mission with some settings changed, e.g. ``with_settings(loop_to=0)``."""
        return dataclasses.replace(self, settings=dataclasses.replace(self.settings, **changes))

    def altitude_amsl_m(self, item: Item) -> float:
        """An item's altitude above mean sea level, whatever its frame."""
        if item.altitude_frame is AltitudeFrame.AMSL:
            return float(item.altitude_m)
        return float(self.home.altitude_amsl_m + item.altitude_m)

    def enu_positions(self) -> np.ndarray:
        """Item positions (waypoints, loiter centres) in W: shape (N, 3), metres, z up."""
        if not self.items:
            return np.zeros((0, 3))
        lat = np.array([item.latitude_deg for item in self.items], dtype=float)
        lon = np.array([item.longitude_deg for item in self.items], dtype=float)
        alt = np.array([self.altitude_amsl_m(item) for item in self.items], dtype=float)
        e, n, u = enu_from_geodetic(self.home, lat, lon, alt)
        return np.column_stack([e, n, u])

    def flight_order(self) -> list[tuple[int, int]]:
        """Index pairs ``(i, j)`` of consecutive items in flight order.

        ``(0, 1), (1, 2), ...`` and, when the mission loops, the wrap ``(last, loop_to)``
        (left out when the loop goes back to the last item itself: no leg is flown).
        """
        last = len(self.items) - 1
        pairs = [(i, i + 1) for i in range(last)]
        loop_to = self.settings.loop_to
        if loop_to is not None and 0 <= loop_to < last:
            pairs.append((last, loop_to))
        return pairs
