"""Pydantic models of the HTTP edge (the domain itself uses frozen dataclasses).

A mission travels as the project's mission JSON (``gcs-mission``, see
:mod:`gcs.mission.formats.native`) without the ``format``/``version`` keys: field names
and units are the model's. Types are checked here; whether a mission can be flown is
checked by :func:`gcs.mission.validate`, and both kinds of failure come back as the same
422 body (:class:`ProblemResponse`).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import Path, Query
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    model_validator,
)
from pydantic_core import PydanticCustomError

from gcs.mission import MAX_ITEMS, MissionSettings
from gcs.mission.validate import LIMITS
from gcs.vehicle import registry

from .messages import FlightLive
from .storage import FlightBase, FlightFile

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

#: Largest id or revision accepted (what JavaScript's numbers hold exactly).
MAX_ID = 2**53 - 1
RowId = Annotated[int, Field(ge=1, le=MAX_ID)]
MissionIdPath = Annotated[int, Path(ge=1, le=MAX_ID, description="mission id")]
FlightIdPath = Annotated[int, Path(ge=1, le=MAX_ID, description="flight id")]
RevisionPath = Annotated[int, Path(ge=1, le=MAX_ID, description="revision number")]
RevisionQuery = Annotated[int | None, Query(ge=1, le=MAX_ID)]
#: A preview's sample step. Query numbers are parsed by pydantic, which takes "nan" and
#: "inf": NaN fails every comparison and was refused as "less than or equal to 5". The
#: bodies' models refuse them (``allow_inf_nan=False``); a float query says so too.
SampleStepQuery = Annotated[
    float, Query(ge=0.02, le=5.0, allow_inf_nan=False, description="sample step (s)")
]

Latitude = Annotated[float, Field(ge=-90.0, le=90.0, description="deg, WGS-84")]
Longitude = Annotated[float, Field(ge=-180.0, le=180.0, description="deg, WGS-84")]
AltitudeFrameName = Literal["relative", "amsl"]
# Edge bounds: absurd beyond doubt (the validator gives the real limits and reasons);
# without them a 1e16 m altitude reached the planner, which then tried to sample it.
AltitudeM = Annotated[float, Field(ge=-1.0e5, le=1.0e5, description="m")]
DistanceM = Annotated[float, Field(ge=-1.0e6, le=1.0e6, description="m")]


class HomeModel(BaseModel):
    """Origin of the mission's world frame (local ENU) and datum of relative altitudes."""

    model_config = _STRICT
    latitude_deg: Latitude
    longitude_deg: Longitude
    altitude_amsl_m: AltitudeM


class WaypointModel(BaseModel):
    """A pass-through point of a Bernstein leg (NAV_WAYPOINT)."""

    model_config = _STRICT
    kind: Literal["waypoint"]
    latitude_deg: Latitude
    longitude_deg: Longitude
    altitude_m: AltitudeM
    altitude_frame: AltitudeFrameName = "relative"
    hold_s: Annotated[float, Field(ge=-1.0e7, le=LIMITS.max_hold_s, description="s")] = 0.0
    acceptance_radius_m: DistanceM = 0.0


class LoiterModel(BaseModel):
    """A circle (NAV_LOITER_*); ``clockwise`` seen from above."""

    model_config = _STRICT
    kind: Literal["loiter"]
    latitude_deg: Latitude
    longitude_deg: Longitude
    altitude_m: AltitudeM
    radius_m: DistanceM
    clockwise: bool = True
    exit: Literal["turns", "time", "unlimited", "altitude"] = "turns"
    turns: Annotated[float, Field(ge=-1.0e6, le=LIMITS.max_loiter_turns)] = 1.0
    time_s: Annotated[float, Field(ge=-1.0e7, le=LIMITS.max_loiter_time_s, description="s")] = 0.0
    altitude_frame: AltitudeFrameName = "relative"
    heading_required: bool = False


ItemModel = Annotated[WaypointModel | LoiterModel, Field(discriminator="kind")]


