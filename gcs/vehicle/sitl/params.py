"""The simulated autopilot's parameters, by PX4's names where PX4 has one."""

from __future__ import annotations

from dataclasses import dataclass, field

from gcs.mavlink.mission_protocol import MissionTimeouts
from gcs.mavlink.px4 import Px4Mode
from gcs.mission import Home
from gcs.vehicle.hold import LoiterGains

__all__ = ["PX4_DEFAULT_HOME", "SitlParams"]

#: PX4 SITL's default home (Zurich, PX4_HOME_LAT/LON/ALT).
PX4_DEFAULT_HOME = Home(latitude_deg=47.397742, longitude_deg=8.545594, altitude_amsl_m=488.0)


@dataclass(frozen=True)
class SitlParams:
    """The simulated autopilot's parameters (PX4 names where PX4 has one)."""

    system_id: int = 1
    component_id: int = 1
    home: Home = PX4_DEFAULT_HOME
    # Starts airborne above home, heading north at cruise, in Hold.
    initial_altitude_m: float = 100.0
    cruise_airspeed_m_s: float = 14.0  # FW_AIRSPD_TRIM
    com_of_loss_t_s: float = 1.0  # COM_OF_LOSS_T
    com_obl_rc_act: Px4Mode = Px4Mode.AUTO_LOITER  # COM_OBL_RC_ACT (Hold)
    offboard_min_rate_hz: float = 2.0  # PX4 wants the setpoint stream above 2 Hz
    nav_loiter_rad_m: float = 80.0  # NAV_LOITER_RAD
    rtl_return_alt_m: float = 60.0  # RTL_RETURN_ALT (above home)
    tick_hz: float = 100.0  # wall-clock rate of the simulation loop (a GCS controls at 100 Hz)
    max_step_s: float = 1.0 / 120.0  # largest simulated step handed to the vehicle
    battery_capacity_mah: float = 2200.0
    loiter_gains: LoiterGains = field(default_factory=LoiterGains)
    mission_timeouts: MissionTimeouts = field(default_factory=MissionTimeouts)
