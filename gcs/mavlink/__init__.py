"""MAVLink as PX4 speaks it: connection strings and transports, the GCS link, the mission
protocol and PX4's modes.

This is the protocol layer only; the PX4 vehicle built on it and the simulated PX4
(`gcs sitl`) live in :mod:`gcs.vehicle`. Importing this package starts nothing.
"""

from .connection import ConnectionSpec as ConnectionSpec
from .connection import ConnectionStringError as ConnectionStringError
from .connection import parse_connection as parse_connection
from .gcs_link import CommandError as CommandError
from .gcs_link import CommandTimeoutError as CommandTimeoutError
from .gcs_link import GcsLink as GcsLink
from .gcs_link import LinkReport as LinkReport
from .gcs_link import LinkTimeoutError as LinkTimeoutError
from .gcs_link import StatusText as StatusText
from .gcs_link import VehicleIdentity as VehicleIdentity
from .mission_protocol import MissionClient as MissionClient
from .mission_protocol import MissionServer as MissionServer
from .mission_protocol import MissionTimeouts as MissionTimeouts
from .mission_protocol import MissionTransferError as MissionTransferError
from .px4 import Px4Mode as Px4Mode
from .px4 import decode_custom_mode as decode_custom_mode
from .px4 import mode_name as mode_name
