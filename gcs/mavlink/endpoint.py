"""One MAVLink endpoint: a transport, the codec, a receive thread and subscriptions.

Both sides use it: the ground station link and the simulated vehicle. The receive
thread parses bytes into messages and hands each one to

- handlers (callbacks run on the receive thread: keep them short), and
- subscriptions: short-lived queues a request/response exchange (mission transfer,
  command and ack) reads with a timeout, so that no exchange can hang.

Sending is serialised by a lock because the codec's sequence number is shared state.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from .connection import Transport
from .tlog import TlogWriter

__all__ = ["LinkStatistics", "MavlinkEndpoint", "Message", "Subscription", "mavlink"]

_log = logging.getLogger(__name__)


class Message(Protocol):
    """A parsed MAVLink message, as pymavlink's generated classes are.

    pymavlink ships no type information: the header accessors every layer uses are typed
    here, and the payload fields (``msg.command``, ``msg.lat``) are ``Any``, one attribute
    per field of the message definition.
    """

    def get_type(self) -> str: ...

    def get_msgId(self) -> int: ...

    def get_srcSystem(self) -> int: ...

    def get_srcComponent(self) -> int: ...

    def get_seq(self) -> int: ...

    def get_msgbuf(self) -> bytes: ...

    def __getattr__(self, name: str) -> Any: ...


Source = tuple[int, int]

_STATS_WINDOW_S = 5.0
# A gap this large is a restart of the sender's counter (reboot, a second instance),
# not 200 lost messages in a row.
_RESYNC_GAP = 200


class _Writer:
    """The file-like object pymavlink's codec writes packed messages to."""

    def __init__(self, transport: Transport) -> None:
        self._transport = transport

    def write(self, data: bytes) -> None:
        self._transport.write(bytes(data))


@dataclass(frozen=True)
class LinkStatistics:
    """What one sender's messages looked like over the last few seconds."""

    messages_per_s: float = 0.0
    loss_fraction: float = 0.0
    last_message_age_s: float = float("inf")
    rates_hz: dict[str, float] = field(default_factory=dict)


class _SourceStats:
    """Receive times, types and sequence gaps of one (system, component)."""

    def __init__(self) -> None:
        self.last_seq: int | None = None
        self.last_time = -float("inf")
        self.events: deque[tuple[float, str, int]] = deque()

    def record(self, now: float, msg_type: str, seq: int) -> None:
        lost = 0
        if self.last_seq is not None:
            gap = (seq - self.last_seq - 1) % 256
            lost = gap if gap < _RESYNC_GAP else 0
        self.last_seq = seq
        self.last_time = now
        self.events.append((now, msg_type, lost))
        self.prune(now)

    def prune(self, now: float) -> None:
        while self.events and now - self.events[0][0] > _STATS_WINDOW_S:
            self.events.popleft()

    def snapshot(self, now: float) -> LinkStatistics:
        self.prune(now)
        if not self.events:
            return LinkStatistics(last_message_age_s=now - self.last_time)
        # Rates over the window actually covered, so a fresh link is not under-reported.
        span = max(1.0, min(_STATS_WINDOW_S, now - self.events[0][0]))
        counts: dict[str, int] = {}
        lost = 0
        for _, msg_type, gap in self.events:
            counts[msg_type] = counts.get(msg_type, 0) + 1
            lost += gap
        received = len(self.events)
        return LinkStatistics(
            messages_per_s=received / span,
            loss_fraction=lost / (lost + received),
            last_message_age_s=now - self.last_time,
            rates_hz={name: count / span for name, count in sorted(counts.items())},
        )


