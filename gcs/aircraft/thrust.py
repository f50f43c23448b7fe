"""Thrust in newtons <-> PX4's normalised thrust (SET_ATTITUDE_TARGET ``thrust``, 0..1).

The flatness controller asks for a thrust force; PX4 takes a normalised throttle. The
mapping belongs to the aircraft (motor, propeller, battery), so it is a parameter of the
MAVLink vehicle and of the simulator, and both must use the same one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

__all__ = ["DEFAULT_MAX_THRUST_N", "LinearThrustMap", "ThrustMap"]

#: Full-throttle static thrust of the project's Bixler-3 class model (the aircraft
#: parameters' ``thrust_max_n``).
DEFAULT_MAX_THRUST_N = 4.3


class ThrustMap(Protocol):
    """Both directions of one aircraft's thrust curve."""

    def throttle_from_thrust(self, thrust_n: float) -> float:
        """Normalised thrust in [0, 1] for a thrust force (clipped)."""
        ...

    def thrust_from_throttle(self, throttle: float) -> float:
        """Thrust force in newtons for a normalised thrust (clipped to [0, 1] first)."""
        ...


@dataclass(frozen=True)
class LinearThrustMap:
    """Thrust proportional to throttle, ``max_thrust_n`` at full throttle.

    Good enough around cruise for an electric pusher; replace it with a measured curve
    (thrust stand) for a real aircraft.
    """

    max_thrust_n: float = DEFAULT_MAX_THRUST_N

    def __post_init__(self) -> None:
        if not (self.max_thrust_n > 0.0 and math.isfinite(self.max_thrust_n)):
            raise ValueError(f"max_thrust_n must be positive, got {self.max_thrust_n}")

    def throttle_from_thrust(self, thrust_n: float) -> float:
        if not math.isfinite(thrust_n):
            return 0.0
        return min(1.0, max(0.0, thrust_n / self.max_thrust_n))

    def thrust_from_throttle(self, throttle: float) -> float:
        if not math.isfinite(throttle):
            return 0.0
        return min(1.0, max(0.0, throttle)) * self.max_thrust_n
