"""Vehicles behind one interface: JSBSim, the coordinated-flight model, PX4 over MAVLink."""

from .base import AttitudeCommand as AttitudeCommand
from .base import InitialCondition as InitialCondition
from .base import LinkHealth as LinkHealth
from .base import Vehicle as Vehicle
from .base import VehicleInfo as VehicleInfo
from .base import VehicleState as VehicleState
