"""One APIRouter per resource; :mod:`gcs.server.app` wires them."""
