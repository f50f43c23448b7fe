"""Vehicle kinds by name: what ``--vehicle``, the server's vehicle switch and the page offer.

Each kind of vehicle is one :class:`VehicleKind` in :data:`KINDS`. The command line's
``--vehicle`` help and choices, the server's backends route (``GET
/api/vehicle/backends``), its connect request's validation, its choice of keeping a link
open between flights, and the page's vehicle list are all read from here: a new kind is
one entry in :data:`KINDS` and its factory, in this module.

A *spec* names a kind and, for a kind that needs one, its connection string after a
colon: ``jsbsim``, ``pointmass``, ``mavlink:udpin:0.0.0.0:14540``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal, get_args

from gcs.aircraft.airframe import Airframe
from gcs.core.vehicle import Vehicle
from gcs.core.wind import Wind
from gcs.mission import Home

__all__ = [
    "BY_NAME",
    "DEFAULT_SPEC",
    "KINDS",
    "TURBULENCE_LEVELS",
    "TurbulenceLevel",
    "VehicleKind",
    "VehicleOptions",
    "kind_of",
    "make_vehicle",
    "parse_spec",
    "spec_forms",
    "spec_help",
    "split_spec",
]

#: MIL-F-8785C intensities above ground (docs/controller.md gives each in m/s of gust).
TurbulenceLevel = Literal["none", "light", "moderate", "severe"]
TURBULENCE_LEVELS: tuple[str, ...] = get_args(TurbulenceLevel)


@dataclass(frozen=True)
class VehicleOptions:
    """What a vehicle is built with besides its connection.

    ``home`` is the origin of the world frame (local ENU, DESIGN 2); None lets a vehicle
    over a link take its own home (the server's status link does), and is refused by a
    simulator, which has no home of its own. ``airframe`` is the aircraft flown (the
    simulators' model and gains, a real aircraft's thrust mapping); None: the Bixler-3.
    """

    home: Home | None
    wind: Wind = field(default_factory=lambda: Wind(0.0, 0.0))
    turbulence: str = "none"
    seed: int = 0
    sensor_noise: bool = False
    airframe: Airframe | None = None


#: Builds a vehicle of a kind, not yet connected: (connection or None, options) -> vehicle.
VehicleFactory = Callable[[str | None, VehicleOptions], Vehicle]


@dataclass(frozen=True)
class VehicleKind:
    """One kind of vehicle, as the command line, the server and the page present it.

    ``simulated``: flown in this process, a fresh aircraft per flight; otherwise a real
    (or SITL) aircraft over a link, which the server keeps open between flights and
    which needs the operator's confirmation to move. ``needs_connection``: its spec is
    ``NAME:CONNECTION``; ``example`` is a connection to show, and ``check_connection``
    raises ValueError with the reason for a connection string it cannot use.
    """

    name: str
    label: str
    description: str
    simulated: bool
    needs_connection: bool
    factory: VehicleFactory
    example: str | None = None
    check_connection: Callable[[str], object] | None = None

    @property
    def form(self) -> str:
        """How a spec of this kind is written: ``jsbsim``, ``mavlink:CONNECTION``."""
        return f"{self.name}:CONNECTION" if self.needs_connection else self.name

    def spec(self, connection: str | None = None) -> str:
        """The spec of this kind with ``connection``; ValueError if it is wrong for it."""
        if not self.needs_connection:
            if connection:
                raise ValueError(f"the {self.label} takes no connection string")
            return self.name
        if not connection:
            raise ValueError(
                f"a {self.label} needs a connection string, e.g. {self.example or 'CONNECTION'}"
            )
        if self.check_connection is not None:
            self.check_connection(connection)  # raises ValueError with the reason
        return f"{self.name}:{connection}"


# ---------------------------------------------------------------------------- factories
# Each imports its vehicle when called: naming the kinds must not load JSBSim or MAVLink.


def _jsbsim(connection: str | None, options: VehicleOptions) -> Vehicle:
    from gcs.vehicle.jsbsim_vehicle import JsbsimVehicle, SensorNoise

    if options.home is None:
        raise ValueError("the JSBSim aircraft needs a home for its world frame")
    home = options.home
    return JsbsimVehicle(
        (home.latitude_deg, home.longitude_deg, home.altitude_amsl_m),
        wind_speed_m_s=options.wind.speed_m_s,
        wind_from_deg=options.wind.from_deg,
        turbulence=options.turbulence,  # type: ignore[arg-type]
        sensor_noise=SensorNoise() if options.sensor_noise else None,
        seed=options.seed,
        airframe=options.airframe,
    )


def _pointmass(connection: str | None, options: VehicleOptions) -> Vehicle:
    from gcs.vehicle.pointmass import PointMassParams, PointMassVehicle

    if options.turbulence != "none":
        raise ValueError("the point-mass vehicle has no turbulence model; use --vehicle jsbsim")
    params = PointMassParams() if options.airframe is None else PointMassParams.of(options.airframe)
    return PointMassVehicle(
        params,
        wind_enu_m_s=options.wind.enu_m_s,
        home_latitude_deg=None if options.home is None else options.home.latitude_deg,
    )


def _mavlink(connection: str | None, options: VehicleOptions) -> Vehicle:
    from gcs.vehicle.px4 import MavlinkVehicle

    if connection is None:
        raise ValueError("a MAVLink vehicle needs a connection string")
    if options.airframe is None:
        return MavlinkVehicle(connection, home=options.home)
    return MavlinkVehicle(
        connection,
        home=options.home,
        thrust_map=options.airframe.thrust_map,
        trim_thrust_n=options.airframe.trim_thrust_n,
    )


def _check_mavlink(connection: str) -> object:
    from gcs.mavlink import parse_connection

    return parse_connection(connection)  # ConnectionStringError is a ValueError


#: Every kind of vehicle, in the order the command line and the page list them.
KINDS: tuple[VehicleKind, ...] = (
    VehicleKind(
        name="jsbsim",
        label="JSBSim simulator",
        description="JSBSim Bixler-3-class aircraft with a PX4-like inner loop",
        simulated=True,
        needs_connection=False,
        factory=_jsbsim,
    ),
    VehicleKind(
        name="pointmass",
        label="Point-mass simulator",
        description="coordinated-flight point mass (fast, for planning and tests)",
        simulated=True,
        needs_connection=False,
        factory=_pointmass,
    ),
    VehicleKind(
        name="mavlink",
        label="MAVLink vehicle (PX4)",
        description="PX4 over MAVLink (real aircraft or SITL)",
        simulated=False,
        needs_connection=True,
        factory=_mavlink,
        example="udpin:0.0.0.0:14540",
        check_connection=_check_mavlink,
    ),
)

BY_NAME: Mapping[str, VehicleKind] = MappingProxyType({k.name: k for k in KINDS})

#: The vehicle `gcs fly` flies and a fresh server offers when none is named.
DEFAULT_SPEC = "jsbsim"


def _or_list(words: list[str]) -> str:
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} or {words[-1]}"


def spec_forms() -> str:
    """The specs accepted, for help and error texts: ``jsbsim, pointmass or mavlink:CONNECTION``."""
    return _or_list([k.form for k in KINDS])


def spec_help(default: str = DEFAULT_SPEC) -> str:
    """The command line's ``--vehicle`` help: the forms, the default, an example of each
    kind that needs a connection."""
    examples = [f"{k.name}:{k.example}" for k in KINDS if k.example]
    return f"{spec_forms()} (default {default})" + (
        f", e.g. {', '.join(examples)}" if examples else ""
    )


def parse_spec(backend: str, connection: str | None = None) -> str:
    """The spec of kind ``backend`` with ``connection``, or ValueError saying what is wrong."""
    kind = BY_NAME.get(backend)
    if kind is None:
        raise ValueError(f"unknown backend {backend!r}: {_or_list(list(BY_NAME))}")
    return kind.spec(connection)


def split_spec(spec: str) -> tuple[VehicleKind, str | None]:
    """A spec's kind and connection string; ValueError for a spec no kind accepts."""
    name, _, connection = spec.partition(":")
    kind = BY_NAME.get(name)
    if kind is None:
        raise ValueError(f"vehicle {spec!r}: expected {spec_forms()}")
    try:
        kind.spec(connection or None)
    except ValueError as exc:
        raise ValueError(f"vehicle {spec!r}: {exc}") from None
    return kind, connection or None


def kind_of(spec: str) -> VehicleKind:
    """The kind a valid spec names (ValueError otherwise)."""
    return split_spec(spec)[0]


def make_vehicle(
    spec: str,
    home: Home | None,
    wind: Wind | None = None,
    turbulence: str = "none",
    seed: int = 0,
    sensor_noise: bool = False,
    airframe: Airframe | None = None,
) -> Vehicle:
    """The vehicle a spec names (e.g. ``mavlink:udpin:0.0.0.0:14540``), not yet connected.

    ``home`` is the origin of its world frame; None only for a vehicle over a link, which
    then takes its own. Raises ValueError with a one-line reason for a spec or option it
    does not accept. ``airframe`` is the aircraft flown (None: the Bixler-3).
    """
    if turbulence not in TURBULENCE_LEVELS:
        raise ValueError(
            f"turbulence {turbulence!r}: expected one of {', '.join(TURBULENCE_LEVELS)}"
        )
    kind, connection = split_spec(spec)
    options = VehicleOptions(
        home=home,
        wind=wind or Wind(0.0, 0.0),
        turbulence=turbulence,
        seed=seed,
        sensor_noise=sensor_noise,
        airframe=airframe,
    )
    return kind.factory(connection, options)
