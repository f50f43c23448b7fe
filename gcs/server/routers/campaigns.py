"""`/api/campaigns`: grids of simulated flights of a stored mission, run beside the server.

A campaign runs as a `gcs campaign` process of its own at low priority
(:mod:`gcs.campaign.service`), never in the server's process, so a live flight's control
loop keeps its rate. The page starts one, watches its progress, shows its plots and worst
flights, and opens any of its flights in History: that flight is flown again (the same
seed gives the same flight) by a `gcs fly` process of its own, with its log and plots,
and filed as a flight of the store.
"""

from __future__ import annotations

import contextlib
import json
import logging
import subprocess
import threading
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, status
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.requests import HTTPConnection

from gcs.campaign.service import (
    MAX_FLIGHTS,
    CampaignBusyError,
    CampaignOptionError,
    CampaignOptions,
    CampaignService,
    CampaignState,
    nice_command,
)
from gcs.flight.outcome import Outcome
from gcs.mission import loads_json, name_problems

from ..dependencies import FlightsDep, StoreDep
from ..errors import REFUSALS, problem, problem_response
from ..models import MAX_ID, ErrorResponse, FlightOut, ProblemResponse, RowId
from ..storage import ConflictError, NotFoundError, Store, ended_state, utc_now
from .flights import flight_out

_log = logging.getLogger(__name__)

router = APIRouter(prefix="/api/campaigns", tags=["campaigns"], responses=REFUSALS)

CampaignIdPath = Annotated[int, PathParam(ge=1, le=MAX_ID, description="campaign id")]
#: A flight of a campaign: the 16 hex digits of its ``flight_id``.
CampaignFlightPath = Annotated[
    str, PathParam(pattern="^[0-9a-f]{16}$", description="flight id within the campaign")
]
Speed = Annotated[float, Field(ge=0.0, le=30.0)]
Direction = Annotated[float, Field(ge=0.0, le=360.0)]
FieldAlt = Annotated[float, Field(ge=-500.0, le=5000.0)]


