"""Arming and PX4's own modes: Hold (AUTO.LOITER) and Return (AUTO.RTL).

Handing the aircraft to one of PX4's modes ends OFFBOARD from here: the setpoint stream
stops whether or not the mode change was accepted, because without setpoints PX4 leaves
OFFBOARD by itself after COM_OF_LOSS_T and runs its failsafe. Arming and disarming
happen only when asked, arming only with ``confirm=True``.
"""

from __future__ import annotations

import threading

from gcs.mavlink.px4 import Px4Mode

from .offboard import Offboard
from .system import System

__all__ = ["Action"]


class Action:
    """Arm, disarm, Hold and Return on one PX4."""

    def __init__(self, system: System, offboard: Offboard) -> None:
        self._system = system
        self._offboard = offboard
        # One Hold at a time: the watchdog's and the caller's may race.
        self._holding = threading.Lock()

    def hold(self) -> None:
        """Hand the aircraft to PX4's Hold (AUTO.LOITER); the stream stops afterwards."""
        with self._holding:
            try:
                self._system.link.set_mode(Px4Mode.AUTO_LOITER)
            finally:
                self._offboard.release()
            self._system.event("hold", "AUTO.LOITER accepted")

    def return_to_launch(self) -> None:
        """PX4 Return (AUTO.RTL); the stream stops afterwards."""
        try:
            self._system.link.set_mode(Px4Mode.AUTO_RTL)
        finally:
            self._offboard.release()

    def arm(self, confirm: bool = False) -> None:
        """Arm the motor. Needs ``confirm=True``: a spinning propeller hurts."""
        if not confirm:
            raise ValueError("arm(confirm=True) is required to arm the aircraft")
        self._system.link.arm()

    def disarm(self, force: bool = False) -> None:
        """Disarm (PX4 refuses in the air unless ``force``, which stops the motor in flight)."""
        self._system.link.disarm(force=force)