class Subscription:
    """Messages of some types (and from some source) queued for one reader."""

    def __init__(
        self,
        endpoint: MavlinkEndpoint,
        types: Collection[str],
        source: Source | None,
        predicate: Callable[[Message], bool] | None,
    ) -> None:
        self._endpoint = endpoint
        self.types = frozenset(types)
        self.source = source
        self.predicate = predicate
        self._queue: queue.Queue[Message] = queue.Queue(maxsize=1000)

    def offer(self, msg: Message) -> None:
        if msg.get_type() not in self.types:
            return
        if self.source is not None and (msg.get_srcSystem(), msg.get_srcComponent()) != (
            self.source
        ):
            return
        if not self._endpoint.addressed_to_me(msg):
            return
        if self.predicate is not None and not self.predicate(msg):
            return
        with contextlib.suppress(queue.Full):  # a reader that stopped reading loses news
            self._queue.put_nowait(msg)

    def get(self, timeout_s: float) -> Message | None:
        """The next message, or None after ``timeout_s``."""
        try:
            return self._queue.get(timeout=max(0.0, timeout_s))
        except queue.Empty:
            return None

    def get_until(self, deadline: float) -> Message | None:
        """The next message before ``deadline`` (``time.monotonic()`` clock), else None."""
        return self.get(deadline - time.monotonic())

    def close(self) -> None:
        self._endpoint._unsubscribe(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MavlinkEndpoint:
    """A MAVLink 2 endpoint with identity ``(system_id, component_id)`` on a transport."""

    def __init__(
        self,
        transport: Transport,
        system_id: int,
        component_id: int,
        name: str = "mavlink",
    ) -> None:
        self.transport = transport
        self.system_id = system_id
        self.component_id = component_id
        self.name = name
        #: The codec; use its ``*_encode`` methods to build messages (they touch no state).
        self.mav = mavlink.MAVLink(
            _Writer(transport), srcSystem=system_id, srcComponent=component_id
        )
        # Bad CRCs and garbage come back as BAD_DATA instead of raising in the thread.
        self.mav.robust_parsing = True
        self._send_lock = threading.Lock()
        self._subs_lock = threading.Lock()
        self._subscriptions: list[Subscription] = []
        self._handlers: list[Callable[[Message], None]] = []
        self._stats_lock = threading.Lock()
        self._stats: dict[Source, _SourceStats] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.messages_sent = 0
        #: Every packet sent and received goes here too, when set (a ``.tlog``).
        self.tlog: TlogWriter | None = None

    # -- lifecycle -------------------------------------------------------------------

    def start(self) -> None:
        """Start the receive thread (idempotent)."""
        if self._thread is not None:
            return
        self._thread = threading.Thread(
            target=self._receive_loop, name=f"{self.name}-rx", daemon=True
        )
        self._thread.start()

    def close(self) -> None:
        """Stop the receive thread and close the transport."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self.transport.close()
        if self.tlog is not None:
            self.tlog.close()

    @property
    def closed(self) -> bool:
        return self._stop.is_set()

    # -- sending ---------------------------------------------------------------------

    def send(self, msg: Message) -> None:
        """Pack and send one message (thread-safe)."""
        if self._stop.is_set():
            return
        with self._send_lock:
            self.mav.send(msg)
            self.messages_sent += 1
            tlog = self.tlog
            if tlog is not None:
                tlog.write(msg.get_msgbuf())

    # -- receiving -------------------------------------------------------------------

    def add_handler(self, handler: Callable[[Message], None]) -> None:
        """Call ``handler(msg)`` on the receive thread for every message."""
        with self._subs_lock:
            self._handlers.append(handler)

    def subscribe(
        self,
        types: Collection[str],
        source: Source | None = None,
        predicate: Callable[[Message], bool] | None = None,
    ) -> Subscription:
        """Queue messages of ``types`` (from ``source`` when given) from now on."""
        sub = Subscription(self, types, source, predicate)
        with self._subs_lock:
            self._subscriptions.append(sub)
        return sub

    def addressed_to_me(self, msg: Message) -> bool:
        """False for a message whose target names another system or component: a
        COMMAND_ACK or MISSION_REQUEST a vehicle sent to another ground station on the
        same link is not the answer to this one's request (0 is a broadcast; a message
        without target fields is for everyone)."""
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.system_id) and component in (0, self.component_id)

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._subs_lock, contextlib.suppress(ValueError):
            self._subscriptions.remove(sub)

    @contextlib.contextmanager
    def subscription(
        self,
        types: Collection[str],
        source: Source | None = None,
        predicate: Callable[[Message], bool] | None = None,
    ) -> Iterator[Subscription]:
        """:meth:`subscribe` as a context manager."""
        sub = self.subscribe(types, source, predicate)
        try:
            yield sub
        finally:
            sub.close()

    def statistics(self, source: Source) -> LinkStatistics:
        """Rates, loss and age of the messages from one sender."""
        now = time.monotonic()
        with self._stats_lock:
            stats = self._stats.get(source)
            return stats.snapshot(now) if stats else LinkStatistics()

    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            data = self.transport.read(0.1)
            if not data:
                continue
            try:
                messages = self.mav.parse_buffer(data) or []
            except Exception:  # a codec bug must not kill the link
                _log.exception("%s: MAVLink parse error", self.name)
                continue
            for msg in messages:
                if msg.get_type() == "BAD_DATA":
                    continue
                self._dispatch(msg)

    def _dispatch(self, msg: Message) -> None:
        tlog = self.tlog
        if tlog is not None:
            tlog.write(msg.get_msgbuf())
        now = time.monotonic()
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        with self._stats_lock:
            stats = self._stats.setdefault(source, _SourceStats())
            stats.record(now, msg.get_type(), msg.get_seq())
        with self._subs_lock:
            handlers = list(self._handlers)
            subscriptions = list(self._subscriptions)
        for handler in handlers:
            try:
                handler(msg)
            except Exception:  # one bad handler must not starve the others
                _log.exception("%s: handler failed on %s", self.name, msg.get_type())
        for sub in subscriptions:
            sub.offer(msg)
