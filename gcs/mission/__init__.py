"""Missions: the model, validation and file formats (QGroundControl .plan, QGC WPL, JSON)."""

from .model import GRAVITY_M_S2 as GRAVITY_M_S2
from .model import AltitudeFrame as AltitudeFrame
from .model import Home as Home
from .model import Item as Item
from .model import Loiter as Loiter
from .model import LoiterExit as LoiterExit
from .model import Mission as Mission
from .model import MissionSettings as MissionSettings
from .model import Waypoint as Waypoint