class CampaignStart(BaseModel):
    """A campaign of a stored mission: each list is one axis of the grid.

    Calm air is flown once (it has no direction) and turbulence ``none`` with seed 0 only.
    Simulators only: ``jsbsim`` (turbulence) or ``pointmass`` (fast, no turbulence).
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    mission_id: RowId
    revision: RowId | None = Field(None, description="default: the latest")
    name: Annotated[str, Field(max_length=200)] = ""
    wind_speeds_m_s: Annotated[list[Speed], Field(min_length=1, max_length=64)] = [0.0]
    wind_from_deg: Annotated[list[Direction], Field(min_length=1, max_length=72)] = [0.0]
    turbulence: Annotated[
        list[Literal["none", "light", "moderate", "severe"]], Field(min_length=1, max_length=4)
    ] = ["none"]
    seeds: Annotated[int, Field(ge=1, le=100)] = 1
    controllers: Annotated[list[Literal["path", "time"]], Field(min_length=1, max_length=2)] = [
        "path"
    ]
    field_alts_m: Annotated[list[FieldAlt], Field(max_length=16)] = []
    aircraft: Annotated[
        list[Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]{1,64}$")]],
        Field(min_length=1, max_length=8, description="airframes by name: built-in or stored"),
    ] = ["bixler3"]
    vehicle: Literal["jsbsim", "pointmass"] = "jsbsim"
    laps: Annotated[int | None, Field(ge=1, le=100)] = 1
    duration_s: Annotated[float | None, Field(gt=0.0, le=4 * 3600.0)] = None
    workers: Annotated[int, Field(ge=1, le=64)] = 1


class CampaignOut(BaseModel):
    """A campaign: where it is (``done`` of ``total``), how fast, and once it has
    stopped, its summary (counts by status, figures by condition, the worst flights)."""

    id: int
    name: str
    state: CampaignState
    created_at: float
    total: int
    done: int
    by_status: dict[str, int]
    flights_per_s: float
    eta_s: float | None
    error: str
    request: dict[str, Any]
    summary: dict[str, Any] | None = None
    plots: list[str] = []


class CampaignFlights:
    """The campaigns of one server, and the History flights made from them."""

    def __init__(self, store: Store, root: Path, data_dir: Path | None = None) -> None:
        self.store = store
        # The server's own saved airframes may be flown by name.
        self.service = CampaignService(root, data_dir)
        self._threads: list[threading.Thread] = []
        self._processes: list[subprocess.Popen[bytes]] = []
        #: The History flight being flown again, if any: one at a time, since each is a
        #: simulation as fast as possible that takes a core (and a dozen would take all).
        self._reflying: int | None = None
        self._lock = threading.Lock()
        self._closing = threading.Event()

    def close(self) -> None:
        self._closing.set()
        self.service.close()
        with self._lock:
            processes = list(self._processes)
        for p in processes:
            with contextlib.suppress(ProcessLookupError):
                p.terminate()
        for t in self._threads:
            t.join(10)

    def fly_in_history(self, campaign_id: int, flight_id: str) -> int:
        """Fly a campaign's flight again, with its log and plots, as a stored flight
        (ConflictError while another is being flown again)."""
        words = self.service.fly_command(campaign_id, flight_id)
        request = json.loads((self.service.folder(campaign_id) / "request.json").read_text())
        options = request["options"]
        with self._lock:
            if self._reflying is not None:
                raise ConflictError(
                    f"flight {self._reflying} is being flown again from a campaign: "
                    "one at a time, open this one when it has ended"
                )
            return self._start_reflight(campaign_id, request, options, words)

    def _start_reflight(
        self, campaign_id: int, request: dict[str, Any], options: dict[str, Any], words: list[str]
    ) -> int:
        """Under the lock, so that two requests at once cannot both find the slot free."""
        record = self.store.create_flight(
            mission_id=None,
            mission_revision=None,
            mission_name=f"{request['mission_name']} (campaign {campaign_id})",
            vehicle=options["vehicle"],
            simulated=True,
            speed=None,
            laps=None if options.get("duration_s") else options.get("laps"),
            duration_s=options.get("duration_s"),
        )
        folder = self.store.flight_dir(record.id)
        folder.mkdir(parents=True, exist_ok=True)
        args = [
            *words,
            "--log", str(folder / "flight.csv"),
            "--plots", str(folder / "plots"),
            "--report", str(folder / "report.json"),
        ]  # fmt: skip
        try:
            process = subprocess.Popen(
                nice_command(args),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                env=self.service.child_env(),
            )
        except OSError as exc:
            # No process to wait for (no memory, no process slot left): the record says
            # so now, or it would claim "starting" for good.
            self.store.update_flight(
                record.id,
                state=Outcome.ERROR.value,
                error=f"the flight could not be started: {exc}",
                ended_at=utc_now(),
            )
            return record.id
        # Not "flying": that is the live flight's, which can be paused and aborted.
        self.store.update_flight(record.id, state="reflying", started_at=utc_now())
        thread = threading.Thread(
            target=self._file, args=(record.id, process, folder), daemon=True, name="history"
        )
        self._reflying = record.id
        self._processes.append(process)
        self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        thread.start()
        return record.id

    def _done_with(self, process: subprocess.Popen[bytes]) -> None:
        with self._lock:
            if process in self._processes:
                self._processes.remove(process)
            if not self._processes:
                self._reflying = None

    def _file(self, flight_id: int, process: subprocess.Popen[bytes], folder: Path) -> None:
        try:
            _, err = process.communicate()
            # Its core is free: the next may start while this one is filed.
            self._done_with(process)
            report_path = folder / "report.json"
            report = json.loads(report_path.read_text()) if report_path.exists() else None
            if report is None and self._closing.is_set():
                # Stopped with the server before it had flown to its end.
                error = "the server was stopped during the flight"
                state = "interrupted"
            elif report is None:
                error = err.decode(errors="replace").strip()[-500:] or "no report"
                state = Outcome.ERROR.value
            else:
                # As a live flight's: crashed, diverged, ... with the reason.
                state, error = ended_state(report)
            for kind, path in (
                ("log", folder / "flight.csv"),
                ("replans", folder / "flight.replans.csv"),
            ):
                if path.exists():
                    self.store.add_flight_file(flight_id, kind, path.name, path)
            for png in sorted((folder / "plots").glob("*.png")):
                self.store.add_flight_file(flight_id, "plot", png.name, png)
            self.store.update_flight(
                flight_id, state=state, error=error, ended_at=utc_now(), metrics=report
            )
        except Exception as exc:  # the server carries on; the flight says what happened
            _log.exception("campaign flight %s", flight_id)
            with contextlib.suppress(Exception):
                self.store.update_flight(
                    flight_id, state=Outcome.ERROR.value, error=f"{type(exc).__name__}: {exc}"
                )
        finally:
            self._done_with(process)


def get_campaigns(connection: HTTPConnection) -> CampaignFlights:
    campaigns: CampaignFlights = connection.app.state.campaigns
    return campaigns


CampaignsDep = Annotated[CampaignFlights, Depends(get_campaigns)]


def _out(campaigns: CampaignFlights, campaign_id: int) -> CampaignOut:
    try:
        s = campaigns.service.status(campaign_id)
    except KeyError:
        raise NotFoundError(f"campaign {campaign_id}") from None
    plots = list((s.summary or {}).get("plots", []))
    return CampaignOut(
        **{k: v for k, v in s.as_dict().items()},
        plots=[p for p in plots if p.endswith(".png")],
    )


_BUSY: dict[int | str, dict[str, Any]] = {
    409: {"model": ErrorResponse, "description": "Another campaign is running"}
}
_422: dict[int | str, dict[str, Any]] = {
    422: {"model": ProblemResponse, "description": "The field and the reason"}
}
_REFLYING: dict[int | str, dict[str, Any]] = {
    409: {"model": ErrorResponse, "description": "Another flight is being flown again"}
}


@router.post(
    "",
    response_model=CampaignOut,
    status_code=status.HTTP_201_CREATED,
    responses={**_BUSY, **_422},
    summary="Start a campaign of a stored mission (simulators only)",
)
def start_campaign(
    body: CampaignStart, store: StoreDep, campaigns: CampaignsDep
) -> CampaignOut | JSONResponse:
    # The name is shown as a mission's is (lists, History): held to the same rule.
    if bad_name := name_problems(body.name):
        return problem_response([problem(None, "name", p.reason) for p in bad_name])
    record = store.get_mission(body.mission_id)
    revision = body.revision or record.revision
    document = (
        record.document
        if revision == record.revision
        else store.get_revision(body.mission_id, revision).document
    )
    mission = loads_json(document)
    options = CampaignOptions(
        wind_speeds_m_s=tuple(body.wind_speeds_m_s),
        wind_from_deg=tuple(body.wind_from_deg),
        turbulence=tuple(body.turbulence),
        seeds=body.seeds,
        controllers=tuple(body.controllers),
        field_alts_m=tuple(body.field_alts_m),
        aircraft=tuple(dict.fromkeys(body.aircraft)),
        vehicle=body.vehicle,
        laps=body.laps if body.duration_s is None else None,
        duration_s=body.duration_s,
        workers=body.workers,
    )
    try:
        started = campaigns.service.start(mission, options, body.name)
    except CampaignBusyError as exc:
        raise ConflictError(str(exc)) from None
    except CampaignOptionError as exc:
        return problem_response([problem(None, exc.field, exc.reason)])
    except ValueError as exc:
        return problem_response([problem(None, "body", str(exc))])
    return _out(campaigns, started.id)


@router.get("", response_model=list[CampaignOut], summary="Campaigns, newest last")
def list_campaigns(campaigns: CampaignsDep) -> list[CampaignOut]:
    return [_out(campaigns, s.id) for s in campaigns.service.all()]


@router.get("/{campaign_id}", response_model=CampaignOut, summary="A campaign's progress")
def get_campaign(campaign_id: CampaignIdPath, campaigns: CampaignsDep) -> CampaignOut:
    return _out(campaigns, campaign_id)


@router.post(
    "/{campaign_id}/stop",
    response_model=CampaignOut,
    summary="Stop after the flights in the air (it can be resumed)",
)
def stop_campaign(campaign_id: CampaignIdPath, campaigns: CampaignsDep) -> CampaignOut:
    try:
        campaigns.service.stop(campaign_id)
    except KeyError:
        raise NotFoundError(f"campaign {campaign_id}") from None
    return _out(campaigns, campaign_id)


@router.post(
    "/{campaign_id}/resume",
    response_model=CampaignOut,
    responses=_BUSY,
    summary="Fly the flights a stopped campaign has not flown",
)
def resume_campaign(campaign_id: CampaignIdPath, campaigns: CampaignsDep) -> CampaignOut:
    try:
        campaigns.service.resume(campaign_id)
    except KeyError:
        raise NotFoundError(f"campaign {campaign_id}") from None
    except CampaignBusyError as exc:
        raise ConflictError(str(exc)) from None
    return _out(campaigns, campaign_id)


@router.get(
    "/{campaign_id}/flights",
    summary="Its flights so far: one row each (every axis, status, reason, figures)",
)
def campaign_flights(campaign_id: CampaignIdPath, campaigns: CampaignsDep) -> list[dict[str, Any]]:
    try:
        return campaigns.service.rows(campaign_id)
    except KeyError:
        raise NotFoundError(f"campaign {campaign_id}") from None


@router.get(
    "/{campaign_id}/plots/{name}",
    response_class=FileResponse,
    responses={200: {"content": {"image/png": {}}, "description": "A PNG figure"}},
    summary="One of its polar plots (PNG)",
)
def campaign_plot(campaign_id: CampaignIdPath, name: str, campaigns: CampaignsDep) -> FileResponse:
    try:
        path = campaigns.service.plot_path(campaign_id, name)
    except KeyError:
        raise NotFoundError(f"campaign {campaign_id}") from None
    if path is None:
        raise NotFoundError(f"plot {name!r} of campaign {campaign_id}")
    return FileResponse(path, media_type="image/png", filename=path.name)


@router.post(
    "/{campaign_id}/flights/{flight_id}/history",
    response_model=FlightOut,
    status_code=status.HTTP_201_CREATED,
    responses={**_REFLYING, **_422},
    summary="Fly one of its flights again, with log and plots, as a flight of History",
)
def open_in_history(
    campaign_id: CampaignIdPath,
    flight_id: CampaignFlightPath,
    campaigns: CampaignsDep,
    store: StoreDep,
    flights: FlightsDep,
) -> FlightOut | JSONResponse:
    try:
        new_id = campaigns.fly_in_history(campaign_id, flight_id)
    except KeyError:
        raise NotFoundError(f"flight {flight_id!r} of campaign {campaign_id}") from None
    except ValueError as exc:
        return problem_response([problem(None, "flight_id", str(exc))])
    return flight_out(store.get_flight(new_id), flights)


__all__ = ["MAX_FLIGHTS", "CampaignFlights", "router"]
