"""A MAVLink vehicle that behaves like PX4 (fixed-wing) around any simulated Vehicle.

What it does, as PX4 does it (``docs/sitl.md`` lists every known difference):

- HEARTBEAT at 1 Hz: ``MAV_TYPE_FIXED_WING``, ``MAV_AUTOPILOT_PX4``, PX4 custom modes;
- telemetry in NED / FRD and PX4 units (ATTITUDE, ATTITUDE_QUATERNION,
  LOCAL_POSITION_NED, GLOBAL_POSITION_INT, VFR_HUD, WIND_COV, HOME_POSITION, SYS_STATUS,
  BATTERY_STATUS, EXTENDED_SYS_STATE) at rates set by MAV_CMD_SET_MESSAGE_INTERVAL, and
  any of them on MAV_CMD_REQUEST_MESSAGE;
- the vehicle side of the mission protocol, as PX4's mission manager runs it (the mission,
  geofence and rally points are stored, not flown);
- COMMAND_ACK for every COMMAND_LONG and COMMAND_INT: DO_SET_MODE, COMPONENT_ARM_DISARM,
  SET_MESSAGE_INTERVAL, REQUEST_MESSAGE and a few more; anything else is UNSUPPORTED;
- OFFBOARD accepted only while SET_ATTITUDE_TARGET streams (more than 2 Hz); when the
  stream stops for ``COM_OF_LOSS_T`` the vehicle runs ``COM_OBL_RC_ACT`` (Hold:
  AUTO.LOITER around where it was, flown by :class:`~gcs.vehicle.hold.LoiterController`).

The simulated aircraft runs at real time times ``speed``; protocol timers and telemetry
rates run on the wall clock, flight-control timers (offboard loss) on simulated time,
like PX4 in lockstep simulation.

Cut by job: :mod:`.simulation` (the step), :mod:`.commander` (PX4's modes, arming and
the offboard failsafe), :mod:`.commands` (COMMAND_LONG handlers, setpoint decoding),
:mod:`.battery`, :mod:`.telemetry` (a table of message encoders and the stream
schedule), :mod:`.params`; :mod:`.server` ties them to a UDP endpoint.
"""

from .params import PX4_DEFAULT_HOME as PX4_DEFAULT_HOME
from .params import SitlParams as SitlParams
from .server import MavlinkSitl as MavlinkSitl
from .server import default_vehicle as default_vehicle
from .server import parse_wind as parse_wind
from .server import run_sitl as run_sitl

__all__ = [
    "PX4_DEFAULT_HOME",
    "MavlinkSitl",
    "SitlParams",
    "default_vehicle",
    "parse_wind",
    "run_sitl",
]
