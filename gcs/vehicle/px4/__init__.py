"""A PX4 aircraft over MAVLink behind the :class:`~gcs.core.vehicle.Vehicle` interface."""

from .vehicle import MavlinkVehicle as MavlinkVehicle
from .vehicle import OffboardError as OffboardError
from .vehicle import VehicleEvent as VehicleEvent
