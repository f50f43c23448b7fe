"""A PX4 aircraft over MAVLink behind the :class:`~gcs.core.vehicle.Vehicle` interface.

Cut by capability, as MAVSDK cuts a vehicle: :mod:`.telemetry` (messages to state),
:mod:`.offboard` (the setpoint stream and its watchdogs), :mod:`.action` (arming, Hold,
Return), :mod:`.mission` (push and pull), composed by :mod:`.vehicle`.
"""

from .offboard import OffboardError as OffboardError
from .system import VehicleEvent as VehicleEvent
from .vehicle import MavlinkVehicle as MavlinkVehicle
