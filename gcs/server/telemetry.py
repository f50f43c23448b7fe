"""Live telemetry for `/ws/telemetry`: one producer, many websocket clients.

A single task in the server's event loop samples the flight in the air at
``telemetry_hz`` (25 Hz by default), drains the replan events the runner thread queued,
and broadcasts each message to every client's bounded queue; a status message goes out
at least once a second whether anything flies or not. Each message is encoded once,
whatever the number of clients. A slow client loses its oldest messages rather than
slowing anybody else down. Message shapes are in ``docs/server.md``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from .workers import FlightManager, VehicleManager

_log = logging.getLogger(__name__)

#: Messages a client may have waiting before its oldest are dropped (4 s at 25 Hz).
CLIENT_QUEUE = 100
STATUS_PERIOD_S = 1.0


def _vec(v: Any, digits: int = 3) -> list[float]:
    return [round(float(x), digits) for x in np.asarray(v, dtype=float).reshape(-1)]


def _num(x: Any, digits: int = 4) -> float | None:
    value = float(x)
    return round(value, digits) if math.isfinite(value) else None


def state_message(flight_id: int, snap: Any) -> dict[str, Any]:
    """The ``state`` message of a runner snapshot (vehicle, reference, command)."""
    s, ref, cmd, st = snap.state, snap.reference, snap.command, snap.status
    error = np.asarray(ref.p_enu_m, dtype=float) - np.asarray(s.p_enu_m, dtype=float)
    return {
        "type": "state",
        "flight_id": flight_id,
        "t_s": round(float(snap.t_s), 3),
        "p_enu_m": _vec(s.p_enu_m),
        "v_enu_m_s": _vec(s.v_enu_m_s),
        "roll_rad": _num(s.roll_rad),
        "pitch_rad": _num(s.pitch_rad),
        "yaw_rad": _num(s.yaw_rad),
        "airspeed_m_s": _num(s.airspeed_m_s, 3),
        "wind_enu_m_s": _vec(s.wind_enu_m_s),
        "throttle": _num(s.throttle, 3),
        "mode": s.mode,
        "armed": bool(s.armed),
        "battery_fraction": None if s.battery_fraction is None else _num(s.battery_fraction, 3),
        "link": {
            "connected": bool(s.link.connected),
            "last_heartbeat_age_s": _num(s.link.last_heartbeat_age_s, 2),
            "messages_per_s": _num(s.link.messages_per_s, 1),
            "loss_fraction": _num(s.link.loss_fraction, 3),
        },
        "reference": {
            "t_s": round(float(ref.t_s), 3),
            "p_enu_m": _vec(ref.p_enu_m),
            "v_enu_m_s": _vec(ref.v_enu_m_s),
        },
        "command": None
        if cmd is None
        else {
            "roll_rad": _num(cmd.roll_rad),
            "pitch_rad": _num(cmd.pitch_rad),
            "thrust_n": _num(cmd.thrust_n, 3),
        },
        "tracking_error_m": _num(float(np.linalg.norm(error)), 3),
        "lap": st.lap,
        "leg": st.leg,
        "kind": st.kind,
        "paused": bool(st.paused),
    }


def replan_message(flight_id: int, seq: int, d: Any) -> dict[str, Any]:
    """The ``replan`` message of one ReplanDiagnostics."""
    return {
        "type": "replan",
        "flight_id": flight_id,
        "seq": seq,
        "t_s": round(float(d.t_s), 3),
        "t_switch_s": round(float(d.t_switch_s), 3),
        "leg": d.leg,
        "action": d.action,
        "status": d.status,
        "solve_ms": _num(d.solve_ms, 3),
        "max_abs_kappa": _num(d.max_abs_kappa, 6),
        "worst_violation": _num(d.worst_violation, 6),
        "fallback": d.fallback,
    }


class TelemetryHub:
    """The producer task and the set of client queues."""

    def __init__(
        self,
        flights: FlightManager,
        vehicles: VehicleManager,
        rate_hz: float = 25.0,
        extra_status: Callable[[], dict[str, Any]] | None = None,
    ) -> None:
        self.flights = flights
        self.vehicles = vehicles
        self.period_s = 1.0 / rate_hz
        self.extra_status = extra_status
        self._clients: set[asyncio.Queue[str]] = set()
        self._task: asyncio.Task[None] | None = None
        # Flight events from worker threads; deque appends are thread-safe.
        self._events: deque[tuple[str, int]] = deque(maxlen=1000)
        flights.listeners.append(lambda kind, flight_id: self._events.append((kind, flight_id)))
        self.sent = 0

    @property
    def clients(self) -> int:
        return len(self._clients)

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._produce(), name="telemetry")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    def subscribe(self) -> asyncio.Queue[str]:
        queue: asyncio.Queue[str] = asyncio.Queue(maxsize=CLIENT_QUEUE)
        self._clients.add(queue)
        # A new client hears the status at once rather than up to a second later.
        self._offer(queue, json.dumps(self.status_message()))
        return queue

    def unsubscribe(self, queue: asyncio.Queue[str]) -> None:
        self._clients.discard(queue)

    # ------------------------------------------------------------------ messages
    def status_message(self) -> dict[str, Any]:
        active = self.flights.active
        message: dict[str, Any] = {
            "type": "status",
            "server_time_s": round(time.time(), 3),
            "vehicle": {
                "spec": self.vehicles.spec,
                "simulated": self.vehicles.simulated,
                "connected": self.vehicles.connected,
                "error": self.vehicles.error,
            },
            "flight": None if active is None else {"id": active.id, **active.live()},
            "clients": len(self._clients),
        }
        if self.extra_status is not None:
            message.update(self.extra_status())
        return message

    def _broadcast(self, message: dict[str, Any]) -> None:
        if not self._clients:
            return
        text = json.dumps(message, allow_nan=False)
        for queue in list(self._clients):
            self._offer(queue, text)
        self.sent += 1

    @staticmethod
    def _offer(queue: asyncio.Queue[str], text: str) -> None:
        if queue.full():  # a slow client: drop its oldest message, keep it current
            with contextlib.suppress(asyncio.QueueEmpty):
                queue.get_nowait()
        queue.put_nowait(text)

    async def _produce(self) -> None:
        loop = asyncio.get_running_loop()
        next_tick = loop.time()
        next_status = next_tick
        last_state_t: tuple[int, float] | None = None
        last_replan_seq: dict[int, int] = {}
        while True:
            try:
                now = loop.time()
                while self._events:
                    kind, flight_id = self._events.popleft()
                    self._broadcast({"type": "flight", "event": kind, "flight_id": flight_id})
                active = self.flights.active
                if active is not None and active.run is not None:
                    seen = last_replan_seq.get(active.id, 0)
                    for seq, diagnostics in list(active.replans):
                        if seq > seen:
                            self._broadcast(replan_message(active.id, seq, diagnostics))
                            seen = seq
                    last_replan_seq = {active.id: seen}
                    snap = active.run.snapshot()
                    if snap is not None and (active.id, snap.t_s) != last_state_t:
                        last_state_t = (active.id, snap.t_s)
                        self._broadcast(state_message(active.id, snap))
                if now >= next_status:
                    self._broadcast(self.status_message())
                    next_status = now + STATUS_PERIOD_S
            except asyncio.CancelledError:
                raise
            except Exception:  # one bad sample must not end telemetry for everyone
                _log.exception("telemetry producer")
            # Absolute schedule: the rate does not drift with the work done per tick.
            next_tick += self.period_s
            delay = next_tick - loop.time()
            if delay < -self.period_s:  # fell far behind (a stall): start afresh
                next_tick = loop.time()
                delay = 0.0
            await asyncio.sleep(max(delay, 0.0))
