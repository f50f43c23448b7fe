"""The ISA standard atmosphere below 11 km: what the air of a field at some altitude is.

True airspeeds (what the simulators and PX4's TAS report) of a stall or a minimum grow
as ``sqrt(rho0 / rho)`` with the field's altitude: 8 % at 1500 m, 29 % at 5000 m.
"""

from __future__ import annotations

import math

#: ISA sea-level density (kg/m^3), temperature (K) and lapse rate (K/m) below 11 km.
RHO0_KG_M3 = 1.225
_T0_K = 288.15
_LAPSE_K_M = 0.0065
_ISA_EXPONENT = 4.2558797  # g / (R L) - 1


def isa_density_kg_m3(altitude_amsl_m: float) -> float:
    """ISA air density at ``altitude_amsl_m`` (troposphere): 1.225 at 0 m, 1.06 at 1500 m."""
    h = min(max(float(altitude_amsl_m), -500.0), 11000.0)
    return RHO0_KG_M3 * (1.0 - _LAPSE_K_M * h / _T0_K) ** _ISA_EXPONENT


def true_airspeed_factor(altitude_amsl_m: float) -> float:
    """``sqrt(rho0 / rho)``: a sea-level (equivalent) airspeed times this is the true
    airspeed that gives the same lift at ``altitude_amsl_m``."""
    return math.sqrt(RHO0_KG_M3 / isa_density_kg_m3(altitude_amsl_m))
