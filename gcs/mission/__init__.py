"""Missions: the model, validation and file formats (QGroundControl .plan, QGC WPL, JSON).

A mission is a frozen value (:class:`Mission`): home, items in flight order
(:class:`Waypoint` pass-through points and :class:`Loiter` circles) and
:class:`MissionSettings`. :func:`validate` checks that it can be planned and flown;
:func:`load_mission` reads any supported file and validates it. Every failure is a
:class:`MissionError` whose ``problems`` name the item and the reason.
"""

from .errors import MissionError as MissionError
from .errors import Problem as Problem
from .formats import MavMissionItem as MavMissionItem
from .formats import dumps_json as dumps_json
from .formats import dumps_mission as dumps_mission
from .formats import dumps_plan as dumps_plan
from .formats import dumps_wpl as dumps_wpl
from .formats import from_mav_items as from_mav_items
from .formats import load_mission as load_mission
from .formats import loads_draft as loads_draft
from .formats import loads_json as loads_json
from .formats import loads_mission as loads_mission
from .formats import loads_plan as loads_plan
from .formats import loads_wpl as loads_wpl
from .formats import placed_in_file as placed_in_file
from .formats import save_mission as save_mission
from .formats import to_mav_items as to_mav_items
from .formats import validate_read as validate_read
from .model import AltitudeFrame as AltitudeFrame
from .model import Home as Home
from .model import Item as Item
from .model import Kept as Kept
from .model import KeptItem as KeptItem
from .model import Loiter as Loiter
from .model import LoiterExit as LoiterExit
from .model import Mission as Mission
from .model import MissionSettings as MissionSettings
from .model import Waypoint as Waypoint
from .validate import MAX_ITEMS as MAX_ITEMS
from .validate import find_problems as find_problems
from .validate import name_problems as name_problems
from .validate import validate as validate