#: The one source of the settings' defaults; the schema and ``GET /api/server`` show them.
_DEFAULTS = MissionSettings()


class SettingsModel(BaseModel):
    """How the mission is planned and flown (see :class:`gcs.mission.MissionSettings`)."""

    model_config = _STRICT
    cruise_airspeed_m_s: float = Field(default=_DEFAULTS.cruise_airspeed_m_s, description="m/s")
    bank_limit_deg: float = Field(default=_DEFAULTS.bank_limit_deg, description="deg")
    kappa_max: float = Field(
        default=_DEFAULTS.kappa_max, description="1/m, bound on |horizontal curvature|"
    )
    degree: int = Field(default=_DEFAULTS.degree, description="Bernstein degree per segment")
    replan_rate_hz: float = Field(default=_DEFAULTS.replan_rate_hz, description="Hz")
    loop_to: int | None = Field(
        default=_DEFAULTS.loop_to, description="item flown after the last one; null: no loop"
    )
    loop_repeat: int = Field(default=_DEFAULTS.loop_repeat, description="-1: forever")
    max_climb_deg: float = Field(
        default=_DEFAULTS.max_climb_deg, description="deg, steepest flight-path angle up"
    )
    max_descent_deg: float = Field(
        default=_DEFAULTS.max_descent_deg, description="deg, steepest flight-path angle down"
    )
    max_join_distance_m: float = Field(
        default=_DEFAULTS.max_join_distance_m,
        description="m, farthest a vehicle may be from the mission when a flight starts",
    )
    plan_wind_m_s: float = Field(
        default=_DEFAULTS.plan_wind_m_s,
        description="m/s, the strongest steady wind the turns are planned for: the bank "
        "limit holds at cruise + this over the ground (0: still air); left out when 0",
        exclude_if=lambda v: v == 0.0,
    )
    # Left out of what is served when there is none, as ``kept`` is: a mission from
    # before missions named an airframe is served as it was.
    airframe: Annotated[str, Field(max_length=64)] | None = Field(
        default=_DEFAULTS.airframe,
        description="the airframe the mission is for (GET /api/airframes); it plans with "
        "that airframe's limits and a flight flies it unless the start names another; "
        "left out or null: the server's default airframe",
        exclude_if=lambda v: v is None,
    )


class KeptItemModel(BaseModel):
    """An item of the mission's file this planner does not fly, kept for export."""

    model_config = _STRICT
    before: Annotated[
        int, Field(ge=0, le=MAX_ITEMS, description="index of the flown item after it")
    ]
    command: Annotated[int, Field(ge=0, le=65535, description="MAVLink command (0: ComplexItem)")]
    label: Annotated[str, Field(max_length=200)]
    raw: dict[str, Any] = Field(description="the .plan item object, as read")


class KeptModel(BaseModel):
    """What the mission's file held besides the flown items (gcs.mission.Kept)."""

    model_config = _STRICT
    items: Annotated[list[KeptItemModel], Field(max_length=MAX_ITEMS)] = Field(default_factory=list)
    geofence: dict[str, Any] | None = Field(None, description="the .plan's geoFence object")
    rally_points: dict[str, Any] | None = Field(None, description="the .plan's rallyPoints object")


class MissionBody(BaseModel):
    """A mission as the editor sends it.

    ``kept``: what the file held that the planner does not fly (take-off, land, RTL,
    speed changes, geofence, rally points). Left out of a PUT, the mission keeps the
    ``kept`` of the revision it replaces; ``null`` clears it.
    """

    model_config = _STRICT
    name: Annotated[str, Field(min_length=1, max_length=200)]
    home: HomeModel
    settings: SettingsModel = Field(default_factory=SettingsModel)
    items: Annotated[list[ItemModel], Field(max_length=MAX_ITEMS)]
    # Left out of what is served when there is none: a client that sends back what it
    # got then sends what it would have sent without this field.
    kept: KeptModel | None = Field(None, exclude_if=lambda v: v is None)


