"""What the simulated PX4 does with a ground station's commands and setpoints.

COMMAND_LONG goes through a table from MAV_CMD to a handler returning the MAV_RESULT
to acknowledge with: DO_SET_MODE, COMPONENT_ARM_DISARM, SET_MESSAGE_INTERVAL and
REQUEST_MESSAGE; anything else is UNSUPPORTED. SET_ATTITUDE_TARGET is decoded into an
OFFBOARD :class:`~.commander.Setpoint`, honouring the type_mask's ignore bits.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from gcs.core.frames import euler_from_quat_wxyz
from gcs.core.vehicle import VehicleState
from gcs.mavlink.endpoint import Message, mavlink
from gcs.mavlink.gcs_link import FORCE_DISARM_MAGIC
from gcs.mavlink.px4 import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Px4Mode, decode_custom_mode

from .commander import Setpoint, StatusSink
from .simulation import Simulation
from .telemetry import TelemetrySchedule, message_name

__all__ = ["CommandHandlers", "mode_from_set_mode", "setpoint_from"]

#: ``handler(COMMAND_LONG) -> MAV_RESULT``.
Handler = Callable[[Message], int]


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


class CommandHandlers:
    """The COMMAND_LONG table of the simulated PX4. Call :meth:`handle` under its lock."""

    def __init__(
        self, sim: Simulation, schedule: TelemetrySchedule, statustext: StatusSink
    ) -> None:
        self._sim = sim
        self._schedule = schedule
        self._statustext = statustext
        self.table: Mapping[int, Handler] = {
            mavlink.MAV_CMD_DO_SET_MODE: self._set_mode,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._message_interval,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._request_message,
        }

    def handle(self, msg: Message) -> int:
        """The MAV_RESULT for a COMMAND_LONG (UNSUPPORTED for a command not in the table)."""
        handler = self.table.get(int(msg.command))
        return handler(msg) if handler else mavlink.MAV_RESULT_UNSUPPORTED

    def _set_mode(self, msg: Message) -> int:
        if not int(msg.param1) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_UNSUPPORTED  # only PX4 custom modes are simulated
        main, sub = int(msg.param2), int(msg.param3)
        mode = mode_from_set_mode(main, sub)
        if mode is None:
            self._statustext(
                mavlink.MAV_SEVERITY_CRITICAL, f"main {main} sub {sub} is not simulated"
            )
            return mavlink.MAV_RESULT_DENIED
        return self._sim.commander.request_mode(mode, self._sim.state, self._sim.sim_s)

    def _arm_disarm(self, msg: Message) -> int:
        arm = msg.param1 >= 0.5
        forced = round(msg.param2) == FORCE_DISARM_MAGIC
        return self._sim.commander.request_arming(arm, forced)

    def _message_interval(self, msg: Message) -> int:
        name = message_name(int(msg.param1))
        if not self._schedule.streams(name):
            return mavlink.MAV_RESULT_DENIED
        self._schedule.set_interval(name, float(msg.param2))
        return mavlink.MAV_RESULT_ACCEPTED

    def _request_message(self, msg: Message) -> int:
        name = message_name(int(msg.param1))
        if not self._schedule.streams(name):
            return mavlink.MAV_RESULT_DENIED
        self._schedule.request(name)
        return mavlink.MAV_RESULT_ACCEPTED
