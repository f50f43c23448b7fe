"""`/api/flights`: start, pause, resume, abort; past flights, their logs and plots."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query, Request, Response, status
from fastapi.responses import FileResponse, JSONResponse

from gcs.aircraft.airframe import AirframeError
from gcs.flight.config import laps_refusal
from gcs.flight.log import read_paths
from gcs.mission import dumps_json, loads_json
from gcs.mission.export import Path3D
from gcs.planner.airframe import check_mission
from gcs.planner.join import join_refusal
from gcs.vehicle.ground import ground_problem, path_ground_problem
from gcs.vehicle.trim_check import flight_problem

from ..dependencies import FlightsDep, ServicesDep, StoreDep
from ..errors import REFUSALS, problem, problem_response
from ..models import (
    Confirm,
    ErrorResponse,
    FlightFileOut,
    FlightIdPath,
    FlightOut,
    FlightStart,
    ProblemResponse,
    RevisionDetail,
)
from ..storage import FlightFile, FlightRecord, NotFoundError, Store
from ..workers import FlightManager, FlightRequest, VehicleRefusedError
from .airframes import airframe_dir, airframe_named
from .missions import GEO_FORMATS, geo_text, revision_detail

router = APIRouter(prefix="/api/flights", tags=["flights"], responses=REFUSALS)

_BUSY: dict[int | str, dict[str, Any]] = {
    409: {"model": ErrorResponse, "description": "Another flight, or not in the air"}
}
_422: dict[int | str, dict[str, Any]] = {
    422: {"model": ProblemResponse, "description": "The field and the reason"}
}


def flight_out(record: FlightRecord, flights: FlightManager) -> FlightOut:
    """The record as the API shows it, with its progress if it is the one in the air."""
    out = FlightOut.model_validate(record, from_attributes=True)
    active = flights.active
    if active is not None and active.id == record.id:
        out = out.model_copy(update={"live": active.live()})
    return out


@router.post(
    "",
    response_model=FlightOut,
    status_code=status.HTTP_201_CREATED,
    responses={**_BUSY, **_422},
    summary="Start a mission on the connected vehicle",
)
async def start_flight(
    body: FlightStart, http: Request, store: StoreDep, services: ServicesDep
) -> FlightOut | JSONResponse:
    """The flight starts in the background (state ``starting``, then ``flying``)."""
    flights = services.flights
    record = await asyncio.to_thread(store.get_mission, body.mission_id)
    revision = body.revision or record.revision
    document = (
        record.document
        if revision == record.revision
        else (await asyncio.to_thread(store.get_revision, body.mission_id, revision)).document
    )
    mission = await asyncio.to_thread(loads_json, document)
    # The aircraft flown: the start's, else the mission's, else the server's default;
    # refused now if unknown or if the mission asks more than it can.
    name = body.aircraft or mission.settings.airframe or services.config.aircraft
    try:
        airframe = airframe_named(name, airframe_dir(services))
    except (NotFoundError, AirframeError) as exc:
        why = f"no airframe named {name!r}" if isinstance(exc, NotFoundError) else str(exc)
        field = "aircraft"
        if not body.aircraft and mission.settings.airframe:
            field, why = "settings.airframe", f"the mission's airframe: {why}"
        return problem_response([problem(None, field, why)])
    mission = check_mission(mission, airframe)
    if (refusal := laps_refusal(mission, body.laps)) is not None:
        return problem_response([problem(None, "laps", refusal)])
    if flights.vehicles.simulated and (below := ground_problem(mission)) is not None:
        return problem_response([problem(below.item, below.field, below.reason, below.kind)])
    spec = flights.vehicles.spec
    if spec is not None:
        # The controller's envelope, and JSBSim's trim of a simulated aircraft (tens of
        # ms), off the event loop.
        unflyable = await asyncio.to_thread(flight_problem, spec, mission, airframe)
        if unflyable is not None:
            return problem_response(
                [problem(unflyable.item, unflyable.field, unflyable.reason, unflyable.kind)]
            )
    # Planned now, in a worker process with a deadline (about 20 ms for the paper's
    # mission): an unflyable mission is a 422 now, not a failed flight, and no plan is
    # ever made in the server's own process, where it would starve a flight in the air.
    # The mission as checked against the airframe (its limits applied) is what is planned.
    plan = await services.previews.plan(dumps_json(mission), is_gone=http.is_disconnected)
    if (
        flights.vehicles.simulated
        and (low := await asyncio.to_thread(path_ground_problem, plan)) is not None
    ):
        return problem_response([problem(low.item, low.field, low.reason, low.kind)])
    # A vehicle on a link too far from the mission (a wrong home, a simulator at its
    # default position) is refused now, before anything is flown: 409 with the reason.
    p_enu_m = await asyncio.to_thread(flights.vehicles.position_in, mission.home)
    if p_enu_m is not None:
        reason = join_refusal(mission, plan.reference(), p_enu_m)
        if reason is not None:
            raise VehicleRefusedError(f"refused: {reason}")
    request = FlightRequest(
        mission=plan.mission,
        plan=plan,
        mission_id=body.mission_id,
        mission_revision=revision,
        speed=body.speed,
        laps=body.laps,
        duration_s=body.duration_s,
        controller_mode=body.controller_mode,
        wind_speed_m_s=body.wind.speed_m_s if body.wind else 0.0,
        wind_from_deg=body.wind.from_deg if body.wind else 0.0,
        turbulence=body.turbulence,
        seed=body.seed,
        airframe=airframe,
    )
    started = await asyncio.to_thread(flights.start, request, body.confirm)
    return flight_out(started, flights)


@router.get("", response_model=list[FlightOut], summary="Flights, with their metrics")
def list_flights(store: StoreDep, flights: FlightsDep) -> list[FlightOut]:
    return [flight_out(r, flights) for r in store.list_flights()]


@router.get("/current", response_model=FlightOut | None, summary="The flight in the air")
def current_flight(store: StoreDep, flights: FlightsDep) -> FlightOut | None:
    active = flights.active
    return None if active is None else flight_out(store.get_flight(active.id), flights)


@router.get("/{flight_id}", response_model=FlightOut, summary="One flight")
def get_flight(flight_id: FlightIdPath, store: StoreDep, flights: FlightsDep) -> FlightOut:
    return flight_out(store.get_flight(flight_id), flights)


@router.post(
    "/{flight_id}/pause", response_model=FlightOut, responses=_BUSY, summary="Loiter where it is"
)
def pause_flight(flight_id: FlightIdPath, flights: FlightsDep) -> FlightOut:
    return flight_out(flights.pause(flight_id), flights)


@router.post(
    "/{flight_id}/resume",
    response_model=FlightOut,
    responses={**_BUSY, **_422},
    summary="Rejoin the mission (a real vehicle needs confirm: true)",
)
def resume_flight(
    flight_id: FlightIdPath, flights: FlightsDep, body: Annotated[Confirm | None, Body()] = None
) -> FlightOut:
    return flight_out(flights.resume(flight_id, bool(body and body.confirm)), flights)


@router.post(
    "/{flight_id}/abort",
    response_model=FlightOut,
    responses=_BUSY,
    summary="Abort: loiter where it is, end the flight",
)
def abort_flight(flight_id: FlightIdPath, flights: FlightsDep) -> FlightOut:
    return flight_out(flights.abort(flight_id), flights)


@router.get(
    "/{flight_id}/mission", response_model=RevisionDetail, summary="The mission as it was flown"
)
def flight_mission(flight_id: FlightIdPath, store: StoreDep) -> dict[str, Any]:
    record = store.get_flight(flight_id)
    if record.mission_id is None or record.mission_revision is None:
        raise NotFoundError(f"mission of flight {flight_id}")
    return revision_detail(store.get_revision(record.mission_id, record.mission_revision))


_LOG_MEDIA = {
    "ticks": "text/csv",
    "replans": "text/csv",
    "events": "text/csv",
    "tlog": "application/octet-stream",
    "meta": "application/json",
}


@router.get(
    "/{flight_id}/log",
    response_class=FileResponse,
    responses={
        200: {
            "content": {"text/csv": {}, "application/octet-stream": {}, "application/json": {}},
            "description": "The CSV log, the MAVLink .tlog or the log's metadata",
        }
    },
    summary="Download the flight log (CSV) or a file beside it",
)
def flight_log(
    flight_id: FlightIdPath,
    store: StoreDep,
    kind: Annotated[
        Literal["ticks", "replans", "events", "tlog", "meta"],
        Query(description="100 Hz ticks, replans, vehicle events, the .tlog, the metadata"),
    ] = "ticks",
) -> FileResponse:
    """Readable while the flight is in the air (rows are written every half second)."""
    record = store.get_flight(flight_id)
    entry = record.file("log" if kind == "ticks" else kind)
    return _file(store, entry, f"flight {flight_id} {kind} log", _LOG_MEDIA[kind])


@router.get(
    "/{flight_id}/export",
    summary="The flight as a map: GeoJSON or KML of the mission, the reference and the track",
    responses={
        200: {"content": {"application/geo+json": {}, "application/vnd.google-earth.kml+xml": {}}}
    },
)
def export_flight(
    flight_id: FlightIdPath,
    store: StoreDep,
    format: Literal["geojson", "kml"] = "geojson",
) -> Response:
    """The mission as it was flown, the reference the flight flew (replans included) and
    the flown track, from its log (so far, for a flight in the air)."""
    record = store.get_flight(flight_id)
    if record.mission_id is None or record.mission_revision is None:
        raise NotFoundError(f"mission of flight {flight_id}")
    mission = loads_json(store.get_revision(record.mission_id, record.mission_revision).document)
    paths = []
    entry = record.file("log")
    if entry is not None and store.resolve(entry.path).is_file():
        reference, flown = read_paths(store.resolve(entry.path))
        paths = [
            Path3D(f"flight {flight_id} reference", "planned", reference),
            Path3D(f"flight {flight_id} track", "flown", flown),
        ]
    suffix, media_type = GEO_FORMATS[format]
    return Response(
        geo_text(format, mission, paths),
        media_type=media_type,
        headers={"Content-Disposition": f'attachment; filename="flight-{flight_id}{suffix}"'},
    )


@router.get("/{flight_id}/plots", response_model=list[FlightFileOut], summary="Report plots")
def flight_plots(flight_id: FlightIdPath, store: StoreDep) -> list[FlightFileOut]:
    record = store.get_flight(flight_id)
    return [FlightFileOut.model_validate(f) for f in record.files if f.kind == "plot"]


@router.get(
    "/{flight_id}/plots/{name}",
    response_class=FileResponse,
    responses={200: {"content": {"image/png": {}}, "description": "A PNG figure"}},
    summary="One report plot (PNG)",
)
def flight_plot(flight_id: FlightIdPath, name: str, store: StoreDep) -> FileResponse:
    entry = store.get_flight(flight_id).file("plot", name)
    return _file(store, entry, f"plot {name!r} of flight {flight_id}", "image/png")


def _file(store: Store, entry: FlightFile | None, what: str, media_type: str) -> FileResponse:
    if entry is None:
        raise NotFoundError(what)
    path = store.resolve(entry.path)
    if not path.is_file():
        raise NotFoundError(what)
    return FileResponse(path, media_type=media_type, filename=path.name)
