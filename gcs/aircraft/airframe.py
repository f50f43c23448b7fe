"""Airframe profiles: what one aircraft is, read from one TOML file (issue 13).

An :class:`Airframe` holds everything the ground station must know about the aircraft
it flies: mass and geometry, the lift and drag coefficients of the paper's aerodynamic
model (Sec. II-A, :class:`~gcs.aircraft.aero.AircraftParams`), the thrust available and
PX4's mapping from thrust in newtons to normalised thrust, the flight envelope (cruise,
minimum and maximum airspeed, bank, pitch, load factor, climb and descent rates), the
gains of the simulated PX4-like inner loop, and the JSBSim model that simulates it.

Profiles are TOML (read with :mod:`tomllib`, written with ``tomli_w``)::

    name = "bixler3"
    [geometry]   mass_kg, wing_area_m2, span_m, chord_m
    [aero]       CL0, CL_alpha_per_rad, CL_max, CL_min, CD0, oswald_efficiency
    [thrust]     max_thrust_n (at cruise), or airspeed_m_s + max_thrust_at_n (a table)
    [px4]        thrust_map = "linear" (max_thrust_n) or "table" (throttle, thrust_n)
    [envelope]   cruise/min/max_airspeed_m_s, bank_limit_deg, pitch_max/min_deg, ...
    [inner_loop] PX4-like gains (names of gcs.vehicle.inner_loop.InnerLoopParams)
    [jsbsim]     model = a built-in name, or the path of a JSBSim *.xml

Every key is checked: an unknown key, a missing one, a wrong type or a value out of
range is refused with one line naming the key (:class:`AirframeError`). The built-ins
live in the package (``gcs/aircraft/data``); the Bixler-3 reproduces the defaults of
:class:`AircraftParams`, :class:`LinearThrustMap` and the inner loop exactly, so that
seeded flights are unchanged by flying "the Bixler profile" instead of the defaults.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import tomllib
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from gcs.core.units import G_M_S2

from .aero import AircraftParams, trim
from .thrust import LinearThrustMap, TableThrustMap, ThrustMap

__all__ = [
    "DEFAULT_AIRFRAME",
    "Airframe",
    "AirframeError",
    "Envelope",
    "InnerLoopGains",
    "JsbsimModel",
    "builtin_names",
    "dump_airframe",
    "dumps_airframe",
    "load_airframe",
    "parse_airframe",
    "parse_airframe_text",
    "resolve_jsbsim_model",
]

#: The airframe flown when none is named (``--aircraft`` default).
DEFAULT_AIRFRAME = "bixler3"

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


class AirframeError(ValueError):
    """A profile that cannot be used: ``key`` names what is wrong, ``reason`` says why.

    ``str(err)`` is one line, ``"<key>: <reason>"`` (with the file when known).
    """

    def __init__(self, key: str, reason: str, source: str | None = None) -> None:
        self.key = key
        self.reason = reason
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{key}: {reason}")


@dataclass(frozen=True)
class Envelope:
    """Where the aircraft may fly: airspeeds, attitude, load factor, climb and descent.

    ``bank_limit_deg`` is the most bank the controller may command (missions plan their
    turns within their own, lower, bank limit, which may not exceed this one);
    ``max_climb_deg`` and ``max_descent_deg`` are the steepest flight-path angles at cruise
    the planner may ask for (a mission's own limits are held to them).
    """

    cruise_airspeed_m_s: float
    min_airspeed_m_s: float
    max_airspeed_m_s: float
    bank_limit_deg: float = 45.0
    pitch_max_deg: float = 25.0
    pitch_min_deg: float = -25.0
    load_factor_max: float = 2.5
    max_climb_deg: float = 7.0
    max_descent_deg: float = 6.0

    def kappa_max(self, airspeed_m_s: float | None = None) -> float:
        """Largest horizontal curvature (1/m) within the bank limit: ``g tan(phi) / V^2``."""
        v = self.cruise_airspeed_m_s if airspeed_m_s is None else airspeed_m_s
        return G_M_S2 * math.tan(math.radians(self.bank_limit_deg)) / (v * v)

    def min_turn_radius_m(self, airspeed_m_s: float | None = None) -> float:
        """Smallest circle (m) flyable within the bank limit: ``V^2 / (g tan(phi))``."""
        return 1.0 / self.kappa_max(airspeed_m_s)


@dataclass(frozen=True)
class InnerLoopGains:
    """Gains of the simulated PX4-like attitude and rate loops (PX4 parameter names).

    :class:`gcs.vehicle.inner_loop.InnerLoopParams` adds the trims (the simulator finds
    those at trim). Defaults are the ones tuned on the JSBSim Bixler-3; the airspeed-
    scaling fields default to the envelope's cruise, minimum and maximum airspeed when a
    profile leaves them out.
    """

    roll_time_constant_s: float = 0.4  # FW_R_TC
    pitch_time_constant_s: float = 0.4  # FW_P_TC
    roll_rate_max_rad_s: float = math.radians(70.0)  # FW_R_RMAX
    pitch_rate_max_up_rad_s: float = math.radians(60.0)  # FW_P_RMAX_POS
    pitch_rate_max_down_rad_s: float = math.radians(60.0)  # FW_P_RMAX_NEG
    yaw_rate_max_rad_s: float = math.radians(50.0)  # FW_Y_RMAX
    # Roll rate loop: FW_RR_P, FW_RR_I, FW_RR_FF, FW_RR_IMAX.
    roll_rate_p: float = 0.25
    roll_rate_i: float = 0.4
    roll_rate_ff: float = 0.45
    roll_rate_i_max: float = 0.2
    # Pitch rate loop: FW_PR_P, FW_PR_I, FW_PR_FF, FW_PR_IMAX.
    pitch_rate_p: float = 0.3
    pitch_rate_i: float = 0.4
    pitch_rate_ff: float = 0.9
    pitch_rate_i_max: float = 0.4
    # Yaw rate loop (rudder): FW_YR_P, FW_YR_I, FW_YR_FF, FW_YR_IMAX.
    yaw_rate_p: float = 0.1
    yaw_rate_i: float = 0.0
    yaw_rate_ff: float = 0.2
    yaw_rate_i_max: float = 0.2
    # Airspeed scaling: FW_AIRSPD_TRIM, and the clamp of the airspeed it divides by
    # (FW_AIRSPD_STALL, FW_AIRSPD_MAX) so that scaling stays bounded.
    airspeed_trim_m_s: float = 14.0
    airspeed_min_m_s: float = 9.0
    airspeed_max_m_s: float = 25.0
    # Turn coordination uses at most this bank (PX4 constrains roll to +/-80 deg there;
    # tan grows without bound near 90 deg).
    coordination_roll_max_rad: float = math.radians(80.0)


@dataclass(frozen=True)
class JsbsimModel:
    """A JSBSim aircraft as ``FGFDMExec.load_model_with_paths`` wants it.

    ``root_dir/aircraft_dir_name/name.xml`` is the model; ``engine_dir`` holds its
    engines and propellers, ``systems_dir`` its systems (JSBSim's own layout puts
    ``engine/`` at the root beside ``aircraft/``; FlightGear's puts ``Engines/`` beside
    the XML).
    """

    name: str
    xml_path: Path
    engine_dir: Path
    systems_dir: Path
    builtin: bool

    @property
    def aircraft_dir(self) -> Path:
        return self.xml_path.parent

    @property
    def root_dir(self) -> Path:
        return self.xml_path.parent.parent


@dataclass(frozen=True)
class Airframe:
    """One aircraft: model, thrust, PX4 thrust mapping, envelope, gains, simulation.

    ``aero`` is the paper's aerodynamic model (Sec. II-A) that the flatness controller
    inverts and the point-mass vehicle integrates; its ``thrust_max_n`` is the thrust
    available at cruise. ``thrust_table`` (airspeed, most thrust) pairs, when given,
    describe how the available thrust changes with airspeed. ``px4_thrust`` maps newtons
    to PX4's normalised thrust on a real aircraft. ``jsbsim_model`` is a built-in model's
    name or the path of a JSBSim XML (relative paths are relative to ``source``'s folder).
    """

    name: str
    aero: AircraftParams
    envelope: Envelope
    px4_thrust: LinearThrustMap | TableThrustMap
    inner_loop: InnerLoopGains = field(default_factory=InnerLoopGains)
    chord_m: float = 0.18
    thrust_table: tuple[tuple[float, float], ...] = ()
    jsbsim_model: str = "bixler3"
    description: str = ""
    source: str | None = None

    @property
    def thrust_map(self) -> ThrustMap:
        """Newtons <-> PX4's normalised thrust for this aircraft."""
        return self.px4_thrust

    @property
    def trim_thrust_n(self) -> float:
        """Thrust of level flight at cruise (what a link streams before the controller)."""
        return trim(self.aero, self.envelope.cruise_airspeed_m_s).thrust_n

    @property
    def stall_speed_m_s(self) -> float:
        """1 g stall speed at ``CL_max`` (sea level)."""
        return self.aero.stall_speed_m_s

    def max_thrust_n(self, airspeed_m_s: float) -> float:
        """Most thrust available at an airspeed (the table, else ``aero.thrust_max_n``)."""
        if not self.thrust_table:
            return self.aero.thrust_max_n
        return _table_thrust(self.thrust_table, airspeed_m_s)

    def jsbsim(self) -> JsbsimModel:
        """The JSBSim model to simulate this aircraft with; AirframeError if missing."""
        return resolve_jsbsim_model(self.jsbsim_model, self.source)

    def limits(self) -> dict[str, float]:
        """The numbers a pilot checks, for listings and the page."""
        env = self.envelope
        return {
            "mass_kg": self.aero.mass_kg,
            "span_m": self.aero.span_m,
            "wing_area_m2": self.aero.wing_area_m2,
            "cruise_airspeed_m_s": env.cruise_airspeed_m_s,
            "min_airspeed_m_s": env.min_airspeed_m_s,
            "max_airspeed_m_s": env.max_airspeed_m_s,
            "stall_speed_m_s": self.stall_speed_m_s,
            "bank_limit_deg": env.bank_limit_deg,
            "min_turn_radius_m": env.min_turn_radius_m(),
            "kappa_max": env.kappa_max(),
            "max_climb_deg": env.max_climb_deg,
            "max_descent_deg": env.max_descent_deg,
            "max_thrust_n": self.aero.thrust_max_n,
        }


# ------------------------------------------------------------------ the TOML schema

# (key, required) per section; the types and ranges are checked in _build.
_GEOMETRY = ("mass_kg", "wing_area_m2", "span_m", "chord_m")
_AERO = ("CL0", "CL_alpha_per_rad", "CL_max", "CL_min", "CD0", "oswald_efficiency")
_AERO_OPTIONAL = ("air_density_kg_m3",)
_THRUST = ("max_thrust_n", "airspeed_m_s", "max_thrust_at_n")
_PX4 = ("thrust_map", "max_thrust_n", "throttle", "thrust_n")
_ENVELOPE_REQUIRED = ("cruise_airspeed_m_s", "min_airspeed_m_s", "max_airspeed_m_s")
_ENVELOPE = tuple(f.name for f in dataclasses.fields(Envelope))
_INNER = tuple(f.name for f in dataclasses.fields(InnerLoopGains))
_JSBSIM = ("model",)
_TOP = ("name", "description", "geometry", "aero", "thrust", "px4", "envelope", "inner_loop")
_SECTIONS: dict[str, tuple[str, ...]] = {
    "geometry": _GEOMETRY,
    "aero": _AERO + _AERO_OPTIONAL,
    "thrust": _THRUST,
    "px4": _PX4,
    "envelope": _ENVELOPE,
    "inner_loop": _INNER,
    "jsbsim": _JSBSIM,
}

# Plausible ranges of a fixed-wing from a hand-launched glider to a light aircraft (a
# JSBSim Cessna flies too): a value outside is a typo or a unit mistake (grams for
# kilograms, degrees for radians).
_RANGES: dict[str, tuple[float, float]] = {
    "geometry.mass_kg": (0.05, 2500.0),
    "geometry.wing_area_m2": (0.01, 40.0),
    "geometry.span_m": (0.1, 20.0),
    "geometry.chord_m": (0.01, 3.0),
    "aero.CL0": (-0.5, 1.5),
    "aero.CL_alpha_per_rad": (1.0, 8.0),
    "aero.CL_max": (0.3, 3.0),
    "aero.CL_min": (-2.0, 0.5),
    "aero.CD0": (0.005, 0.3),
    "aero.oswald_efficiency": (0.3, 1.0),
    "aero.air_density_kg_m3": (0.5, 1.5),
    "thrust.max_thrust_n": (0.01, 10000.0),
    "px4.max_thrust_n": (0.01, 10000.0),
    "envelope.cruise_airspeed_m_s": (3.0, 80.0),
    "envelope.min_airspeed_m_s": (2.0, 80.0),
    "envelope.max_airspeed_m_s": (3.0, 100.0),
    "envelope.bank_limit_deg": (5.0, 70.0),
    "envelope.pitch_max_deg": (5.0, 60.0),
    "envelope.pitch_min_deg": (-60.0, -5.0),
    "envelope.load_factor_max": (1.2, 10.0),
    "envelope.max_climb_deg": (0.5, 30.0),
    "envelope.max_descent_deg": (0.5, 30.0),
}
# Inner-loop gains: time constants and rates positive, gains and limits non-negative.
_POSITIVE_INNER = {
    "roll_time_constant_s",
    "pitch_time_constant_s",
    "roll_rate_max_rad_s",
    "pitch_rate_max_up_rad_s",
    "pitch_rate_max_down_rad_s",
    "yaw_rate_max_rad_s",
    "airspeed_trim_m_s",
    "airspeed_min_m_s",
    "airspeed_max_m_s",
    "coordination_roll_max_rad",
}


class _Reader:
    """Typed reads of one TOML table, each failure naming its dotted key."""

    def __init__(self, table: Mapping[str, Any], prefix: str, source: str | None) -> None:
        self.table = table
        self.prefix = prefix
        self.source = source

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def fail(self, name: str, reason: str) -> AirframeError:
        return AirframeError(self.key(name), reason, self.source)

    def has(self, name: str) -> bool:
        return name in self.table

    def number(self, name: str, default: float | None = None) -> float:
        if name not in self.table:
            if default is None:
                raise self.fail(name, "missing (a number is required)")
            return default
        value = self.table[name]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(name, f"must be a number, not {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(name, f"must be finite, not {value}")
        lo_hi = _RANGES.get(self.key(name))
        if lo_hi is not None and not lo_hi[0] <= value <= lo_hi[1]:
            raise self.fail(name, f"{value:g} is outside {lo_hi[0]:g}..{lo_hi[1]:g}")
        return value

    def numbers(self, name: str) -> tuple[float, ...]:
        value = self.table.get(name)
        if not isinstance(value, list) or not value:
            raise self.fail(name, "must be a non-empty list of numbers")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise self.fail(name, f"element {i} ({v!r}) is not a finite number")
            out.append(float(v))
        return tuple(out)

    def string(self, name: str, default: str | None = None) -> str:
        if name not in self.table:
            if default is None:
                raise self.fail(name, "missing (a string is required)")
            return default
        value = self.table[name]
        if not isinstance(value, str):
            raise self.fail(name, f"must be a string, not {type(value).__name__}")
        return value

    def section(self, name: str, required: bool = True) -> _Reader:
        value = self.table.get(name)
        if value is None:
            if required:
                raise self.fail(name, "missing section")
            value = {}
        if not isinstance(value, dict):
            raise self.fail(name, "must be a table ([section])")
        reader = _Reader(value, self.key(name), self.source)
        allowed = _SECTIONS[name]
        for key in value:
            if key not in allowed:
                raise reader.fail(key, f"unknown key (expected one of {', '.join(allowed)})")
        return reader


def parse_airframe(data: Mapping[str, Any], source: str | None = None) -> Airframe:
    """An airframe from a parsed TOML document; AirframeError naming the first bad key."""
    top = _Reader(data, "", source)
    for key in data:
        if key not in (*_TOP, "jsbsim"):
            raise top.fail(key, f"unknown key (expected one of {', '.join((*_TOP, 'jsbsim'))})")
    name = top.string("name")
    if not _NAME_RE.match(name):
        raise top.fail(
            "name",
            f"{name!r} must be 1-64 letters, digits, '_', '-' or '.', starting with a "
            "letter or digit (it names a file)",
        )
    description = top.string("description", "")
    geo = top.section("geometry")
    mass = geo.number("mass_kg")
    area = geo.number("wing_area_m2")
    span = geo.number("span_m")
    chord = geo.number("chord_m")
    aspect = span * span / area
    if not 2.0 <= aspect <= 40.0:
        raise geo.fail("span_m", f"aspect ratio span^2 / wing area = {aspect:.1f} is outside 2..40")

    aero = top.section("aero")
    cl0 = aero.number("CL0")
    cla = aero.number("CL_alpha_per_rad")
    cl_max = aero.number("CL_max")
    cl_min = aero.number("CL_min")
    if cl_max <= cl0:
        raise aero.fail("CL_max", f"{cl_max:g} must be above CL0 ({cl0:g})")
    if cl_min >= cl0:
        raise aero.fail("CL_min", f"{cl_min:g} must be below CL0 ({cl0:g})")
    cd0 = aero.number("CD0")
    oswald = aero.number("oswald_efficiency")
    rho = aero.number("air_density_kg_m3", 1.225)

    env = top.section("envelope")
    cruise = env.number("cruise_airspeed_m_s")
    v_min = env.number("min_airspeed_m_s")
    v_max = env.number("max_airspeed_m_s")
    if not v_min < cruise < v_max:
        raise env.fail(
            "cruise_airspeed_m_s",
            f"{cruise:g} must lie between min_airspeed_m_s ({v_min:g}) and "
            f"max_airspeed_m_s ({v_max:g})",
        )
    envelope_values: dict[str, float] = {
        "cruise_airspeed_m_s": cruise,
        "min_airspeed_m_s": v_min,
        "max_airspeed_m_s": v_max,
    }
    for key in _ENVELOPE:
        if key not in envelope_values and env.has(key):
            envelope_values[key] = env.number(key)
    envelope = Envelope(**envelope_values)

    thrust = top.section("thrust")
    table: tuple[tuple[float, float], ...] = ()
    if thrust.has("airspeed_m_s") or thrust.has("max_thrust_at_n"):
        speeds = thrust.numbers("airspeed_m_s")
        forces = thrust.numbers("max_thrust_at_n")
        if len(speeds) != len(forces) or len(speeds) < 2:
            raise thrust.fail(
                "max_thrust_at_n", "needs as many values as airspeed_m_s, at least two"
            )
        if any(b <= a for a, b in itertools.pairwise(speeds)):
            raise thrust.fail("airspeed_m_s", "must be strictly ascending")
        if any(f <= 0.0 for f in forces):
            raise thrust.fail("max_thrust_at_n", "every value must be above 0 N")
        table = tuple(zip(speeds, forces, strict=True))
    if thrust.has("max_thrust_n"):
        thrust_max = thrust.number("max_thrust_n")
    elif table:
        thrust_max = _table_thrust(table, cruise)
    else:
        raise thrust.fail("max_thrust_n", "missing (or give airspeed_m_s and max_thrust_at_n)")

    params = AircraftParams(
        mass_kg=mass,
        wing_area_m2=area,
        span_m=span,
        CL0=cl0,
        CL_alpha_per_rad=cla,
        CL_max=cl_max,
        CL_min=cl_min,
        CD0=cd0,
        oswald_efficiency=oswald,
        thrust_max_n=thrust_max,
        air_density_kg_m3=rho,
        cruise_airspeed_m_s=cruise,
    )
    stall = params.stall_speed_m_s
    if v_min < stall:
        raise env.fail(
            "min_airspeed_m_s",
            f"{v_min:g} m/s is below the 1 g stall speed {stall:.1f} m/s "
            "(from mass, wing area and CL_max)",
        )
    level = trim(params, cruise)
    if level.alpha_saturated:
        raise aero.fail(
            "CL_max", f"level flight at cruise {cruise:g} m/s needs more lift than CL_max gives"
        )
    if level.thrust_saturated:
        drag_n = params.mass_kg * level.a_vx_m_s2  # negative: the shortfall
        raise thrust.fail(
            "max_thrust_n",
            f"{thrust_max:g} N cannot hold level flight at cruise {cruise:g} m/s "
            f"(the drag model needs {thrust_max - drag_n:.2f} N)",
        )

    px4 = top.section("px4")
    kind = px4.string("thrust_map", "linear")
    px4_map: LinearThrustMap | TableThrustMap
    if kind == "linear":
        for key in ("throttle", "thrust_n"):
            if px4.has(key):
                raise px4.fail(key, 'only for thrust_map = "table"')
        px4_map = LinearThrustMap(px4.number("max_thrust_n", thrust_max))
    elif kind == "table":
        if px4.has("max_thrust_n"):
            raise px4.fail("max_thrust_n", 'only for thrust_map = "linear"')
        throttles = px4.numbers("throttle")
        forces = px4.numbers("thrust_n")
        try:
            px4_map = TableThrustMap(throttles, forces)
        except ValueError as exc:
            raise px4.fail("thrust_n", str(exc)) from None
    else:
        raise px4.fail("thrust_map", f'{kind!r}: expected "linear" or "table"')

    inner = top.section("inner_loop", required=False)
    gains: dict[str, float] = {
        "airspeed_trim_m_s": cruise,
        "airspeed_min_m_s": v_min,
        "airspeed_max_m_s": v_max,
    }
    for key in _INNER:
        if inner.has(key):
            value = inner.number(key)
            if key in _POSITIVE_INNER and value <= 0.0:
                raise inner.fail(key, f"{value:g} must be above 0")
            if value < 0.0:
                raise inner.fail(key, f"{value:g} must not be negative")
            gains[key] = value
    if not gains["airspeed_min_m_s"] <= gains["airspeed_trim_m_s"] <= gains["airspeed_max_m_s"]:
        raise inner.fail(
            "airspeed_trim_m_s", "need airspeed_min_m_s <= airspeed_trim_m_s <= airspeed_max_m_s"
        )

    sim = top.section("jsbsim", required=False)
    model = sim.string("model", DEFAULT_AIRFRAME if name == DEFAULT_AIRFRAME else "")
    if not model:
        raise sim.fail("model", "missing: a built-in model name or the path of a JSBSim *.xml")
    try:
        resolve_jsbsim_model(model, source)
    except AirframeError as exc:
        raise AirframeError("jsbsim.model", exc.reason, source) from None

    return Airframe(
        name=name,
        aero=params,
        envelope=envelope,
        px4_thrust=px4_map,
        inner_loop=InnerLoopGains(**gains),
        chord_m=chord,
        thrust_table=table,
        jsbsim_model=model,
        description=description,
        source=source,
    )


def _table_thrust(table: tuple[tuple[float, float], ...], airspeed_m_s: float) -> float:
    """Piecewise-linear thrust of an (airspeed, thrust) table, ends held."""
    if airspeed_m_s <= table[0][0]:
        return table[0][1]
    for (x0, y0), (x1, y1) in itertools.pairwise(table):
        if airspeed_m_s <= x1:
            return y0 + (airspeed_m_s - x0) / (x1 - x0) * (y1 - y0)
    return table[-1][1]


def parse_airframe_text(text: str, source: str | None = None) -> Airframe:
    """An airframe from TOML text; AirframeError for a syntax error or a bad key."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise AirframeError("file", f"not valid TOML: {exc}", source) from None
    return parse_airframe(data, source)


# ------------------------------------------------------------------ built-ins and files


def _data_dir() -> Path:
    """The package's aircraft data (profiles and JSBSim models), as files on disk."""
    return Path(str(resources.files("gcs.aircraft").joinpath("data")))


def builtin_names() -> tuple[str, ...]:
    """Names of the built-in airframes (``gcs/aircraft/data/airframes/*.toml``)."""
    return tuple(sorted(p.stem for p in (_data_dir() / "airframes").glob("*.toml")))


def builtin_jsbsim_models() -> tuple[str, ...]:
    """Names of the JSBSim models shipped with the package."""
    root = _data_dir() / "jsbsim"
    return tuple(sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file()))


def resolve_jsbsim_model(model: str, source: str | None = None) -> JsbsimModel:
    """Where a profile's JSBSim model is: a built-in name, or a path to a JSBSim *.xml.

    A relative path is relative to the profile's folder. The XML must be a JSBSim
    ``fdm_config``; its engines are looked up in ``engine/`` or ``Engines/`` beside it,
    or in ``engine/`` at the root of JSBSim's own layout (``ROOT/aircraft/NAME/NAME.xml``
    with ``ROOT/engine``). Whether JSBSim really loads it is checked by the simulator
    (:func:`gcs.vehicle.jsbsim_vehicle.check_model`), which needs JSBSim itself.
    """
    builtin_root = _data_dir() / "jsbsim"
    if not model.endswith(".xml"):
        path = builtin_root / model / f"{model}.xml"
        if not _NAME_RE.match(model) or not path.is_file():
            known = ", ".join(builtin_jsbsim_models())
            raise AirframeError(
                "jsbsim.model",
                f"{model!r} is neither a built-in model ({known}) nor the path of a *.xml",
                source,
            )
        return JsbsimModel(model, path, path.parent / "engine", path.parent / "systems", True)
    path = Path(model).expanduser()
    if not path.is_absolute() and source is not None:
        path = Path(source).parent / path
    if not path.is_file():
        raise AirframeError("jsbsim.model", f"JSBSim file {str(path)!r} does not exist", source)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise AirframeError(
            "jsbsim.model", f"{path.name} is not readable XML: {exc}", source
        ) from None
    if root.tag != "fdm_config":
        raise AirframeError(
            "jsbsim.model",
            f"{path.name} is not a JSBSim aircraft (root <{root.tag}>, expected <fdm_config>)",
            source,
        )
    folder = path.parent
    candidates = (folder / "engine", folder / "Engines", folder.parent.parent / "engine")
    engine_dir = next((d for d in candidates if d.is_dir()), None)
    needs_engine = root.find("propulsion/engine") is not None
    if engine_dir is None:
        if needs_engine:
            raise AirframeError(
                "jsbsim.model",
                f"{path.name} has engines but no engine/ or Engines/ folder beside it",
                source,
            )
        engine_dir = folder / "engine"
    systems = next(
        (d for d in (folder / "systems", folder / "Systems", folder.parent.parent / "systems")
         if d.is_dir()),
        folder / "systems",
    )  # fmt: skip
    return JsbsimModel(path.stem, path.resolve(), engine_dir.resolve(), systems.resolve(), False)


def load_airframe(name_or_path: str | Path, search_dirs: tuple[Path, ...] = ()) -> Airframe:
    """A built-in airframe by name, one saved in ``search_dirs`` by name, or a TOML file.

    ``name_or_path`` ending in ``.toml`` (or containing a path separator) is a file;
    otherwise a name: the built-ins first (their names are reserved: a saved profile
    never shadows one), then the data directories. A file that takes a built-in's name is
    refused unless it is that built-in's profile.
    """
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or "\\" in text:
        path = Path(text).expanduser()
        try:
            body = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise AirframeError("file", f"{text} does not exist") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise AirframeError("file", f"cannot read {text}: {exc}") from None
        airframe = parse_airframe_text(body, str(path))
        if airframe.name in builtin_names() and dumps_airframe(airframe) != dumps_airframe(
            load_airframe(airframe.name)
        ):
            # A copy of a built-in, changed: flown under the built-in's name, its flights,
            # reports and campaign rows would be taken for the built-in's.
            raise AirframeError(
                "name",
                f"{airframe.name!r} is a built-in airframe's name, and this profile differs "
                "from it: give it a name of its own",
                str(path),
            )
        return airframe
    for folder in (_data_dir() / "airframes", *search_dirs):
        path = Path(folder) / f"{text}.toml"
        if path.is_file():
            return parse_airframe_text(path.read_text(encoding="utf-8"), str(path))
    known = ", ".join(builtin_names())
    raise AirframeError(
        "name", f"no airframe named {text!r} (built-in: {known}; or give a *.toml path)"
    )


def airframe_document(airframe: Airframe) -> dict[str, Any]:
    """The TOML document of an airframe (what :func:`parse_airframe` reads back)."""
    a = airframe.aero
    doc: dict[str, Any] = {"name": airframe.name}
    if airframe.description:
        doc["description"] = airframe.description
    doc["geometry"] = {
        "mass_kg": a.mass_kg,
        "wing_area_m2": a.wing_area_m2,
        "span_m": a.span_m,
        "chord_m": airframe.chord_m,
    }
    doc["aero"] = {
        "CL0": a.CL0,
        "CL_alpha_per_rad": a.CL_alpha_per_rad,
        "CL_max": a.CL_max,
        "CL_min": a.CL_min,
        "CD0": a.CD0,
        "oswald_efficiency": a.oswald_efficiency,
        "air_density_kg_m3": a.air_density_kg_m3,
    }
    thrust: dict[str, Any] = {"max_thrust_n": a.thrust_max_n}
    if airframe.thrust_table:
        thrust["airspeed_m_s"] = [v for v, _ in airframe.thrust_table]
        thrust["max_thrust_at_n"] = [t for _, t in airframe.thrust_table]
    doc["thrust"] = thrust
    m = airframe.px4_thrust
    if isinstance(m, TableThrustMap):
        doc["px4"] = {
            "thrust_map": "table",
            "throttle": list(m.throttle),
            "thrust_n": list(m.thrust_n),
        }
    else:
        doc["px4"] = {"thrust_map": "linear", "max_thrust_n": m.max_thrust_n}
    doc["envelope"] = dataclasses.asdict(airframe.envelope)
    doc["inner_loop"] = dataclasses.asdict(airframe.inner_loop)
    model = airframe.jsbsim_model
    if model.endswith(".xml") and not Path(model).is_absolute() and airframe.source:
        # Written elsewhere, a path relative to the profile it came from would break.
        model = str((Path(airframe.source).parent / model).resolve())
    doc["jsbsim"] = {"model": model}
    return doc


def dumps_airframe(airframe: Airframe) -> str:
    """The airframe as TOML text; :func:`parse_airframe_text` gives it back unchanged."""
    return tomli_w.dumps(airframe_document(airframe))


def dump_airframe(airframe: Airframe, path: str | Path) -> Path:
    """Write the airframe's TOML to ``path`` (written whole, then renamed into place)."""
    target = Path(path)
    tmp = target.with_name(f".{target.name}.tmp")
    tmp.write_text(dumps_airframe(airframe), encoding="utf-8")
    tmp.replace(target)
    return target
