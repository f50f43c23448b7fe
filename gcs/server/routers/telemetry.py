"""`/ws/telemetry`: vehicle state, reference and replans at 25 Hz; status every second.

The messages are the models of :mod:`gcs.server.messages`; `/api/telemetry/schema` serves
their JSON Schema, which the browser pages' field list is tested against.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ..messages import TELEMETRY_SCHEMA

router = APIRouter(tags=["telemetry"])


@router.get(
    "/api/telemetry/schema",
    response_model=dict[str, Any],
    summary="JSON Schema of the /ws/telemetry messages",
)
def telemetry_schema() -> dict[str, Any]:
    """One of status, state, replan, flight, told apart by ``type`` (JSON Schema 2020-12)."""
    return TELEMETRY_SCHEMA


@router.websocket("/ws/telemetry")
async def telemetry(websocket: WebSocket) -> None:
    """JSON text messages, one object each, ``type`` one of status, state, replan, flight
    (their schema: ``GET /api/telemetry/schema``).

    The server ignores what the client sends; closing the socket unsubscribes.
    """
    hub = websocket.app.state.services.telemetry
    await websocket.accept()
    queue = hub.subscribe()

    async def watch_close() -> None:
        # Reading is how a closed socket is noticed; whatever arrives is dropped, binary
        # frames too (receive_text() failed on one and dropped the client without a close).
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return

    closed = asyncio.create_task(watch_close())
    try:
        while not closed.done():
            getter = asyncio.ensure_future(queue.get())
            done, _ = await asyncio.wait({getter, closed}, return_when=asyncio.FIRST_COMPLETED)
            if getter not in done:
                getter.cancel()
                break
            await websocket.send_text(getter.result())
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        pass  # the client went away mid-send
    finally:
        hub.unsubscribe(queue)
        closed.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await closed
