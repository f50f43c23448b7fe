"""PX4's mode logic for the simulated fixed-wing: arming, mode switches, OFFBOARD and its
loss failsafe, and what each mode flies.

As PX4's commander does it (``docs/sitl.md`` lists the differences):

- OFFBOARD is accepted when the last SET_ATTITUDE_TARGET is younger than
  ``COM_OF_LOSS_T`` (PX4's ``offboardCheck``: one setpoint is enough); in OFFBOARD the
  aircraft flies the latest setpoint.
- No setpoint for ``COM_OF_LOSS_T`` (simulated time) in OFFBOARD: ``COM_OBL_RC_ACT``
  (Hold by default here), with a STATUSTEXT. Position, Altitude and Manual need RC,
  which the simulator has not: they become Return (PX4's RC-loss default).
- No GCS heartbeat for ``COM_DL_LOSS_T`` after one came: ``NAV_DLL_ACT`` (off by default).
- Hold (AUTO.LOITER) circles where the aircraft is, Return (AUTO.RTL) circles over home,
  both flown by :class:`~gcs.vehicle.hold.LoiterController`.
- Manual modes are refused (no RC); disarming is refused in the air unless forced.

Not thread-safe: the simulated PX4 calls it under its one lock.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gcs.aircraft.thrust import ThrustMap
from gcs.core.vehicle import AttitudeCommand, VehicleState
from gcs.mavlink.endpoint import mavlink
from gcs.mavlink.px4 import Px4Mode
from gcs.vehicle.hold import LoiterController, LoiterTarget

from .params import ParamTable, SitlParams

__all__ = ["MANUAL_MODES", "Commander", "Setpoint", "StatusSink", "loiter_target"]

_log = logging.getLogger(__name__)

#: ``statustext(severity, text)``: how the commander tells the ground station why.
StatusSink = Callable[[int, str], None]

#: Modes that need an RC transmitter, which the simulated PX4 has not.
MANUAL_MODES = frozenset(
    {Px4Mode.MANUAL, Px4Mode.STABILIZED, Px4Mode.ALTCTL, Px4Mode.POSCTL, Px4Mode.ACRO}
)

#: What each COM_OBL_RC_ACT / NAV_DLL_ACT value flies here, and its name (PX4's numbering).
#: None: the motor stops (Terminate, Disarm). Land is not simulated: Hold, said so.
_OBL_ACTIONS: dict[int, tuple[Px4Mode | None, str]] = {
    0: (Px4Mode.AUTO_RTL, "Return (no RC)"),
    1: (Px4Mode.AUTO_RTL, "Return (no RC)"),
    2: (Px4Mode.AUTO_RTL, "Return (no RC)"),
    3: (Px4Mode.AUTO_RTL, "Return"),
    4: (Px4Mode.AUTO_LOITER, "Hold (no Land)"),
    5: (Px4Mode.AUTO_LOITER, "Hold"),
    6: (None, "Terminate"),
    7: (None, "Disarm"),
}
_DLL_ACTIONS: dict[int, tuple[Px4Mode | None, str]] = {
    1: (Px4Mode.AUTO_LOITER, "Hold"),
    2: (Px4Mode.AUTO_RTL, "Return"),
    3: (Px4Mode.AUTO_LOITER, "Hold (no Land)"),
    5: (None, "Terminate"),
    6: (None, "Disarm"),
}


@dataclass(frozen=True)
class Setpoint:
    """An OFFBOARD attitude setpoint (SET_ATTITUDE_TARGET, decoded) and when it came.

    ``throttle`` is None when the setpoint leaves thrust alone (the ignore bit).
    """

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    throttle: float | None
    received_sim_s: float


def loiter_target(mode: Px4Mode, p_enu_m: np.ndarray, params: SitlParams) -> LoiterTarget:
    """Hold: a clockwise NAV_LOITER_RAD circle around ``p_enu_m`` at its altitude.
    Return: the same circle over home, at least RTL_RETURN_ALT high."""
    east, north, up = (float(c) for c in np.asarray(p_enu_m).reshape(3))
    if mode is Px4Mode.AUTO_RTL:
        centre, altitude = (0.0, 0.0), max(up, params.rtl_return_alt_m)
    else:
        centre, altitude = (east, north), up
    return LoiterTarget(centre, params.nav_loiter_rad_m, True, altitude, params.cruise_airspeed_m_s)


class Commander:
    """Arming state, the current mode and what it flies."""

    def __init__(
        self,
        params: SitlParams,
        thrust_map: ThrustMap,
        statustext: StatusSink,
        table: ParamTable | None = None,
    ) -> None:
        self.params = params
        #: The PX4 parameters as set now (PARAM_SET changes them while flying).
        self.table = table or ParamTable(params)
        self._datalink_lost = False
        self.thrust_map = thrust_map
        self._statustext = statustext
        self._loiter = LoiterController(params.loiter_gains)
        self.mode = Px4Mode.AUTO_LOITER
        self.armed = True
        self.target: LoiterTarget | None = None
        self.setpoint: Setpoint | None = None
        #: The normalised throttle (0..1) the current mode commands: the setpoint's in
        #: OFFBOARD, Hold's and Return's own, 0 disarmed. PX4 reports this (its thrust
        #: setpoint) as VFR_HUD.throttle, not what the engine makes of it.
        self.throttle_setpoint = 0.0
        #: Everything the sim switched modes for, newest last: (sim time, mode, reason).
        self.mode_log: list[tuple[float, str, str]] = []

    # -- modes -------------------------------------------------------------------------

    def set_mode(self, mode: Px4Mode, sim_s: float, reason: str) -> None:
        if mode is not self.mode or not self.mode_log:
            self.mode_log.append((sim_s, mode.value, reason))
            _log.info("mode %s (%s)", mode.value, reason)
        self.mode = mode

    def enter_hold(self, mode: Px4Mode, state: VehicleState, sim_s: float, reason: str) -> None:
        """Hold (circle where the aircraft is) or Return (circle over home)."""
        self.target = loiter_target(mode, state.p_enu_m, self.params)
        self._loiter.reset()
        self.set_mode(mode, sim_s, reason)

    def request_mode(self, mode: Px4Mode, state: VehicleState, sim_s: float) -> int:
        """A DO_SET_MODE to ``mode``: the MAV_RESULT, with a STATUSTEXT when refused.

        PX4's commander answers a mode it cannot switch to now with
        MAV_RESULT_TEMPORARILY_REJECTED (never DENIED), and so does this one, for the
        modes it does not simulate too.
        """
        rejected = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        if mode is Px4Mode.OFFBOARD:
            if not self.offboard_signal_ok(sim_s):
                self._statustext(
                    mavlink.MAV_SEVERITY_CRITICAL,
                    "Switching to Offboard is currently not available",
                )
                return rejected
            self.set_mode(Px4Mode.OFFBOARD, sim_s, "commanded")
            return mavlink.MAV_RESULT_ACCEPTED
        if mode in (Px4Mode.AUTO_LOITER, Px4Mode.AUTO_RTL):
            if mode is not self.mode:
                self.enter_hold(mode, state, sim_s, "commanded")
            return mavlink.MAV_RESULT_ACCEPTED
        if mode in MANUAL_MODES:
            self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "No manual control input")
            return rejected
        self._statustext(mavlink.MAV_SEVERITY_CRITICAL, f"{mode.value} is not simulated")
        return rejected

    # -- arming ------------------------------------------------------------------------

    def request_arming(self, arm: bool, forced: bool) -> int:
        """COMPONENT_ARM_DISARM: the MAV_RESULT, as PX4's commander gives it: ACCEPTED
        when nothing changes (armed already, disarmed already), TEMPORARILY_REJECTED
        when it refuses."""
        if arm or not self.armed:
            self.armed = self.armed or arm
            return mavlink.MAV_RESULT_ACCEPTED
        if not forced:
            # The aircraft is always airborne here; PX4 refuses to disarm in the air.
            self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = False
        return mavlink.MAV_RESULT_ACCEPTED

    # -- offboard ----------------------------------------------------------------------

    def receive_setpoint(self, setpoint: Setpoint) -> None:
        self.setpoint = setpoint

    def offboard_signal_ok(self, sim_s: float) -> bool:
        """PX4's offboard availability: the last setpoint is younger than COM_OF_LOSS_T."""
        if self.setpoint is None:
            return False
        return sim_s - self.setpoint.received_sim_s <= self.table.offboard_loss_t_s

    def _failsafe(
        self,
        action: tuple[Px4Mode | None, str],
        state: VehicleState,
        sim_s: float,
        why: str,
        reason: str,
    ) -> None:
        mode, name = action
        if mode is None:
            self.armed = False  # Terminate and Disarm stop the motor: it glides down
            self.enter_hold(Px4Mode.AUTO_LOITER, state, sim_s, f"{reason}: {name}")
        else:
            self.enter_hold(mode, state, sim_s, reason)
        self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Failsafe: {why}, switching to {name}")

    def check_offboard_loss(self, state: VehicleState, sim_s: float) -> None:
        """COM_OF_LOSS_T without a setpoint in OFFBOARD: run COM_OBL_RC_ACT."""
        if self.mode is not Px4Mode.OFFBOARD:
            return
        last = self.setpoint.received_sim_s if self.setpoint else -math.inf
        if sim_s - last > self.table.offboard_loss_t_s:
            value = self.table.offboard_loss_action
            action = _OBL_ACTIONS.get(value, (Px4Mode.AUTO_LOITER, f"Hold ({value} unknown)"))
            self._failsafe(action, state, sim_s, "offboard lost", "offboard setpoints lost")

    def check_datalink_loss(
        self, state: VehicleState, sim_s: float, gcs_silent_s: float | None
    ) -> None:
        """No GCS heartbeat for COM_DL_LOSS_T (after one came): run NAV_DLL_ACT once."""
        if gcs_silent_s is None or gcs_silent_s < self.table.value("COM_DL_LOSS_T"):
            self._datalink_lost = False
            return
        action = _DLL_ACTIONS.get(int(self.table.value("NAV_DLL_ACT")))
        if self._datalink_lost or action is None:
            return
        self._datalink_lost = True
        self._failsafe(action, state, sim_s, "no connection to the GCS", "data link lost")

    # -- what the current mode flies ----------------------------------------------------

    @property
    def loiter_target(self) -> LoiterTarget | None:
        """The circle Hold or Return flies; None in OFFBOARD."""
        return self.target if self.mode is not Px4Mode.OFFBOARD else None

    def command(self, state: VehicleState, dt_s: float) -> AttitudeCommand:
        """The attitude command for the next ``dt_s``: motor off when disarmed, the
        setpoint in OFFBOARD (a setpoint that ignores thrust keeps the throttle
        commanded last), else the loiter controller on the current target."""
        if not self.armed:
            self.throttle_setpoint = 0.0
            return AttitudeCommand(state.t_s, 0.0, 0.0, 0.0, 0.0, 0.0)
        if self.mode is Px4Mode.OFFBOARD and self.setpoint is not None:
            sp = self.setpoint
            throttle = sp.throttle if sp.throttle is not None else self.throttle_setpoint
            self.throttle_setpoint = min(1.0, max(0.0, throttle))
            return AttitudeCommand(
                t_s=state.t_s,
                roll_rad=sp.roll_rad,
                pitch_rad=sp.pitch_rad,
                roll_rate_rad_s=sp.roll_rate_rad_s,
                pitch_rate_rad_s=sp.pitch_rate_rad_s,
                thrust_n=self.thrust_map.thrust_from_throttle(throttle),
                yaw_rad=sp.yaw_rad,
            )
        assert self.target is not None, "enter_hold() first"
        command = self._loiter.command(state, self.target, dt_s)
        self.throttle_setpoint = self.thrust_map.throttle_from_thrust(command.thrust_n)
        return command