class Problem(BaseModel):
    """One thing wrong with a request: ``item`` is the 0-based mission item, if any."""

    item: int | None
    field: str
    reason: str
    kind: str | None = None


class ProblemResponse(BaseModel):
    """Body of every 422: ``detail`` is one line, ``problems`` lists each problem."""

    detail: str
    problems: list[Problem]


class ErrorResponse(BaseModel):
    """Body of 401, 403, 404, 409 and other refusals."""

    detail: str


class MissionSummary(BaseModel):
    id: int
    name: str
    revision: int
    created_at: str
    updated_at: str
    items: int
    waypoints: int
    loiters: int
    loops: bool
    source: str = Field(
        default="",
        description="where the latest revision came from: api, import:<file>, "
        "example:<file> (an example the server loaded, unchanged)",
    )


class MissionOut(MissionSummary):
    mission: MissionBody


class DraftOut(BaseModel):
    """A mission file as it was read, to fix in the editor: nothing is stored."""

    mission: dict[str, Any] = Field(
        description="the mission as the file has it (the API's mission body, not checked "
        "against its bounds: the problems say what to change)"
    )
    problems: list[Problem] = Field(
        description="what keeps it from being flown; empty: import stores it as it is"
    )


class RevisionOut(BaseModel):
    revision: int
    created_at: str
    source: str = Field(description="api, import:<file>, example:<file>")
    name: str


class RevisionDetail(RevisionOut):
    mission: MissionBody


class PreviewOut(BaseModel):
    """The planned mission: per-leg report, reference samples (ENU) and violations."""

    report: dict[str, Any]
    samples: dict[str, Any] | None
    violations: list[dict[str, Any]]
    plan_ms: float


class BackendOut(BaseModel):
    """A kind of vehicle (:class:`gcs.vehicle.registry.VehicleKind`)."""

    id: str = Field(description="its name: the backend of a connect request")
    label: str = Field(description="what the operator is shown")
    simulated: bool
    description: str
    needs_connection: bool = False
    example: str | None = Field(None, description="a connection string, if it needs one")


def _known_backend(name: str) -> str:
    if name not in registry.BY_NAME:
        # The error an enum (Literal) gives, so the 422 is the one it always was.
        names = [repr(k) for k in registry.BY_NAME]
        expected = names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
        raise PydanticCustomError(
            "literal_error", "Input should be {expected}", {"expected": expected}
        )
    return name


#: A kind's name, checked against the registry; the schema lists the names as an enum.
BackendName = Annotated[
    str,
    AfterValidator(_known_backend),
    Field(json_schema_extra={"enum": list(registry.BY_NAME)}),
]


class ConnectRequest(BaseModel):
    """``backend`` a kind of vehicle; ``connection`` for a kind that needs one."""

    model_config = ConfigDict(extra="forbid")
    backend: BackendName
    connection: Annotated[str | None, Field(max_length=200)] = Field(
        None, description="connection string, e.g. udpin:0.0.0.0:14540 for mavlink"
    )


class LinkOut(BaseModel):
    connected: bool
    last_heartbeat_age_s: float | None
    messages_per_s: float | None
    loss_fraction: float | None


class VehicleStateOut(BaseModel):
    t_s: float
    p_enu_m: list[float]
    v_enu_m_s: list[float]
    latitude_deg: float | None
    longitude_deg: float | None
    altitude_amsl_m: float | None
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    airspeed_m_s: float
    wind_enu_m_s: list[float]
    throttle: float
    mode: str
    armed: bool
    battery_fraction: float | None


class FailsafeOut(BaseModel):
    """What the vehicle does when this ground station stops (PX4's parameters, read at
    connect); the real-aircraft confirmation shows it."""

    link_loss_action: str = Field(description="setpoints lost / no GCS: what PX4 then does")
    warnings: list[str] = Field(description="ways a lost link would not end in Hold")


