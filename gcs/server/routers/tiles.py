"""`/tiles/{z}/{x}/{y}.png`: the map's caching tile proxy.

The field often has no internet. Tiles come from the upstream XYZ URL configured at
start (`gcs serve --tiles URL`), are kept in the data directory, and are served from
there ever after, with or without a connection. A tile that is neither cached nor
fetchable is a plain 404: the page leaves it out and draws its grid.
"""

from __future__ import annotations

import os
import tempfile
import urllib.error
import urllib.request
from pathlib import Path

from fastapi import APIRouter, HTTPException
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse

from ..dependencies import ServicesDep

router = APIRouter(tags=["tiles"])

MAX_ZOOM = 22
FETCH_TIMEOUT_S = 5.0
USER_AGENT = "gcs-ground-station tile cache"


def tile_path(data_dir: Path, z: int, x: int, y: int) -> Path:
    return Path(data_dir) / "tiles" / str(z) / str(x) / f"{y}.png"


def has_tiles(data_dir: Path) -> bool:
    root = Path(data_dir) / "tiles"
    return root.is_dir() and any(root.iterdir())


def _fetch(url: str) -> bytes:
    request = urllib.request.Request(url, headers={"User-Agent": USER_AGENT})
    with urllib.request.urlopen(request, timeout=FETCH_TIMEOUT_S) as response:
        if response.status != 200:
            raise OSError(f"upstream answered {response.status}")
        return response.read()


def _store(path: Path, content: bytes) -> None:
    """Write atomically: a killed server never leaves half a tile in the cache."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".part")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(content)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@router.get(
    "/tiles/{z}/{x}/{y}.png",
    summary="A map tile, from the cache or fetched once from the configured upstream",
    responses={404: {"description": "not cached and not fetchable (the page shows its grid)"}},
)
async def tile(z: int, x: int, y: int, services: ServicesDep) -> FileResponse:
    if not (0 <= z <= MAX_ZOOM and 0 <= x < 2**z and 0 <= y < 2**z):
        raise HTTPException(404, f"no tile {z}/{x}/{y}")
    config = services.config
    path = tile_path(config.data_dir, z, x, y)
    if not path.is_file():
        if not config.tile_url:
            raise HTTPException(404, "tile not cached and no upstream configured")
        url = config.tile_url.format(z=z, x=x, y=y, s="a")
        try:
            content = await run_in_threadpool(_fetch, url)
        except (OSError, urllib.error.URLError, ValueError) as exc:
            raise HTTPException(404, f"tile not available: {exc}") from None
        await run_in_threadpool(_store, path, content)
    return FileResponse(path, media_type="image/png", headers={"Cache-Control": "max-age=86400"})
