"""Calling a flight's listeners: at once, or on a thread of their own.

A listener is other people's code (the server's record, a terminal's progress line, a
test's operator). On a paced flight, called from the control loop, a slow one holds the
loop: no command goes out meanwhile, and over MAVLink the link's 1 s watchdog puts the
aircraft in Hold. So a paced flight hands its events to a thread that calls the
listeners, in the order they came; an unpaced flight calls them at once, as its clock
waits for everything else too, so that what a listener does (an abort on an event) comes
at the same tick in every run.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
from collections.abc import Callable, Sequence

from .events import FlightEvent

_log = logging.getLogger(__name__)

Listener = Callable[[FlightEvent], None]

#: How long the end of a flight waits for its listeners to take the last events; a
#: listener stuck for longer does not keep the flight's result from its caller.
DRAIN_TIMEOUT_S = 10.0


def call_listeners(listeners: Sequence[Listener], event: FlightEvent) -> None:
    """Each listener with ``event``; a listener's bug must not stop the flight."""
    for callback in list(listeners):
        with contextlib.suppress(Exception):
            callback(event)


class ListenerThread:
    """Delivers events to ``listeners`` (read at each event: one added later is called
    from then on) on a daemon thread, in order, while the caller goes on."""

    def __init__(self, listeners: Sequence[Listener], name: str = "flight-listeners") -> None:
        self._listeners = listeners
        self._queue: queue.SimpleQueue[FlightEvent | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._deliver, name=name, daemon=True)
        self._thread.start()

    def put(self, event: FlightEvent) -> None:
        self._queue.put(event)

    def close(self, timeout_s: float = DRAIN_TIMEOUT_S) -> bool:
        """Deliver what is queued, then end; False if the listeners took longer than
        ``timeout_s`` (the thread is left to finish on its own)."""
        self._queue.put(None)
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            _log.warning("flight listeners still busy %.0f s after the flight ended", timeout_s)
            return False
        return True

    def _deliver(self) -> None:
        while (event := self._queue.get()) is not None:
            call_listeners(self._listeners, event)
