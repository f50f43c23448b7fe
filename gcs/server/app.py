"""The FastAPI application: routers, error handlers, security, static pages, lifespan.

The lifespan opens the store (migrating it, loading the examples on first start),
starts the vehicle and flight managers, the telemetry producer and the viser scene, and
on the way out stops the flight in the air, the scene and the store, in that order.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from types import FrameType
from typing import Any

from fastapi import FastAPI
from fastapi.responses import FileResponse, HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

from . import errors
from .config import ServerConfig
from .dependencies import Services
from .limits import BodyLimitMiddleware
from .preview import PreviewPool
from .routers import (
    airframes,
    campaigns,
    flights,
    missions,
    scene,
    server,
    telemetry,
    tiles,
    vehicle,
    vehicle_link,
)
from .security import SecurityMiddleware
from .storage import Store
from .telemetry import TelemetryHub
from .tiles import Fetcher
from .workers import FlightManager, RunnerFactory, VehicleManager, real_runner

_log = logging.getLogger(__name__)

#: The interpreter's thread switch interval while serving (s); Python's default is 5 ms.
SWITCH_INTERVAL_S = 0.001

PLACEHOLDER_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Ground station</title>
<style>body{font-family:system-ui,sans-serif;margin:2rem;max-width:46rem;line-height:1.5}
code{background:#eee;padding:0 .2rem}</style></head>
<body><h1>Ground station</h1>
<p>The mission editor is not installed yet. Meanwhile:</p>
<ul>
<li><a href="/viser/">3D view</a> of the planned, replanned and flown paths</li>
<li><a href="/docs">REST API</a> (OpenAPI), live telemetry on <code>/ws/telemetry</code></li>
<li><a href="/api/missions">missions</a>, <a href="/api/flights">flights</a>,
<a href="/api/vehicle/status">vehicle status</a></li>
</ul></body></html>
"""


def create_app(
    config: ServerConfig | None = None,
    runner_factory: RunnerFactory = real_runner,
    store: Store | None = None,
) -> FastAPI:
    """The ground-station app for ``config``; ``runner_factory`` is replaced in tests.

    ``store``: the data directory already opened (and locked) by `gcs serve`, so that a
    directory it cannot use is one line at start, not a traceback from the lifespan; the
    app closes it when it stops. None: the lifespan opens ``config.data_dir``.
    """
    config = config or ServerConfig()
    opened = [store]

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = opened[0] or open_store(config)
        opened[0] = None  # a second start of the same app opens the directory again
        store.seed_examples(config.examples_dir)
        vehicles = VehicleManager(config.vehicle)
        vehicles.start()
        flight_manager = FlightManager(
            store,
            vehicles,
            runner_factory=runner_factory,
            write_plots=config.write_plots,
            on_link_loss=config.on_link_loss,
        )
        scene_3d = None
        if config.viser:
            from .scene import Scene3D

            scene_3d = Scene3D(flight_manager, port=config.viser_port, rate_hz=config.scene_hz)
            scene_3d.start()
        hub = TelemetryHub(flight_manager, vehicles, rate_hz=config.telemetry_hz)
        previews = PreviewPool(config.preview_workers, timeout_s=config.plan_timeout_s)
        previews.start()
        app.state.services = Services(
            config, store, vehicles, flight_manager, hub, scene_3d, previews
        )
        hub.start()
        # Campaigns run as processes of their own, below the server's priority.
        app.state.campaigns = campaigns.CampaignFlights(
            store, config.data_dir / "campaigns", config.data_dir
        )
        # Tile fetches get threads of their own: a slow upstream never takes the API's.
        app.state.tile_fetcher = Fetcher(timeout_s=config.tile_fetch_timeout_s)
        try:
            yield
        finally:
            # The aircraft first (handed to Hold as its runner stops), then the rest.
            flight_manager.stop_flights()
            app.state.campaigns.close()
            app.state.tile_fetcher.close()
            previews.close()
            await hub.stop()
            flight_manager.shutdown()
            vehicles.close()
            if scene_3d is not None:
                scene_3d.stop()
            store.close()

    app = FastAPI(
        title="Fixed-wing ground station",
        summary="Missions, planning, flights and live telemetry",
        version="1",
        lifespan=lifespan,
    )
    errors.install(app)
    _describe_problems(app)
    for module in (
        server,
        missions,
        vehicle,
        vehicle_link,
        flights,
        airframes,
        campaigns,
        telemetry,
        scene,
        tiles,
    ):
        app.include_router(module.router)
    _static(app, config.web_dir)
    # Added first, so inside the security gate: a stranger is refused before any limit.
    app.add_middleware(BodyLimitMiddleware, max_bytes=config.max_body_bytes)
    app.add_middleware(SecurityMiddleware, config=config)
    return app


def _describe_problems(app: FastAPI) -> None:
    """Serve the OpenAPI document with 422 answers as they are sent (errors.py)."""
    default_openapi = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = errors.document_problems(default_openapi())
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def open_store(config: ServerConfig) -> Store:
    """The data directory of ``config``, locked for this server (see :mod:`.lock`)."""
    host = f"[{config.host}]" if ":" in config.host else config.host
    return Store(config.data_dir, owner=f"http://{host}:{config.port}/")


def _static(app: FastAPI, web_dir: Path | None) -> None:
    """The browser pages at ``/`` (a placeholder until they exist) and vendored Leaflet."""
    try:
        import xstatic.pkg.leaflet as leaflet

        app.mount("/vendor/leaflet", StaticFiles(directory=leaflet.BASE_DIR), name="leaflet")
    except ImportError:  # the map is optional: the editor works on a plain grid
        pass

    @app.get("/", include_in_schema=False)
    def index() -> Response:
        page = web_dir / "index.html" if web_dir is not None else None
        if page is not None and page.is_file():
            return FileResponse(page)
        return HTMLResponse(PLACEHOLDER_PAGE)

    if web_dir is not None and web_dir.is_dir():
        app.mount("/", StaticFiles(directory=web_dir, html=True), name="web")


def serve(app: FastAPI, host: str, port: int, log_level: str) -> None:
    """Run ``app`` on uvicorn until a signal; the flight in the air is stopped first."""
    import uvicorn

    # The flight in the air (its control loop and replans, 8x real time in a simulation)
    # holds the interpreter lock most of the time; a request thread that let it go for a
    # socket or SQLite call waits up to the switch interval to get it back, every time:
    # a request makes a dozen such calls.
    sys.setswitchinterval(SWITCH_INTERVAL_S)

    class Server(uvicorn.Server):
        # uvicorn waits for open requests before it runs the app's shutdown; the flight
        # in the air must not wait with them: its runner hands the aircraft to Hold.
        def handle_exit(self, sig: int, frame: FrameType | None) -> None:
            services = getattr(app.state, "services", None)  # None before the lifespan
            if services is not None:
                services.flights.stop_flights()
            super().handle_exit(sig, frame)

    Server(
        uvicorn.Config(
            app,
            host=host,
            port=port,
            log_config=None,
            log_level=log_level,
            # Requests still open at a signal get this long, then the lifespan stops the
            # rest: SIGTERM and SIGINT stop the server within 3 s, whatever runs.
            timeout_graceful_shutdown=1,
            # Telemetry is small JSON at 25 Hz; compressing every message once per client
            # cost the event loop more than anything else it did (a soak's profile).
            ws_per_message_deflate=False,
        )
    ).run()
