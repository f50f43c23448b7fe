"""OFFBOARD attitude control: the SET_ATTITUDE_TARGET stream and its watchdogs (DESIGN 6).

The flight loop's :class:`~gcs.core.vehicle.AttitudeCommand` (the paper's u_c, Sec. III)
leaves as SET_ATTITUDE_TARGET: the attitude as a quaternion of body FRD w.r.t. NED
(:mod:`gcs.core.frames`), roll and pitch rates as feed-forward, the thrust demand
through the thrust map as normalised throttle. A worker thread keeps the stream at 50 Hz
between commands and watches what can go wrong:

- OFFBOARD is entered only by :meth:`Offboard.start`, with the stream already running
  (PX4 refuses OFFBOARD otherwise) and the COMMAND_ACK checked.
- If the caller stops sending commands for ``command_timeout_s`` while in OFFBOARD, the
  aircraft is handed to Hold rather than flying the last attitude forever.
- Link loss (no heartbeat for 3.5 s, or a streaming link silent for 1 s) stops the
  stream, so PX4 drops OFFBOARD by itself after COM_OF_LOSS_T and runs its failsafe;
  when the link comes back and the aircraft is still in OFFBOARD, it is put in Hold.
- A heartbeat that shows another mode after the switch: OFFBOARD was lost (PX4's own
  failsafe, or the pilot).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

from gcs.aircraft.thrust import ThrustMap
from gcs.core.frames import quat_wxyz_from_euler
from gcs.core.vehicle import AttitudeCommand
from gcs.mavlink.endpoint import Message, mavlink
from gcs.mavlink.gcs_link import CommandError, LinkReport, VehicleIdentity
from gcs.mavlink.px4 import Px4Mode

from .system import System
from .telemetry import Telemetry

__all__ = [
    "TYPE_MASK_IGNORE_YAW_RATE",
    "Offboard",
    "OffboardError",
    "attitude_target_encode",
    "is_finite_command",
]

_log = logging.getLogger(__name__)

# SET_ATTITUDE_TARGET: use attitude, roll and pitch rates and thrust; ignore yaw rate
# (a fixed-wing's yaw rate comes from turn coordination).
TYPE_MASK_IGNORE_YAW_RATE = 4

# Only a heartbeat that came this long after an accepted switch tells the mode's truth:
# an earlier one may have left the autopilot before the switch.
_HEARTBEAT_SETTLE_S = 0.3


class OffboardError(RuntimeError):
    """OFFBOARD could not be entered (refused, no ack, no link)."""


def is_finite_command(command: AttitudeCommand) -> bool:
    """Whether every number of ``command`` is finite (a NaN attitude must never fly)."""
    values = (
        command.roll_rad,
        command.pitch_rad,
        command.roll_rate_rad_s,
        command.pitch_rate_rad_s,
        command.thrust_n,
    )
    return all(math.isfinite(v) for v in values) and (
        command.yaw_rad is None or math.isfinite(command.yaw_rad)
    )


def attitude_target_encode(
    mav: mavlink.MAVLink,
    time_boot_ms: int,
    target: VehicleIdentity,
    command: AttitudeCommand,
    yaw_rad: float,
    thrust_map: ThrustMap,
) -> Message:
    """SET_ATTITUDE_TARGET for ``command`` flown at heading ``yaw_rad``.

    ``q`` is body FRD w.r.t. NED from (roll, pitch, yaw); the body rates are the
    feed-forward roll and pitch rates; ``thrust`` is the throttle the thrust map gives
    for the thrust demand in newtons.
    """
    q = quat_wxyz_from_euler(command.roll_rad, command.pitch_rad, yaw_rad)
    return mav.set_attitude_target_encode(
        time_boot_ms & 0xFFFFFFFF,
        target.system_id,
        target.component_id,
        TYPE_MASK_IGNORE_YAW_RATE,
        [float(c) for c in q],
        float(command.roll_rate_rad_s),
        float(command.pitch_rate_rad_s),
        0.0,
        thrust_map.throttle_from_thrust(command.thrust_n),
    )


class Offboard:
    """The setpoint stream, the switch to OFFBOARD and the watchdogs.

    ``on_hold`` puts the aircraft in Hold; the watchdogs call it on a thread of their
    own (a mode change waits for its COMMAND_ACK, the stream must not).
    """

    def __init__(
        self,
        system: System,
        telemetry: Telemetry,
        *,
        thrust_map: ThrustMap,
        on_hold: Callable[[], None],
        setpoint_rate_hz: float = 50.0,
        command_timeout_s: float = 1.0,
        prestream_s: float = 0.5,
        trim_thrust_n: float = 2.1,
    ) -> None:
        self._system = system
        self._telemetry = telemetry
        self.thrust_map = thrust_map
        self._on_hold = on_hold
        self.setpoint_rate_hz = setpoint_rate_hz
        self.command_timeout_s = command_timeout_s
        self.prestream_s = prestream_s
        self.trim_thrust_n = trim_thrust_n
        self._lock = threading.Lock()
        self._command: AttitudeCommand | None = None
        self._command_time = 0.0
        self._streaming = False
        self._active = False
        self._active_since = 0.0
        self._hold_on_reconnect = False
        self._connected = False
        self._last_setpoint_sent = -math.inf
        self._stop = threading.Event()
        self._worker: threading.Thread | None = None
        self._boot = time.monotonic()

    # -- state -------------------------------------------------------------------------

    @property
    def active(self) -> bool:
        """True from an accepted OFFBOARD switch until it is left or lost."""
        with self._lock:
            return self._active

    @property
    def streaming(self) -> bool:
        with self._lock:
            return self._streaming

    # -- commands ----------------------------------------------------------------------

    def send(self, command: AttitudeCommand) -> None:
        """The attitude, rates and thrust to stream from now on (non-finite: ignored)."""
        if not is_finite_command(command):
            _log.warning("non-finite attitude command ignored: %s", command)
            return
        with self._lock:
            self._command = command
            self._command_time = time.monotonic()
            streaming = self._streaming
        if streaming:
            # Out at once, not at the stream's next tick: the controller's rate and no
            # added latency (the worker only keeps the stream alive between commands).
            self._send_setpoint()

    def start_setpoints(self) -> None:
        """Start the 50 Hz SET_ATTITUDE_TARGET stream (without changing mode)."""
        with self._lock:
            self._streaming = True
            self._command_time = time.monotonic()  # the watchdog counts from here

    def stop_setpoints(self) -> None:
        with self._lock:
            self._streaming = False

    def start(self) -> None:
        """Stream setpoints, then switch to OFFBOARD with the ack checked.

        Raises :class:`OffboardError` (and stops the stream) when PX4 refuses.
        """
        link = self._system.link
        if not link.report().connected:
            raise OffboardError("cannot enter OFFBOARD: the link is down")
        self.start_setpoints()
        # PX4 accepts OFFBOARD only once it has seen setpoints for a while.
        time.sleep(self.prestream_s)
        try:
            link.set_mode(Px4Mode.OFFBOARD)
        except CommandError as err:
            self.stop_setpoints()
            raise OffboardError(f"PX4 refused OFFBOARD: {err}") from err
        with self._lock:
            self._active = True
            self._active_since = time.monotonic()
            # The watchdog judges the controller's commands from here: until the switch
            # was accepted the stream held the attitude by design, and an ack that took
            # a retry (one lost packet, a second or more) is no stalled loop.
            self._command_time = self._active_since
            self._hold_on_reconnect = False

    def release(self) -> None:
        """Stop the stream and forget OFFBOARD: the aircraft is handed to another mode."""
        with self._lock:
            self._streaming = False
            self._active = False

    # -- the worker: link watch, watchdog, setpoint stream --------------------------------

    def start_worker(self) -> None:
        """Start the stream's thread (the link is connected)."""
        with self._lock:
            self._connected = True
        self._stop.clear()
        self._worker = threading.Thread(target=self._work, name="px4-setpoints", daemon=True)
        self._worker.start()

    def stop_worker(self) -> None:
        self._stop.set()
        if self._worker is not None:
            self._worker.join(timeout=2.0)

    def _work(self) -> None:
        period = 1.0 / self.setpoint_rate_hz
        next_tick = time.monotonic()
        while not self._stop.is_set():
            try:
                self._watch(self._system.link.report())
                if time.monotonic() - self._last_setpoint_sent >= 0.9 * period:
                    self._send_setpoint()
            except Exception:  # the stream must outlive a bad message or a bug in a callback
                _log.exception("setpoint worker")
            next_tick += period
            delay = next_tick - time.monotonic()
            if delay < -0.5:
                next_tick = time.monotonic()
            self._stop.wait(max(0.0, delay))

    def _watch(self, report: LinkReport) -> None:
        now = time.monotonic()
        link = self._system.link
        hold_reason: str | None = None
        pending: list[tuple[str, str]] = []  # events are raised outside the lock
        with self._lock:
            if self._connected and not report.connected:
                self._connected = False
                lost_offboard = self._active
                self._streaming = False
                self._active = False
                self._hold_on_reconnect = lost_offboard
                pending.append(
                    (
                        "link_lost",
                        f"no heartbeat for {report.last_heartbeat_age_s:.1f} s, "
                        f"no message for {report.last_message_age_s:.1f} s",
                    )
                )
                if lost_offboard:
                    pending.append(("offboard_lost", "link lost: setpoint stream stopped"))
            elif not self._connected and report.connected:
                self._connected = True
                pending.append(("link_restored", f"mode {link.mode}"))
                if self._hold_on_reconnect and link.mode == Px4Mode.OFFBOARD.value:
                    hold_reason = "link restored while still in OFFBOARD"
                self._hold_on_reconnect = False
            if self._active:
                heartbeat = link.latest("HEARTBEAT")
                if (
                    heartbeat is not None
                    and heartbeat[1] - self._active_since > _HEARTBEAT_SETTLE_S
                    and link.mode != Px4Mode.OFFBOARD.value
                ):
                    self._active = False
                    self._streaming = False
                    pending.append(("offboard_lost", f"PX4 switched to {link.mode}"))
                elif now - self._command_time > self.command_timeout_s:
                    pending.append(
                        ("command_timeout", f"no command for {self.command_timeout_s:g} s: Hold")
                    )
                    # Stop streaming now: if Hold fails, PX4's own failsafe takes over.
                    self._streaming = False
                    self._active = False
                    hold_reason = "commands stopped"
        for kind, detail in pending:
            self._system.event(kind, detail)
        if hold_reason is not None:
            threading.Thread(
                target=self._hold_quietly, args=(hold_reason,), name="px4-hold", daemon=True
            ).start()

    def _hold_quietly(self, reason: str) -> None:
        try:
            self._on_hold()
        except CommandError as err:
            _log.error("Hold (%s) failed: %s", reason, err)

    def _send_setpoint(self) -> None:
        link = self._system.link
        vehicle = link.vehicle
        with self._lock:
            if not self._streaming or vehicle is None:
                return
            command = self._command
        if command is None:
            # Until the controller speaks: wings level, trim thrust.
            command = AttitudeCommand(0.0, 0.0, 0.0, 0.0, 0.0, self.trim_thrust_n)
        yaw = command.yaw_rad
        if yaw is None:
            yaw = self._telemetry.attitude().yaw_rad  # keep the heading the aircraft has
        time_boot_ms = int((time.monotonic() - self._boot) * 1000.0)
        link.send(
            attitude_target_encode(link.mav, time_boot_ms, vehicle, command, yaw, self.thrust_map)
        )
        self._last_setpoint_sent = time.monotonic()
