"""Flight campaigns: a grid of simulated flights, flown on local processes or a Ray cluster.

A campaign is a :class:`CampaignGrid` (missions x aircraft x field altitudes x controller
forms x winds x turbulence levels x seeds) flown into a folder by a :class:`Campaign`:
one results row per flight, whatever its end, a summary, polar plots and the worst cases
with the `gcs fly` command that repeats each. Killed half way, it resumes where it stopped.
"""

from .engine import Campaign as Campaign
from .engine import CampaignResult as CampaignResult
from .engine import Executor as Executor
from .engine import LocalExecutor as LocalExecutor
from .engine import Progress as Progress
from .engine import RayExecutor as RayExecutor
from .grid import CAMPAIGN_VEHICLES as CAMPAIGN_VEHICLES
from .grid import MAX_FLIGHTS as MAX_FLIGHTS
from .grid import AirframeSource as AirframeSource
from .grid import CampaignGrid as CampaignGrid
from .grid import FlightSpec as FlightSpec
from .grid import GridSize as GridSize
from .grid import MissionSource as MissionSource
from .grid import grid_size as grid_size
from .grid import parse_float_axis as parse_float_axis
from .grid import parse_wind_options as parse_wind_options
from .grid import parse_winds as parse_winds
from .grid import wind_product as wind_product
from .grid import with_field_altitude as with_field_altitude
from .store import CampaignStore as CampaignStore
from .store import StoreError as StoreError
from .store import read_results as read_results
from .worker import fly as fly
