"""`/api/server`: what this server is and where its live parts are."""

from __future__ import annotations

from importlib import metadata
from typing import Any

from fastapi import APIRouter

from ..dependencies import ServicesDep
from ..migrations import MIGRATIONS
from ..models import ServerInfo
from .tiles import has_tiles

router = APIRouter(prefix="/api", tags=["server"])


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "unknown"


@router.get("/server", response_model=ServerInfo, summary="Versions and live endpoints")
def server_info(services: ServicesDep) -> dict[str, Any]:
    return {
        "version": _version("gcs"),
        "viser_version": _version("viser"),
        "data_dir_schema_version": len(MIGRATIONS),
        "token_required": services.config.token_required,
        "scene_url": "/viser/" if services.scene is not None else None,
        "telemetry_url": "/ws/telemetry",
        # The tile proxy, when it has an upstream or tiles cached from an earlier one.
        "tiles": (
            {"url": "/tiles/{z}/{x}/{y}.png", "attribution": services.config.tile_attribution}
            if services.config.tile_url or has_tiles(services.config.data_dir)
            else None
        ),
    }
