"""Flying a mission: the closed loop of planner, replanner, controller and vehicle."""

from gcs.vehicle.wind import Wind as Wind
from gcs.vehicle.wind import parse_wind as parse_wind

from .runner import FlightConfig as FlightConfig
from .runner import FlightEvent as FlightEvent
from .runner import FlightResult as FlightResult
from .runner import FlightRunner as FlightRunner
from .runner import FlightSnapshot as FlightSnapshot
from .runner import FlightStatus as FlightStatus
from .vehicles import TURBULENCE_LEVELS as TURBULENCE_LEVELS
from .vehicles import make_vehicle as make_vehicle
