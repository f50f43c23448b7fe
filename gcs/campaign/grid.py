"""A campaign's grid: every flight it flies, one :class:`FlightSpec` per point of the grid.

A grid is the product of its axes (missions, aircraft, field altitudes, controller forms,
winds, turbulence levels, seeds). Two points that would fly the same flight are one:
calm air has no direction (a 0 m/s wind is flown once, "from" 0), and without turbulence
the seed changes nothing in a simulator without sensor noise, so such a flight is flown
with seed 0 only. A spec's :attr:`FlightSpec.flight_id` is a digest of everything that
decides the flight, so a resumed campaign knows which flights it already has.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
import shlex
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from gcs.aircraft.airframe import DEFAULT_AIRFRAME, Airframe, dumps_airframe, load_airframe
from gcs.core.wind import Wind, parse_wind
from gcs.mission import AltitudeFrame, Home, Mission, dumps_json

__all__ = [
    "MAX_FLIGHTS",
    "AirframeSource",
    "CampaignGrid",
    "FlightSpec",
    "GridSize",
    "MissionSource",
    "grid_size",
    "parse_float_axis",
    "parse_wind_axes",
    "parse_wind_options",
    "parse_wind_pairs",
    "parse_winds",
    "wind_product",
    "with_field_altitude",
]

#: Simulated vehicles a campaign may fly (never a real aircraft over a link).
CAMPAIGN_VEHICLES = ("jsbsim", "pointmass")
#: The most flights one campaign may have (the command line's and the server's): over
#: three hours of JSBSim flights on two cores, and a list of flights that fits in memory.
MAX_FLIGHTS = 5000


def with_field_altitude(mission: Mission, field_alt_amsl_m: float) -> Mission:
    """The same mission flown from a field ``field_alt_amsl_m`` above mean sea level.

    Home moves up or down; items given relative to home stay where they are above the
    field, and items given above mean sea level move by the same step, so the mission
    keeps its shape over the ground.
    """
    step_m = field_alt_amsl_m - mission.home.altitude_amsl_m
    if step_m == 0.0:
        return mission
    items = [
        dataclasses.replace(item, altitude_m=item.altitude_m + step_m)
        if item.altitude_frame is AltitudeFrame.AMSL
        else item
        for item in mission.items
    ]
    home = Home(mission.home.latitude_deg, mission.home.longitude_deg, field_alt_amsl_m)
    return dataclasses.replace(mission, home=home, items=tuple(items))


@dataclass(frozen=True)
class MissionSource:
    """A mission as a campaign carries it: its name, where it came from, its text.

    The text (the project's JSON form) travels with every flight, so a worker on another
    machine of a cluster needs no copy of the file; ``path`` is for the `gcs fly` command
    that reproduces a flight.
    """

    name: str
    path: str
    json_text: str

    @classmethod
    def of(cls, mission: Mission, path: str) -> MissionSource:
        return cls(mission.name, path, dumps_json(mission))

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.json_text.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class AirframeSource:
    """An airframe as a campaign carries it: the name it was given by, and its profile.

    ``name`` is what ``--aircraft`` was given (a built-in's name, a saved profile's, a
    TOML path) and what the `gcs fly` command repeats; the TOML text travels with every
    flight, as the mission's does.
    """

    name: str
    toml_text: str

    @classmethod
    def of(cls, airframe: Airframe, name: str) -> AirframeSource:
        return cls(name, dumps_airframe(airframe))

    @classmethod
    def builtin(cls, name: str = DEFAULT_AIRFRAME) -> AirframeSource:
        return cls.of(load_airframe(name), name)

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.toml_text.encode()).hexdigest()[:12]


def _default_aircraft() -> tuple[AirframeSource, ...]:
    return (AirframeSource.builtin(),)


@dataclass(frozen=True)
class FlightSpec:
    """One flight of a campaign: the mission and every axis's value."""

    mission: MissionSource
    vehicle: str
    airframe: AirframeSource
    field_alt_m: float | None  # None: the mission's own home altitude
    controller: str
    wind_speed_m_s: float
    wind_from_deg: float
    turbulence: str
    seed: int
    laps: int | None
    duration_s: float | None

    @property
    def wind(self) -> Wind:
        return Wind(self.wind_speed_m_s, self.wind_from_deg)

    def axes(self) -> dict[str, object]:
        """The axis values, as the results table's columns carry them."""
        return {
            "mission": self.mission.name,
            "vehicle": self.vehicle,
            "aircraft": self.airframe.name,
            "field_alt_m": self.field_alt_m,
            "controller": self.controller,
            "wind_speed_m_s": self.wind_speed_m_s,
            "wind_from_deg": self.wind_from_deg,
            "turbulence": self.turbulence,
            "seed": self.seed,
        }

    @property
    def flight_id(self) -> str:
        """A digest of everything that decides the flight (the mission's text included)."""
        key = "|".join(
            [self.mission.digest, self.airframe.digest]
            + [repr(v) for v in self.axes().values()]
            + [repr(self.laps), repr(self.duration_s)]
        )
        return hashlib.sha256(key.encode()).hexdigest()[:16]

    def fly_command(self) -> str:
        """The `gcs fly` command that flies this flight again, to the last digit."""
        words = ["gcs", "fly", self.mission.path]
        if self.vehicle != "jsbsim":
            words += ["--vehicle", self.vehicle]
        if self.airframe.name != DEFAULT_AIRFRAME:
            words += ["--aircraft", self.airframe.name]
        if self.field_alt_m is not None:
            words += ["--field-alt", _g(self.field_alt_m)]
        words += ["--wind", f"{_g(self.wind_speed_m_s)}@{_g(self.wind_from_deg)}"]
        if self.turbulence != "none":
            words += ["--turbulence", self.turbulence]
        if self.seed:
            words += ["--seed", str(self.seed)]
        if self.controller != "path":
            words += ["--controller", self.controller]
        if self.duration_s is not None:
            words += ["--duration", _g(self.duration_s)]
        elif self.laps is not None and self.laps != 1:
            words += ["--laps", str(self.laps)]
        return shlex.join(words)


def _g(value: float) -> str:
    return f"{value:g}"


@dataclass(frozen=True)
class CampaignGrid:
    """The axes of a campaign; :meth:`flights` is its list of flights, in a fixed order."""

    missions: tuple[MissionSource, ...]
    winds: tuple[Wind, ...] = (Wind(0.0, 0.0),)
    turbulence: tuple[str, ...] = ("none",)
    seeds: int = 1
    aircraft: tuple[AirframeSource, ...] = dataclasses.field(default_factory=_default_aircraft)
    field_alts_m: tuple[float | None, ...] = (None,)
    controllers: tuple[str, ...] = ("path",)
    vehicle: str = "jsbsim"
    laps: int | None = 1
    duration_s: float | None = None

    def flights(self) -> list[FlightSpec]:
        """Every flight of the grid once, same order on every call (and every machine)."""
        seen: set[str] = set()
        out: list[FlightSpec] = []
        for mission, aircraft, alt, controller, wind, turbulence, seed in itertools.product(
            self.missions,
            self.aircraft,
            self.field_alts_m,
            self.controllers,
            _distinct_winds(self.winds),
            self.turbulence,
            range(self.seeds),
        ):
            if turbulence == "none" and seed:
                continue  # nothing random to seed: the same flight as seed 0
            spec = FlightSpec(
                mission=mission,
                vehicle=self.vehicle,
                airframe=aircraft,
                field_alt_m=alt,
                controller=controller,
                wind_speed_m_s=wind.speed_m_s,
                wind_from_deg=wind.from_deg,
                turbulence=turbulence,
                seed=seed,
                laps=self.laps,
                duration_s=self.duration_s,
            )
            if spec.flight_id not in seen:
                seen.add(spec.flight_id)
                out.append(spec)
        return out

    def describe(self) -> dict[str, object]:
        """The grid as JSON: what a resumed campaign must match."""
        return {
            "missions": [
                {"name": m.name, "path": m.path, "digest": m.digest} for m in self.missions
            ],
            "winds": [[w.speed_m_s, w.from_deg] for w in self.winds],
            "turbulence": list(self.turbulence),
            "seeds": self.seeds,
            "aircraft": [{"name": a.name, "digest": a.digest} for a in self.aircraft],
            "field_alts_m": list(self.field_alts_m),
            "controllers": list(self.controllers),
            "vehicle": self.vehicle,
            "laps": self.laps,
            "duration_s": self.duration_s,
        }


@dataclass(frozen=True)
class GridSize:
    """How many flights a grid has, and the axes that multiply to it (``"30 wind
    speeds"``, ``"72 directions"``, ...; an axis of one value is left out)."""

    flights: int
    factors: tuple[str, ...]

    def __str__(self) -> str:
        noun = "flight" if self.flights == 1 else "flights"
        factors = f" ({' x '.join(self.factors)})" if self.factors else ""
        return f"{self.flights} {noun}{factors}"

    def check(self, limit: int = MAX_FLIGHTS) -> None:
        """ValueError with the count and its axes if the grid has more than ``limit``."""
        if self.flights > limit:
            raise ValueError(f"the grid has {self}; at most {limit}")


def grid_size(
    *,
    missions: int = 1,
    aircraft: int = 1,
    field_alts: int = 1,
    controllers: int = 1,
    wind_speeds_m_s: Sequence[float] = (0.0,),
    wind_from_deg: Sequence[float] = (0.0,),
    winds: Sequence[Wind] | None = None,
    turbulence: Sequence[str] = ("none",),
    seeds: int = 1,
) -> GridSize:
    """The flights :meth:`CampaignGrid.flights` would list, counted from the axes alone.

    Nothing is multiplied out: a request whose every list is short but whose product is
    10^8 flights is refused in microseconds instead of filling the memory. The count is
    :meth:`CampaignGrid.flights`'s: calm air once, turbulence ``none`` with seed 0 only.
    ``winds``: explicit winds (``--wind`` pairs), in place of speeds x directions.
    """
    factors: list[str] = []

    def axis(count: int, noun: str) -> int:
        if count != 1:
            factors.append(_count(count, noun))
        return count

    def crossed(once: str | None, others: int, noun: str, per: int, per_noun: str) -> int:
        """``others`` values of an axis, each flown ``per`` times over a second axis,
        and ``once`` (a value the second axis does not vary) flown once."""
        if once is not None and others and per > 1:
            factors.append(f"({once} + {_count(others, noun)} x {_count(per, per_noun)})")
            return 1 + others * per
        return axis(others + (once is not None), noun) * (axis(per, per_noun) if others else 1)

    flights = 1
    if winds is not None:
        flights *= axis(len(_distinct_winds(winds)), "wind")
    else:
        # Calm air has no direction: it is flown once, not once per direction.
        speeds = set(wind_speeds_m_s)
        calm = "1 calm" if 0.0 in speeds else None
        directions = len({d % 360.0 for d in wind_from_deg})
        flights *= crossed(calm, len(speeds - {0.0}), "wind speed", directions, "direction")
    # Without turbulence nothing is random: "none" is flown with seed 0 only.
    levels = set(turbulence)
    still = "none" if "none" in levels else None
    flights *= crossed(still, len(levels - {"none"}), "turbulence level", seeds, "seed")
    flights *= axis(controllers, "controller")
    flights *= axis(aircraft, "aircraft")
    flights *= axis(field_alts, "field altitude")
    flights *= axis(missions, "mission")
    return GridSize(flights, tuple(factors))


def _count(count: int, noun: str) -> str:
    plural = noun if noun == "aircraft" or count == 1 else noun + "s"
    return f"{count} {plural}"


def _distinct_winds(winds: Iterable[Wind]) -> list[Wind]:
    out: list[Wind] = []
    for w in winds:
        w = Wind(0.0, 0.0) if w.speed_m_s == 0.0 else Wind(w.speed_m_s, w.from_deg % 360.0)
        if w not in out:
            out.append(w)
    return out


def parse_float_axis(text: str, name: str, lo: float, hi: float) -> list[float]:
    """``1,2,5`` or ``START:STOP:STEP`` (STOP included when the steps reach it), in [lo, hi].

    ValueError names the option and the reason.
    """
    values: list[float] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            raise ValueError(f"{name} {text!r}: an empty value")
        if ":" in part:
            fields = part.split(":")
            if len(fields) != 3:
                raise ValueError(f"{name} {part!r}: a range is START:STOP:STEP, e.g. 0:8:2")
            start, stop, step = (_number(f, name) for f in fields)
            if step <= 0 or stop < start:
                raise ValueError(f"{name} {part!r}: needs STEP > 0 and STOP >= START")
            count = math.floor((stop - start) / step + 1e-9) + 1
            if count > 10_000:
                raise ValueError(f"{name} {part!r}: more than 10000 values")
            values += [start + i * step for i in range(count)]
        else:
            values.append(_number(part, name))
    for v in values:
        if not lo <= v <= hi:
            raise ValueError(f"{name}: {v:g} is outside [{lo:g}, {hi:g}]")
    return list(dict.fromkeys(values))


def _number(text: str, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{name} {text!r}: not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} {text!r}: not a finite number")
    return value


def parse_wind_axes(speeds: str | None, froms: str | None) -> tuple[list[float], list[float]]:
    """The wind speeds of ``--wind-speed`` and the directions of ``--wind-from``
    (distinct, modulo 360, so ``0:360:45`` is eight of them), not yet multiplied."""
    speed_list = parse_float_axis(speeds, "--wind-speed", 0.0, 30.0) if speeds else [0.0]
    from_list = parse_float_axis(froms, "--wind-from", -360.0, 720.0) if froms else [0.0]
    return speed_list, list(dict.fromkeys(d % 360.0 for d in from_list))


def wind_product(speeds: Sequence[float], directions: Sequence[float]) -> tuple[Wind, ...]:
    """Every speed from every direction."""
    return tuple(Wind(s, d) for s in speeds for d in directions)


def parse_wind_options(
    pairs: Sequence[str] | None, speeds: str | None, froms: str | None
) -> tuple[tuple[Wind, ...] | None, list[float], list[float]]:
    """``--wind`` pairs (None if not given), else the speeds and directions of
    ``--wind-speed`` and ``--wind-from`` (:func:`parse_wind_axes`), not yet multiplied:
    counted first, a grid's size is known before its winds are listed."""
    if pairs and (speeds or froms):
        raise ValueError("--wind: give SPEED@FROM pairs or --wind-speed/--wind-from, not both")
    if pairs:
        return parse_wind_pairs(pairs), [], []
    return None, *parse_wind_axes(speeds, froms)


def parse_winds(
    pairs: Sequence[str] | None, speeds: str | None, froms: str | None
) -> tuple[Wind, ...]:
    """Winds from ``--wind 2@45,4@90`` pairs, or the product of ``--wind-speed`` and
    ``--wind-from`` (:func:`parse_wind_options`)."""
    given, speed_list, directions = parse_wind_options(pairs, speeds, froms)
    return given if given is not None else wind_product(speed_list, directions)


def parse_wind_pairs(pairs: Sequence[str]) -> tuple[Wind, ...]:
    """Winds from ``--wind 2@45,4@90`` pairs (repeatable)."""
    return tuple(parse_wind(p.strip()) for group in pairs for p in group.split(","))
