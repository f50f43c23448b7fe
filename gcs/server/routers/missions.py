"""`/api/missions`: create, read, update, delete, revisions, import/export, preview."""

from __future__ import annotations

import asyncio
import dataclasses
import json
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import APIRouter, Header, HTTPException, Query, Request, Response, status
from fastapi.concurrency import run_in_threadpool
from pydantic import ValidationError

from gcs.aircraft.airframe import AirframeError
from gcs.mission import (
    Mission,
    MissionError,
    dumps_json,
    dumps_mission,
    loads_draft,
    loads_json,
    loads_mission,
)
from gcs.mission.export import Path3D, geojson, kml
from gcs.mission.formats.native import FORMAT_NAME, FORMAT_VERSION
from gcs.mission.validate import name_problems, unprintable_character
from gcs.planner.airframe import check_mission

from ..dependencies import Services, ServicesDep, StoreDep
from ..errors import REFUSALS, problem, problem_response, validation_problems
from ..models import (
    MAX_ID,
    DraftOut,
    ErrorResponse,
    MissionBody,
    MissionIdPath,
    MissionOut,
    MissionSummary,
    PreviewOut,
    ProblemResponse,
    RevisionDetail,
    RevisionOut,
    RevisionPath,
    RevisionQuery,
    SampleStepQuery,
)
from ..storage import ConflictError, MissionRecord, NotFoundError, RevisionRecord
from .airframes import airframe_dir, airframe_named

router = APIRouter(prefix="/api/missions", tags=["missions"], responses=REFUSALS)

#: Largest mission file accepted by import (2000 items of .plan are about 1 MB).
MAX_IMPORT_BYTES = 4 * 1024 * 1024
EXPORT_FORMATS: dict[str, tuple[str, str]] = {
    "plan": (".plan", "application/json"),
    "waypoints": (".waypoints", "text/plain; charset=utf-8"),
    "json": (".json", "application/json"),
}
#: Maps of a mission or flight: (suffix, media type).
GEO_FORMATS: dict[str, tuple[str, str]] = {
    "geojson": (".geojson", "application/geo+json"),
    "kml": (".kml", "application/vnd.google-earth.kml+xml"),
}
_422: dict[int | str, dict[str, Any]] = {
    422: {"model": ProblemResponse, "description": "The item and the reason"}
}


def geo_text(format: str, mission: Mission, paths: list[Path3D]) -> str:
    """GeoJSON or KML of a mission and paths (for the mission and flight exports)."""
    return geojson(mission, paths) if format == "geojson" else kml(mission, paths)


def mission_from_body(body: MissionBody) -> Mission:
    """A validated mission from the request (raises MissionError naming the item)."""
    data = body.model_dump(mode="json")
    if data.get("kept") is None:
        data.pop("kept", None)
    text = json.dumps({"format": FORMAT_NAME, "version": FORMAT_VERSION, **data})
    with quiet_numbers():
        return loads_json(text)


def check_airframe(mission: Mission, services: Services) -> None:
    """A mission that names an airframe names one the server has (built-in or stored),
    else MissionError (422) naming ``settings.airframe``; nothing is written then."""
    name = mission.settings.airframe
    if name is None:
        return
    try:
        airframe_named(name, airframe_dir(services))
    except NotFoundError:
        raise MissionError.single(
            None, "settings.airframe", f"no airframe named {name!r} (GET /api/airframes)"
        ) from None
    except AirframeError as exc:
        raise MissionError.single(
            None, "settings.airframe", f"airframe {name!r} does not load: {exc}"
        ) from None


def quiet_numbers() -> Any:
    """Absurd input (an altitude of 1e308 m) overflows in the geodesy before validation
    names it: the operator needs the validator's reason, not numpy's warning."""
    return np.errstate(all="ignore")


def body_of(document: str) -> dict[str, Any]:
    """A stored mission JSON as the API's mission body (no format/version keys)."""
    data = json.loads(document)
    data.pop("format", None)
    data.pop("version", None)
    return data


def summary(record: MissionRecord) -> dict[str, Any]:
    return {
        "id": record.id,
        "name": record.name,
        "revision": record.revision,
        "created_at": record.created_at,
        "updated_at": record.updated_at,
        "source": record.source,
        **record.summary,
    }


def mission_out(record: MissionRecord) -> dict[str, Any]:
    return {**summary(record), "mission": body_of(record.document)}


def revision_detail(r: RevisionRecord) -> dict[str, Any]:
    return {
        "revision": r.revision,
        "created_at": r.created_at,
        "source": r.source,
        "name": r.name,
        "mission": body_of(r.document),
    }


