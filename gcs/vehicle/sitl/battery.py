"""The simulated battery: a 3S LiPo drained by the motor's current.

Not a cell model: a current that grows with throttle (about 0.5 A of avionics, 12.5 A
at full throttle), coulomb counting, and a voltage falling linearly from 12.6 V full to
10.5 V empty. Enough for SYS_STATUS and BATTERY_STATUS to move the way PX4's do.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Battery", "BatteryReading"]

_AVIONICS_A = 0.5  # armed, motor idle
_MOTOR_FULL_THROTTLE_A = 12.0
_DISARMED_A = 0.1
_EMPTY_V = 10.5  # 3S at 3.5 V a cell
_FULL_SWING_V = 2.1  # up to 12.6 V, 4.2 V a cell


@dataclass(frozen=True)
class BatteryReading:
    """What the autopilot reports, in MAVLink's units."""

    remaining: float  # fraction of the capacity left, [0, 1]
    voltage_mv: int
    current_ca: int  # centiamperes
    consumed_mah: float


class Battery:
    """Charge drawn so far from a battery of ``capacity_mah``."""

    def __init__(self, capacity_mah: float) -> None:
        self.capacity_mah = capacity_mah
        self.consumed_mah = 0.0

    @staticmethod
    def current_a(throttle: float, armed: bool) -> float:
        """The current drawn at ``throttle`` (0..1); the motor's share grows as ``t^1.5``."""
        if not armed:
            return _DISARMED_A
        return _AVIONICS_A + _MOTOR_FULL_THROTTLE_A * max(0.0, throttle) ** 1.5

    def drain(self, current_a: float, dt_s: float) -> None:
        """Draw ``current_a`` for ``dt_s`` seconds (1 mAh is 3.6 A s)."""
        self.consumed_mah += current_a * dt_s / 3.6

    def reading(self, current_a: float) -> BatteryReading:
        remaining = max(0.0, 1.0 - self.consumed_mah / self.capacity_mah)
        return BatteryReading(
            remaining=remaining,
            voltage_mv=round(1000.0 * (_EMPTY_V + _FULL_SWING_V * remaining)),
            current_ca=round(100.0 * current_a),
            consumed_mah=self.consumed_mah,
        )
