"""A lossy UDP relay for testing links: drops, reorders, blocks and filters MAVLink
datagrams.

It sits between a ground station (``udpout:127.0.0.1:<relay port>``) and a vehicle
listening on UDP. One thread forwards both ways, so with a fixed seed the drop pattern
depends only on the order in which datagrams arrive.
"""

from __future__ import annotations

import contextlib
import random
import select
import socket
import threading
import time
from collections.abc import Collection
from dataclasses import dataclass

__all__ = ["RelayCounters", "UdpRelay", "message_id"]


def message_id(datagram: bytes) -> int | None:
    """The MAVLink message id of the first packet in a datagram (v1 or v2), if any."""
    if len(datagram) >= 10 and datagram[0] == 0xFD:
        return datagram[7] | (datagram[8] << 8) | (datagram[9] << 16)
    if len(datagram) >= 6 and datagram[0] == 0xFE:
        return datagram[5]
    return None


@dataclass(frozen=True)
class RelayCounters:
    """Datagrams forwarded and dropped so far, per direction."""

    up_forwarded: int
    up_dropped: int
    down_forwarded: int
    down_dropped: int


class UdpRelay:
    """Forward GCS -> vehicle ("up") and vehicle -> GCS ("down") on 127.0.0.1.

    ``drop_fraction`` of the datagrams are dropped at random (``seed`` fixes the draw);
    ``reorder_fraction`` of those forwarded are held back and sent after the next one in
    the same direction (or after 50 ms if none comes).
    :meth:`block` cuts one or both directions entirely, or only some message ids.
    """

    def __init__(
        self,
        target_port: int,
        *,
        listen_port: int = 0,
        drop_fraction: float = 0.0,
        reorder_fraction: float = 0.0,
        seed: int = 0,
        host: str = "127.0.0.1",
    ) -> None:
        if not 0.0 <= drop_fraction < 1.0:
            raise ValueError("drop_fraction must be in [0, 1)")
        if not 0.0 <= reorder_fraction < 1.0:
            raise ValueError("reorder_fraction must be in [0, 1)")
        self.reorder_fraction = reorder_fraction
        # Held back per direction (True: up): the datagram and when it was held.
        self._held: dict[bool, tuple[bytes, float]] = {}
        self._target = (host, target_port)
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind((host, listen_port))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.bind((host, 0))
        self._client: tuple[str, int] | None = None
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self.drop_fraction = drop_fraction
        self._blocked_up = False
        self._blocked_down = False
        self._blocked_ids: frozenset[int] = frozenset()
        self._drop_next: dict[int, int] = {}
        self._counts = [0, 0, 0, 0]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="udp-relay", daemon=True)

    @property
    def port(self) -> int:
        return self._front.getsockname()[1]

    @property
    def connection_string(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def start(self) -> UdpRelay:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._front.close()
        self._back.close()

    def __enter__(self) -> UdpRelay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def block(self, up: bool = True, down: bool = True, message_ids: Collection[int] = ()) -> None:
        """Cut directions; with ``message_ids``, cut only those messages (both ways)."""
        with self._lock:
            if message_ids:
                self._blocked_ids = frozenset(message_ids)
            else:
                self._blocked_up, self._blocked_down = up, down

    def drop_next(self, message_id: int, count: int = 1) -> None:
        """Drop the next ``count`` datagrams that carry ``message_id`` (either way): one
        lost packet, where a random draw cannot say which."""
        with self._lock:
            self._drop_next[message_id] = self._drop_next.get(message_id, 0) + count

    def unblock(self) -> None:
        with self._lock:
            self._blocked_up = self._blocked_down = False
            self._blocked_ids = frozenset()

    def counters(self) -> RelayCounters:
        with self._lock:
            return RelayCounters(*self._counts)

    def _drop(self, datagram: bytes, up: bool) -> bool:
        with self._lock:
            msg_id = message_id(datagram)
            if (self._blocked_up if up else self._blocked_down) or (
                self._blocked_ids and msg_id in self._blocked_ids
            ):
                drop = True
            elif msg_id is not None and self._drop_next.get(msg_id, 0) > 0:
                self._drop_next[msg_id] -= 1
                drop = True
            else:
                drop = self.drop_fraction > 0.0 and self._rng.random() < self.drop_fraction
            self._counts[(0 if up else 2) + (1 if drop else 0)] += 1
        return drop

    def _send(self, data: bytes, up: bool) -> None:
        with contextlib.suppress(OSError):
            if up:
                self._back.sendto(data, self._target)
            elif self._client is not None:
                self._front.sendto(data, self._client)

    def _forward(self, data: bytes, up: bool) -> None:
        held = self._held.pop(up, None)
        if held is None and self.reorder_fraction > 0.0:
            with self._lock:
                hold = self._rng.random() < self.reorder_fraction
            if hold:
                self._held[up] = (data, time.monotonic())
                return
        self._send(data, up)
        if held is not None:
            self._send(held[0], up)  # after the one that came later: out of order

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._front, self._back], [], [], 0.02)
            except (OSError, ValueError):
                return
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self._front:
                    self._client = addr
                    if not self._drop(data, up=True):
                        self._forward(data, up=True)
                elif self._client is not None and not self._drop(data, up=False):
                    self._forward(data, up=False)
            now = time.monotonic()
            for up, (data, since) in list(self._held.items()):
                if now - since > 0.05:  # nothing came after it: late, not lost
                    del self._held[up]
                    self._send(data, up)
