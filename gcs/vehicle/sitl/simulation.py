"""The simulation step: the wrapped aircraft, flown by the commander's mode, in simulated
time.

A wall-clock tick becomes simulated time (``speed`` times as much) cut into steps no
longer than ``max_step_s``; each step checks the offboard-loss failsafe on simulated
time (as PX4 in lockstep SITL), hands the mode's command to the aircraft, steps it and
drains the battery.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.core.vehicle import InitialCondition, Vehicle, VehicleState
from gcs.mavlink.px4 import Px4Mode

from .battery import Battery, BatteryReading
from .commander import Commander
from .params import SitlParams

__all__ = ["Simulation"]


class Simulation:
    """The aircraft's state and simulated time. Not thread-safe (the caller locks)."""

    def __init__(self, vehicle: Vehicle, params: SitlParams, commander: Commander) -> None:
        self.vehicle = vehicle
        self.params = params
        self.commander = commander
        self.battery = Battery(params.battery_capacity_mah)
        self.sim_s = 0.0
        self._state: VehicleState | None = None

    @property
    def state(self) -> VehicleState:
        """The aircraft's true state (ENU)."""
        assert self._state is not None, "start() first"
        return self._state

    def reset(self) -> None:
        """Airborne above home, heading north at cruise, in Hold."""
        p = self.params
        self._state = self.vehicle.reset(
            InitialCondition(
                p_enu_m=np.array([0.0, 0.0, p.initial_altitude_m]),
                v_enu_m_s=np.array([0.0, p.cruise_airspeed_m_s, 0.0]),
            )
        )
        self.sim_s = 0.0
        self.commander.enter_hold(Px4Mode.AUTO_LOITER, self._state, self.sim_s, "start")

    def current_a(self) -> float:
        throttle = self._state.throttle if self._state is not None else 0.0
        return self.battery.current_a(throttle, self.commander.armed)

    def battery_reading(self) -> BatteryReading:
        return self.battery.reading(self.current_a())

    def advance(self, sim_dt_s: float) -> None:
        """Fly ``sim_dt_s`` seconds of simulated time."""
        if sim_dt_s <= 0.0:
            return
        steps = max(1, math.ceil(sim_dt_s / self.params.max_step_s - 1e-9))
        h = sim_dt_s / steps
        for _ in range(steps):
            self.commander.check_offboard_loss(self.state, self.sim_s)
            self.vehicle.send(self.commander.command(self.state, h))
            self._state = self.vehicle.step(h)
            self.sim_s += h
            self.battery.drain(self.current_a(), h)
