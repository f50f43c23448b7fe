"""The aircraft model shared by the controller and the simulators (paper Sec. II-A).

Lift, drag and thrust of one airframe (:class:`AircraftParams`), the trim and the
inversion from the flatness controller's accelerations to thrust and angle of attack,
and the mapping from thrust in newtons to PX4's normalised thrust.
"""

from .aero import AeroSolution as AeroSolution
from .aero import AircraftParams as AircraftParams
from .aero import aero_accelerations as aero_accelerations
from .aero import thrust_and_alpha as thrust_and_alpha
from .aero import trim as trim
from .thrust import LinearThrustMap as LinearThrustMap
from .thrust import ThrustMap as ThrustMap
