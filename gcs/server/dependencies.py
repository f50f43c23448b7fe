"""What the routers get from the app: the store, the vehicle, the flights, the scene.

Everything lives in one :class:`Services` value on ``app.state`` (built by the
lifespan), so a router never imports a global. Authentication is not a dependency
here: :class:`gcs.server.security.SecurityMiddleware` checks token, origin and host in
front of every route, the static pages and the viser relay included.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

from fastapi import Depends
from starlette.requests import HTTPConnection

from .config import ServerConfig
from .storage import Store
from .workers import FlightManager, VehicleManager

if TYPE_CHECKING:
    from .preview import PreviewPool
    from .scene import Scene3D
    from .telemetry import TelemetryHub


@dataclass(frozen=True)
class Services:
    """The server's parts, built once per app start."""

    config: ServerConfig
    store: Store
    vehicles: VehicleManager
    flights: FlightManager
    telemetry: TelemetryHub
    scene: Scene3D | None
    previews: PreviewPool


def get_services(connection: HTTPConnection) -> Services:
    return connection.app.state.services


def get_store(connection: HTTPConnection) -> Store:
    return get_services(connection).store


def get_vehicles(connection: HTTPConnection) -> VehicleManager:
    return get_services(connection).vehicles


def get_flights(connection: HTTPConnection) -> FlightManager:
    return get_services(connection).flights


ServicesDep = Annotated[Services, Depends(get_services)]
StoreDep = Annotated[Store, Depends(get_store)]
VehiclesDep = Annotated[VehicleManager, Depends(get_vehicles)]
FlightsDep = Annotated[FlightManager, Depends(get_flights)]
