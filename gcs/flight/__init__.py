"""Flying a mission: the closed loop of planner, replanner, controller and vehicle."""

from .runner import FlightConfig as FlightConfig
from .runner import FlightEvent as FlightEvent
from .runner import FlightResult as FlightResult
from .runner import FlightRunner as FlightRunner
from .runner import FlightSnapshot as FlightSnapshot
from .runner import FlightStatus as FlightStatus
