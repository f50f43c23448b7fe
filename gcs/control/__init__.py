"""Differential-flatness control for coordinated flight (paper Sec. III).

The public surface; :mod:`gcs.control.benchmark` (closed-loop runs on the point-mass
vehicle) is imported on its own, it pulls in a vehicle.
"""

from .aero import G_M_S2 as G_M_S2
from .aero import AeroSolution as AeroSolution
from .aero import AircraftParams as AircraftParams
from .aero import aero_accelerations as aero_accelerations
from .aero import thrust_and_alpha as thrust_and_alpha
from .aero import trim as trim
from .analytic import CircleReference as CircleReference
from .analytic import FigureEightReference as FigureEightReference
from .analytic import SCurveReference as SCurveReference
from .controller import ControllerDiagnostics as ControllerDiagnostics
from .controller import ControllerParams as ControllerParams
from .controller import FlatnessController as FlatnessController
from .flatness import FlatAttitude as FlatAttitude
from .flatness import FlatInputs as FlatInputs
from .flatness import FlatReference as FlatReference
from .flatness import PathFlatInputs as PathFlatInputs
from .flatness import R_world_from_euler as R_world_from_euler
from .flatness import coordinated_flight_rhs as coordinated_flight_rhs
from .flatness import coordinated_rates as coordinated_rates
from .flatness import euler_from_R_world as euler_from_R_world
from .flatness import flat_inputs as flat_inputs
from .flatness import flat_reference as flat_reference
from .flatness import flat_state as flat_state
from .flatness import path_flat_inputs as path_flat_inputs
