"""What the simulated PX4 does with a ground station's commands and setpoints.

COMMAND_LONG and COMMAND_INT go through one table from MAV_CMD to a handler returning
the MAV_RESULT to acknowledge with: DO_SET_MODE, COMPONENT_ARM_DISARM,
SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES,
NAV_RETURN_TO_LAUNCH, NAV_LOITER_UNLIM (Hold) and DO_SET_MISSION_CURRENT; anything else
is UNSUPPORTED. Unset (NaN) parameters read as 0, as PX4 reads them; a handler that
fails is answered FAILED. SET_ATTITUDE_TARGET is decoded into an
OFFBOARD :class:`~.commander.Setpoint`, honouring the type_mask's ignore bits.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from gcs.core.frames import euler_from_quat_wxyz
from gcs.core.vehicle import VehicleState
from gcs.mavlink.endpoint import Message, mavlink
from gcs.mavlink.gcs_link import FORCE_DISARM_MAGIC
from gcs.mavlink.px4 import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Px4Mode, decode_custom_mode

from .commander import Setpoint, StatusSink
from .simulation import Simulation
from .telemetry import TelemetrySchedule, message_name

__all__ = ["Command", "CommandHandlers", "mode_from_set_mode", "setpoint_from"]

_log = logging.getLogger(__name__)

#: COMMAND_INT's "x, y unused".
_INT32_MAX = 2**31 - 1

#: ``handler(command) -> MAV_RESULT``.
Handler = Callable[["Command"], int]


def mode_from_set_mode(main_mode: int, sub_mode: int) -> Px4Mode | None:
    """The PX4 mode DO_SET_MODE's ``param2`` (main) and ``param3`` (sub) name, or None.

    As in a HEARTBEAT, a main mode without sub modes ignores the sub-mode number.
    """
    if not (0 <= main_mode <= 0xFF and 0 <= sub_mode <= 0xFF):
        return None
    return decode_custom_mode((main_mode << 16) | (sub_mode << 24))


def setpoint_from(msg: Message, state: VehicleState, sim_s: float) -> Setpoint | None:
    """SET_ATTITUDE_TARGET as a setpoint received at ``sim_s``; None for no setpoint.

    An ignored attitude keeps the aircraft's (``state``), ignored rates are zero, an
    ignored thrust leaves the throttle alone. A zero quaternion or a non-finite number
    is no setpoint: PX4 drops such messages as well.
    """
    mask = int(msg.type_mask)
    if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
        roll, pitch, yaw = state.roll_rad, state.pitch_rad, state.yaw_rad
    else:
        try:
            roll, pitch, yaw = euler_from_quat_wxyz(np.array(msg.q, dtype=float))
        except ValueError:
            return None
    p_ff = (
        0.0 if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE else msg.body_roll_rate
    )
    q_ff = (
        0.0
        if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
        else msg.body_pitch_rate
    )
    throttle = None if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE else msg.thrust
    values = (roll, pitch, p_ff, q_ff) + ((throttle,) if throttle is not None else ())
    if not all(math.isfinite(v) for v in values):
        return None
    return Setpoint(
        roll, pitch, yaw, float(p_ff), float(q_ff),
        None if throttle is None else float(throttle), sim_s,
    )  # fmt: skip


@dataclass(frozen=True)
class Command:
    """A COMMAND_LONG or COMMAND_INT, its parameters with NaN (and any non-finite
    number) as None: MAVLink's "unset", which MAVSDK sends in every unused parameter.

    COMMAND_INT's x, y and z are parameters 5 to 7, as COMMAND_LONG numbers them, read
    as PX4 reads them: x and y divided by 1e7 (degE7 to degrees), both unset when both
    are INT32_MAX (the protocol's "unused" for them), so that the same command means
    the same thing either way it comes.
    """

    command: int
    params: tuple[float | None, ...]

    def param(self, index: int, default: float = 0.0) -> float:
        """Parameter ``index`` (1 to 7), or ``default`` when unset."""
        value = self.params[index - 1]
        return default if value is None else value

    @classmethod
    def from_message(cls, msg: Message) -> Command:
        if msg.get_type() == "COMMAND_INT":
            unset = int(msg.x) == _INT32_MAX and int(msg.y) == _INT32_MAX
            x, y = (math.nan, math.nan) if unset else (int(msg.x) / 1e7, int(msg.y) / 1e7)
            raw = (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)
        else:
            raw = tuple(getattr(msg, f"param{i}") for i in range(1, 8))
        params = tuple(float(v) if math.isfinite(float(v)) else None for v in raw)
        return cls(int(msg.command), params)


class CommandHandlers:
    """The command table of the simulated PX4. Call :meth:`handle` under its lock.

    ``send`` puts a message on the link (AUTOPILOT_VERSION, MISSION_CURRENT answers);
    ``mission_current`` sets the mission's current item (False: no such item).
    """

    def __init__(
        self,
        sim: Simulation,
        schedule: TelemetrySchedule,
        statustext: StatusSink,
        mission_current: Callable[[int], bool] | None = None,
    ) -> None:
        self._sim = sim
        self._schedule = schedule
        self._statustext = statustext
        self._mission_current = mission_current
        self.table: Mapping[int, Handler] = {
            mavlink.MAV_CMD_DO_SET_MODE: self._set_mode,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._message_interval,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_version,
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._return,
            mavlink.MAV_CMD_NAV_LOITER_UNLIM: self._loiter,
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
        }

    def handle(self, msg: Message) -> int:
        """The MAV_RESULT for a COMMAND_LONG or COMMAND_INT: UNSUPPORTED for a command
        not in the table, FAILED (never silence) when its handler fails."""
        command = Command.from_message(msg)
        handler = self.table.get(command.command)
        if handler is None:
            return mavlink.MAV_RESULT_UNSUPPORTED
        try:
            return handler(command)
        except Exception:  # the ground station must hear an answer, whatever went wrong
            _log.exception("command %d failed", command.command)
            return mavlink.MAV_RESULT_FAILED

    def _set_mode(self, cmd: Command) -> int:
        return self.set_mode(int(cmd.param(1)), int(cmd.param(2)), int(cmd.param(3)))

    def set_mode(self, base_mode: int, main: int, sub: int) -> int:
        """DO_SET_MODE's parameters 1 to 3 (or SET_MODE's base mode and custom mode's
        bytes): the MAV_RESULT, read as PX4's commander reads them.

        With CUSTOM_MODE_ENABLED: the PX4 mode (main mode AUTO without a sub mode is
        Mission; an AUTO sub mode PX4 has not is "Unsupported auto mode", rejected; a
        main mode PX4 has not changes nothing and is ACCEPTED, as on PX4). Without it,
        the base mode's flags: AUTO is Mission, MANUAL_INPUT is Position (with GUIDED),
        Stabilized (with STABILIZE) or Manual, anything else changes nothing.
        """
        mode: Px4Mode | None
        if base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            if main == Px4Mode.AUTO_MISSION.main_mode:
                mode = Px4Mode.AUTO_MISSION if sub == 0 else mode_from_set_mode(main, sub)
                if mode is None:
                    self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Unsupported auto mode")
                    return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            else:
                mode = mode_from_set_mode(main, sub)
        elif base_mode & mavlink.MAV_MODE_FLAG_AUTO_ENABLED:
            mode = Px4Mode.AUTO_MISSION
        elif base_mode & mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED:
            if base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED:
                mode = Px4Mode.POSCTL
            elif base_mode & mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED:
                mode = Px4Mode.STABILIZED
            else:
                mode = Px4Mode.MANUAL
        else:
            mode = None
        if mode is None:
            return mavlink.MAV_RESULT_ACCEPTED  # PX4: no mode named, nothing changes
        return self._sim.commander.request_mode(mode, self._sim.state, self._sim.sim_s)

    def _arm_disarm(self, cmd: Command) -> int:
        action = cmd.params[0]
        if action is None or round(action) not in (0, 1):
            # PX4: only 0 (disarm) and 1 (arm), rounded.
            shown = "nan" if action is None else f"{action:.3f}"
            self._statustext(
                mavlink.MAV_SEVERITY_CRITICAL, f"Unsupported ARM_DISARM param: {shown}"
            )
            return mavlink.MAV_RESULT_UNSUPPORTED
        forced = round(cmd.param(2)) == FORCE_DISARM_MAGIC
        return self._sim.commander.request_arming(round(action) == 1, forced)

    def _message_interval(self, cmd: Command) -> int:
        name = message_name(int(cmd.param(1)))
        if not self._schedule.streams(name):
            return mavlink.MAV_RESULT_DENIED
        self._schedule.set_interval(name, cmd.param(2))
        return mavlink.MAV_RESULT_ACCEPTED

    def _request_message(self, cmd: Command) -> int:
        name = message_name(int(cmd.param(1)))
        if not self._schedule.can_send(name):
            return mavlink.MAV_RESULT_DENIED
        self._schedule.request(name)
        return mavlink.MAV_RESULT_ACCEPTED

    def _request_version(self, cmd: Command) -> int:
        self._schedule.request("AUTOPILOT_VERSION")
        return mavlink.MAV_RESULT_ACCEPTED

    def _return(self, cmd: Command) -> int:
        result = self._sim.commander.request_mode(
            Px4Mode.AUTO_RTL, self._sim.state, self._sim.sim_s
        )
        if result == mavlink.MAV_RESULT_ACCEPTED:
            self._statustext(mavlink.MAV_SEVERITY_INFO, "Returning to launch")
        return result

    def _loiter(self, cmd: Command) -> int:
        return self._sim.commander.request_mode(
            Px4Mode.AUTO_LOITER, self._sim.state, self._sim.sim_s
        )

    def _set_mission_current(self, cmd: Command) -> int:
        if self._mission_current is None or not self._mission_current(int(cmd.param(1))):
            return mavlink.MAV_RESULT_DENIED
        return mavlink.MAV_RESULT_ACCEPTED
