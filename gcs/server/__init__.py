"""The ground-station server: REST API, storage, flight workers, live telemetry, 3D scene.

:func:`create_app` builds the FastAPI application for a :class:`ServerConfig`; the
lifespan opens the store, starts the viser scene and stops every worker on the way out.
`gcs serve` (:mod:`gcs.cli.serve`) runs it on uvicorn. The HTTP and websocket API is
described in ``docs/server.md``.
"""

from .app import create_app as create_app
from .config import ServerConfig as ServerConfig
from .storage import Store as Store