@router.get("", response_model=list[MissionSummary], summary="List missions")
def list_missions(store: StoreDep) -> list[dict[str, Any]]:
    return [summary(r) for r in store.list_missions()]


@router.post(
    "",
    response_model=MissionOut,
    status_code=status.HTTP_201_CREATED,
    responses=_422,
    summary="Create a mission",
)
def create_mission(
    body: MissionBody, store: StoreDep, services: ServicesDep, response: Response
) -> dict[str, Any]:
    mission = mission_from_body(body)  # validated before anything is written
    check_airframe(mission, services)
    record = store.create_mission(mission, source="api")
    response.headers["ETag"] = etag(record.revision)
    return mission_out(record)


#: The body of an import: the file's content, as text or bytes.
_IMPORT_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "text/plain": {"schema": {"type": "string"}},
            "application/json": {"schema": {"type": "object"}},
            "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
        },
    }
}


@router.post(
    "/import",
    response_model=MissionOut,
    status_code=status.HTTP_201_CREATED,
    responses=_422,
    summary="Import a mission file (.plan, .waypoints, project JSON)",
    openapi_extra=_IMPORT_BODY,
)
async def import_mission(
    request: Request,
    store: StoreDep,
    services: ServicesDep,
    filename: Annotated[
        str, Query(max_length=255, description="the file's name: picks format and name")
    ] = "",
    name: Annotated[str | None, Query(min_length=1, max_length=200)] = None,
    reuse: Annotated[
        bool,
        Query(
            description="answer the mission this same file made, if unchanged since, "
            "instead of storing a second copy"
        ),
    ] = False,
) -> dict[str, Any] | Response:
    """The request body is the file's content; ``filename`` picks the format."""
    if name is not None and (problems := name_problems(name)):
        # The file's mission is validated as read: a name put in its place afterwards
        # is held to the same rule here, before anything is read or stored.
        raise MissionError(problems)
    hint = _file_hint(filename)
    text = await _file_text(request)
    with quiet_numbers():
        mission = loads_mission(text, hint)
    if name:
        mission = dataclasses.replace(mission, name=name)
    check_airframe(mission, services)
    try:
        # The same edge bounds as a mission sent as JSON: a file must not store what the
        # API would refuse (and then fail to serve back).
        MissionBody.model_validate(body_of(dumps_json(mission)))
    except ValidationError as err:
        return problem_response(validation_problems(err.errors()))
    source = f"import:{hint or 'upload'}"
    if reuse:
        document = dumps_json(mission)
        for record in store.list_missions():
            if record.source == source and record.document == document:
                return mission_out(record)
    return mission_out(store.create_mission(mission, source=source))


def _file_hint(filename: str) -> str:
    """The file name an import reads the format (and, for a file without one, the
    mission's name) from, and keeps as its source; a MissionError on ``filename`` for
    one an operator could not read back: refused, not cleaned, as a mission's name is."""
    bad = unprintable_character(filename)
    if bad is not None:
        raise MissionError.single(
            None, "filename", f"the file name holds the unprintable character {bad}"
        )
    return Path(filename).name if filename else ""


async def _file_text(request: Request) -> str:
    """A mission file's text from the request body (MissionError: too large, not UTF-8)."""
    raw = await request.body()
    if len(raw) > MAX_IMPORT_BYTES:
        raise MissionError.single(None, "file", f"{len(raw)} bytes is too large for a mission")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise MissionError.single(None, "file", f"is not UTF-8 text (byte {err.start})") from None


@router.post(
    "/import/draft",
    response_model=DraftOut,
    responses=_422,
    summary="Read a mission file as a draft to fix: nothing is stored",
    openapi_extra=_IMPORT_BODY,
)
async def import_draft(
    request: Request,
    filename: Annotated[
        str, Query(max_length=255, description="the file's name: picks format and name")
    ] = "",
) -> dict[str, Any] | Response:
    """The file as it is, and the problems that keep it from being flown (none: import
    would store it as it is). 422 for a file that is no mission (unreadable, or a value
    outside what the API takes, a latitude of 200 deg): that is not a draft to edit."""
    hint = _file_hint(filename)
    text = await _file_text(request)
    with quiet_numbers():
        mission, problems = loads_draft(text, hint)
        try:
            document = body_of(dumps_json(mission))
            MissionBody.model_validate(document)
        except ValidationError as err:
            if not problems:
                # A value the mission layer takes but the API does not (as import
                # answers it): a 422 with the API's reasons, never a 500.
                return problem_response(validation_problems(err.errors()))
            raise MissionError(problems, source=hint or None) from None
        except ValueError:
            if not problems:
                raise
            raise MissionError(problems, source=hint or None) from None
    return {
        "mission": document,
        "problems": [problem(p.item, p.field, p.reason, p.kind) for p in problems],
    }


