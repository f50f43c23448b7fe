"""A ground station made of pymavlink, as PX4 users script one: real UDP to a simulated
PX4, every message it hears kept, for tests of what the vehicle answers (and of what it
does not answer)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from pymavlink import mavutil

M = mavutil.mavlink

#: For what must come (heartbeats at 1 Hz, replies): a hang fails, a slow machine does not.
DEADLINE_S = 30.0


class PymavGcs:
    """pymavlink on ``udpout:127.0.0.1:PORT`` as system ``sysid``, component 190 (the
    mission planner, as QGroundControl and MAVSDK are).

    A thread reads the socket all the time (telemetry at 50 Hz fills a UDP buffer left
    unread for a second, and the vehicle's answers would be lost) and sends a GCS
    HEARTBEAT every second, as a ground station does; the vehicle answers whoever sends
    to it. :meth:`wait` and :meth:`collect` read what came since they last read.
    """

    def __init__(self, port: int, sysid: int = 255, compid: int = 190) -> None:
        self.conn: Any = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=compid
        )
        self.mav: Any = self.conn.mav
        self.sysid = sysid
        self.heard: list[Any] = []
        self._next = 0  # the first message wait/collect have not looked at
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"pymav-{sysid}", daemon=True)
        self._thread.start()
        self.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1)

    def _run(self) -> None:
        beat_at = 0.0
        while not self._stop.is_set():
            if time.monotonic() - beat_at >= 1.0:
                self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                beat_at = time.monotonic()
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
            except OSError:
                return  # closed
            if msg is not None and msg.get_type() != "BAD_DATA":
                with self._cond:
                    self.heard.append(msg)
                    self._cond.notify_all()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.conn.close()

    def __enter__(self) -> PymavGcs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _take(self, until: float) -> Any:
        """The next message heard, waiting until ``until`` (monotonic) for one."""
        with self._cond:
            while self._next >= len(self.heard):
                left = until - time.monotonic()
                if left <= 0.0:
                    return None
                self._cond.wait(left)
            msg = self.heard[self._next]
            self._next += 1
            return msg

    def collect(self, types: Iterable[str], seconds: float) -> list[Any]:
        """Every message of ``types`` heard from now until ``seconds`` from now."""
        wanted = set(types)
        end = time.monotonic() + seconds
        out = []
        while (msg := self._take(end)) is not None:
            if msg.get_type() in wanted:
                out.append(msg)
        return out

    def wait(
        self,
        kind: str,
        accept: Callable[[Any], bool] = lambda m: True,
        timeout_s: float = DEADLINE_S,
    ) -> Any:
        """The next ``kind`` message ``accept`` takes; AssertionError after ``timeout_s``."""
        end = time.monotonic() + timeout_s
        while (msg := self._take(end)) is not None:
            if msg.get_type() == kind and accept(msg):
                return msg
        raise AssertionError(f"no {kind} as wanted within {timeout_s:g} s")

    def texts(self) -> list[str]:
        """Every STATUSTEXT heard so far."""
        with self._cond:
            return [m.text for m in self.heard if m.get_type() == "STATUSTEXT"]

    def command(self, command: int, *params: float, as_int: bool = False) -> int:
        """COMMAND_LONG (or COMMAND_INT, frame 0, x and y 0) to 1/1: the ack's result."""
        p = [*params, *([0.0] * (7 - len(params)))]
        if as_int:
            self.mav.command_int_send(1, 1, 0, command, 0, 0, *p[:4], 0, 0, p[6])
        else:
            self.mav.command_long_send(1, 1, command, 0, *p)
        ack = self.wait(
            "COMMAND_ACK", lambda m: m.command == command and m.target_system == self.sysid
        )
        return int(ack.result)