class VehicleStatus(BaseModel):
    spec: str | None = Field(description=f"{registry.spec_forms()}, or null for none")
    backend: str | None
    simulated: bool | None
    connected: bool
    flying: bool
    error: str = ""
    link: LinkOut | None = None
    state: VehicleStateOut | None = None
    failsafe: FailsafeOut | None = Field(
        default=None, description="null: a simulator, or a vehicle that did not say"
    )


class WindIn(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    speed_m_s: Annotated[float, Field(ge=0.0, le=30.0)]
    from_deg: Annotated[float, Field(ge=0.0, le=360.0, description="direction it blows from")]


class FlightStart(BaseModel):
    """Start the mission on the connected vehicle.

    ``speed``: simulated time per real second (1 = real time, null = as fast as
    possible); a real vehicle always flies at 1. ``laps``/``duration_s`` end the flight
    (a mission without a loop ends in its final loiter). ``confirm`` must be true to
    move a real vehicle.
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    mission_id: RowId
    revision: RowId | None = Field(None, description="default: the latest")
    speed: Annotated[float | None, Field(gt=0.0, le=1000.0)] = 1.0
    laps: Annotated[int | None, Field(ge=1, le=1000)] = 1
    duration_s: Annotated[float | None, Field(gt=0.0, le=4 * 3600.0)] = None
    controller_mode: Literal["path", "time"] = "path"
    wind: WindIn | None = None
    turbulence: registry.TurbulenceLevel = "none"
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 0
    confirm: StrictBool = Field(
        False, description="true (the JSON boolean, nothing else) to move a real vehicle"
    )
    aircraft: Annotated[
        str | None,
        Field(
            pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$",
            description="the airframe flown (GET /api/airframes); default: the mission's "
            "(settings.airframe), else the server's",
        ),
    ] = None


class Confirm(BaseModel):
    """``confirm`` must be true to resume a real vehicle."""

    model_config = ConfigDict(extra="forbid")
    confirm: StrictBool = Field(
        False, description="true (the JSON boolean, nothing else) to resume a real vehicle"
    )


def flight_file_url(file: FlightFile) -> str:
    """Where the API serves a flight's file."""
    base = f"/api/flights/{file.flight_id}"
    if file.kind == "log":
        return f"{base}/log"
    if file.kind in LOG_KINDS:
        return f"{base}/log?kind={file.kind}"
    return f"{base}/plots/{file.name}"


#: A flight's files besides the tick log and the plots, served at ``/log?kind=KIND``.
LOG_KINDS = ("replans", "events", "tlog", "meta")


class FlightFileOut(BaseModel):
    """A file of a flight, validated from the stored :class:`FlightFile` (its URL added)."""

    kind: str
    name: str
    url: str

    @model_validator(mode="before")
    @classmethod
    def _from_file(cls, data: Any) -> Any:
        if isinstance(data, FlightFile):
            return {"kind": data.kind, "name": data.name, "url": flight_file_url(data)}
        return data


class FlightOut(FlightBase):
    """A flight over HTTP: validated from a :class:`FlightRecord`'s attributes."""

    files: list[FlightFileOut]
    live: FlightLive | None = Field(None, description="progress while in the air")


class TileSource(BaseModel):
    url: str
    attribution: str = ""


class NamedTileSource(BaseModel):
    """A tile source of the proxy: ``url`` is this server's template for it."""

    name: str
    url: str
    online: bool = Field(description="has an upstream (false: served from the cache only)")


class ServerInfo(BaseModel):
    version: str
    viser_version: str
    data_dir_schema_version: int
    token_required: bool
    scene_url: str | None
    telemetry_url: str
    tiles: TileSource | None = None
    tile_sources: list[NamedTileSource] = Field(
        default_factory=list,
        description="every source of the tile proxy (the default one too), by name",
    )
    settings_defaults: SettingsModel = Field(
        description="what a new mission starts with (gcs.mission.MissionSettings)"
    )
    gravity_m_s2: float = Field(description="standard gravity, for the page's bank/curvature")