_SAMPLE_ARRAY = "(t|p|v|a|j|kappa)"
#: Which sample arrays a preview sends (the page draws from p, v and kappa only).
FieldsQuery = Annotated[
    str | None,
    Query(
        pattern=f"^{_SAMPLE_ARRAY}(,{_SAMPLE_ARRAY})*$",
        description="the sample arrays to send, comma-separated (t, p, v, a, j, kappa); all "
        "of them by default; leg, kind, home and waypoints are always sent",
    ),
]


def _fields(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(dict.fromkeys(text.split(",")))


@router.post("/preview", response_model=PreviewOut, responses=_422, summary="Plan a draft")
async def preview_draft(
    body: MissionBody,
    services: ServicesDep,
    request: Request,
    dt_s: SampleStepQuery = 0.1,
    samples: bool = True,
    fields: FieldsQuery = None,
) -> Response:
    """Plan an unsaved mission: per-leg report, samples, violations. Writes nothing."""
    data = body.model_dump(mode="json")
    text = json.dumps({"format": FORMAT_NAME, "version": FORMAT_VERSION, **data})
    return await preview_response(
        services, text, dt_s, samples, _fields(fields), is_gone=request.is_disconnected
    )


@router.get("/{mission_id}", response_model=MissionOut, summary="Get a mission")
def get_mission(mission_id: MissionIdPath, store: StoreDep, response: Response) -> dict[str, Any]:
    """The ``ETag`` header names the revision: send it back as ``If-Match`` to replace."""
    record = store.get_mission(mission_id)
    response.headers["ETag"] = etag(record.revision)
    return mission_out(record)


@router.put(
    "/{mission_id}",
    response_model=MissionOut,
    responses={
        **_422,
        409: {"model": ErrorResponse, "description": "expected_revision is not the latest"},
        412: {"model": ErrorResponse, "description": "If-Match is not the latest revision"},
        428: {"model": ErrorResponse, "description": "Neither If-Match nor expected_revision"},
    },
    summary="Replace a mission (a new revision)",
)
def update_mission(
    mission_id: MissionIdPath,
    body: MissionBody,
    store: StoreDep,
    services: ServicesDep,
    response: Response,
    expected_revision: Annotated[
        int | None,
        Query(ge=1, le=MAX_ID, description="refuse (409) unless this is the latest revision"),
    ] = None,
    if_match: Annotated[
        str | None,
        Header(
            max_length=64,
            description='the ETag of the revision this edit is based on, e.g. "3" (412 if stale)',
        ),
    ] = None,
) -> dict[str, Any]:
    """A replacing write names the revision it was based on (``If-Match``, or
    ``expected_revision``): two editors can never overwrite each other unseen."""
    mission = mission_from_body(body)
    check_airframe(mission, services)
    if "kept" not in body.model_fields_set:
        # An editor that knows nothing of kept items must not lose them on a save.
        mission = dataclasses.replace(
            mission, kept=loads_json(store.get_mission(mission_id).document).kept
        )
    if if_match is not None:
        based_on = _revision_of(if_match)
        try:
            record = store.update_mission(mission_id, mission, "api", expected_revision=based_on)
        except ConflictError as exc:
            raise HTTPException(412, str(exc)) from None
    elif expected_revision is not None:
        record = store.update_mission(
            mission_id, mission, "api", expected_revision=expected_revision
        )
    else:
        store.get_mission(mission_id)  # 404 first for a mission that is not there
        raise HTTPException(
            428,
            "replacing a mission needs the revision it is based on: If-Match: "
            '"<revision>" (the ETag of GET) or ?expected_revision=<revision>',
        )
    response.headers["ETag"] = etag(record.revision)
    return mission_out(record)


def etag(revision: int) -> str:
    """A mission revision as an entity tag."""
    return f'"{revision}"'


def _revision_of(if_match: str) -> int:
    """The revision an ``If-Match`` names (an ETag of ours); 412 for anything else."""
    tag = if_match.strip()
    if tag.startswith("W/"):
        tag = tag[2:]
    tag = tag.strip('"')
    if not tag.isdigit() or not 1 <= int(tag) <= MAX_ID:
        raise HTTPException(412, f"If-Match {if_match!r} is not a revision of this mission")
    return int(tag)


@router.delete("/{mission_id}", status_code=status.HTTP_204_NO_CONTENT, summary="Delete a mission")
def delete_mission(mission_id: MissionIdPath, store: StoreDep) -> Response:
    """Hidden from the list; its revisions stay for the flights that flew it."""
    store.delete_mission(mission_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get("/{mission_id}/revisions", response_model=list[RevisionOut], summary="Revision history")
def list_revisions(mission_id: MissionIdPath, store: StoreDep) -> list[dict[str, Any]]:
    return [
        {"revision": r.revision, "created_at": r.created_at, "source": r.source, "name": r.name}
        for r in store.revisions(mission_id)
    ]


@router.get(
    "/{mission_id}/revisions/{revision}", response_model=RevisionDetail, summary="One revision"
)
def get_revision(
    mission_id: MissionIdPath, revision: RevisionPath, store: StoreDep
) -> dict[str, Any]:
    return revision_detail(store.get_revision(mission_id, revision))


@router.get(
    "/{mission_id}/export",
    summary="Export a mission file, or a map of it (GeoJSON, KML)",
    responses={
        200: {
            "content": {
                "application/json": {},
                "text/plain": {},
                "application/geo+json": {},
                "application/vnd.google-earth.kml+xml": {},
            }
        },
        **_422,
    },
)
async def export_mission(
    mission_id: MissionIdPath,
    services: ServicesDep,
    request: Request,
    format: Literal["plan", "waypoints", "json", "geojson", "kml"] = "plan",
    revision: RevisionQuery = None,
) -> Response:
    """QGroundControl ``.plan``, ``QGC WPL 110`` ``.waypoints`` or the project's JSON; or
    GeoJSON / KML of the items, route, geofence, rally points and planned path (one lap,
    planned in the preview worker)."""
    store = services.store
    record = await run_in_threadpool(store.get_mission, mission_id)
    document = (
        record.document
        if revision is None
        else (await run_in_threadpool(store.get_revision, mission_id, revision)).document
    )
    mission = loads_json(document)
    if format in GEO_FORMATS:
        preview = json.loads(
            await services.previews.compute(document, 0.2, True, is_gone=request.is_disconnected)
        )
        planned = np.asarray(preview["samples"]["p"], dtype=float)
        text, (suffix, media_type) = (
            geo_text(format, mission, [Path3D("planned path", "planned", planned)]),
            GEO_FORMATS[format],
        )
    else:
        suffix, media_type = EXPORT_FORMATS[format]
        text = dumps_mission(mission, f"mission{suffix}")
    filename = _safe_filename(mission.name) + suffix
    return Response(
        text,
        media_type=media_type,
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


@router.get(
    "/{mission_id}/preview", response_model=PreviewOut, responses=_422, summary="Plan a mission"
)
async def preview_mission(
    mission_id: MissionIdPath,
    services: ServicesDep,
    request: Request,
    dt_s: SampleStepQuery = 0.1,
    samples: bool = True,
    fields: FieldsQuery = None,
) -> Response:
    document = (await asyncio.to_thread(services.store.get_mission, mission_id)).document
    return await preview_response(
        services, document, dt_s, samples, _fields(fields), is_gone=request.is_disconnected
    )


async def preview_response(
    services: Services,
    mission_json: str,
    dt_s: float,
    samples: bool,
    fields: tuple[str, ...] | None = None,
    is_gone: Callable[[], Awaitable[bool]] | None = None,
) -> Response:
    """The planned mission as JSON, computed in the preview worker (the samples are large).

    Planned as a flight would fly it: against its airframe (the mission's, else the
    server's), whose climb limits it is held to; a mission that airframe cannot fly is
    refused (422 with the reasons), as starting a flight of it would be.

    ``is_gone``: whether the client has left. The page sends a preview on every edit
    and gives up on the slow ones: with one planning worker, each abandoned preview of
    a large mission held up every preview and flight start behind it.
    """
    mission_json = await asyncio.to_thread(_as_flown, mission_json, services)
    content = await services.previews.compute(
        mission_json, dt_s, samples, is_gone=is_gone, fields=fields
    )
    return Response(content, media_type="application/json")


def _as_flown(mission_json: str, services: Services) -> str:
    """The mission's JSON as its airframe flies it (:func:`check_mission`), else MissionError."""
    with quiet_numbers():
        mission = loads_json(mission_json)
    check_airframe(mission, services)
    airframe = airframe_named(
        mission.settings.airframe or services.config.aircraft, airframe_dir(services)
    )
    checked = check_mission(mission, airframe)
    return mission_json if checked is mission else dumps_json(checked)


def _safe_filename(name: str) -> str:
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip("._")
    return safe[:80] or "mission"
