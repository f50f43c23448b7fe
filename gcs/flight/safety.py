"""How a flight ends badly: the runner's judge of crash, loss of control, divergence and a
lost vehicle (the statuses of :mod:`gcs.flight.outcome`).

:class:`OutcomeJudge` is fed every control tick with the state, the tracking error and
the controller's envelope mode, and answers with a :class:`FlightOutcome` the tick the
flight must end (None while it flies on):

- ``crashed``: a simulated aircraft under ``crash_height_m`` (1 m) above the ground, or
  in contact with it. The flight stops at once: what happens after a crash is not flight.
- ``lost_control``: airspeed under the stall speed for longer than ``stall_time_s``
  (1 s), attitude beyond the lost-control limits for longer than ``lost_attitude_time_s``,
  or the controller's recovery not back inside the envelope after ``recovery_time_max_s``.
- ``diverged``: tracking error above ``divergence_bound_m`` (50 m) for longer than
  ``divergence_time_s`` (10 s).
- ``vehicle_lost``: the vehicle's state did not change (its clock did not move) or its link
  was down for longer than ``vehicle_timeout_s`` of flight clock.

Limits come from :class:`gcs.control.EnvelopeLimits` (the controller's own) and
:class:`gcs.flight.FlightConfig`.
"""

from __future__ import annotations

import math
from math import isfinite

from gcs.control import EnvelopeLimits, EnvelopeMode
from gcs.core.vehicle import VehicleState

from .config import FlightConfig
from .outcome import FlightOutcome, Outcome


class _Timer:
    """How long a condition has held, in flight seconds."""

    def __init__(self) -> None:
        self.since: float | None = None

    def held(self, t_s: float, condition: bool) -> float:
        if not condition:
            self.since = None
            return 0.0
        if self.since is None:
            self.since = t_s
        return t_s - self.since


class OutcomeJudge:
    """Decides, tick by tick, whether a flight ended badly (see the module docstring)."""

    def __init__(self, config: FlightConfig, limits: EnvelopeLimits, simulated: bool) -> None:
        self.config = config
        self.limits = limits
        self.simulated = simulated
        self._stall = _Timer()
        self._attitude = _Timer()
        self._recovery = _Timer()
        self._far = _Timer()
        self._stale = _Timer()
        self._last_vehicle_t: float | None = None
        self.last_height_agl_m: float | None = None

    def judge(
        self,
        t_s: float,
        state: VehicleState,
        error_m: float,
        mode: EnvelopeMode,
    ) -> FlightOutcome | None:
        """The outcome if the flight must end at this tick, else None."""
        cfg, lim = self.config, self.limits
        agl = state.height_agl_m
        if agl is not None and isfinite(agl):
            self.last_height_agl_m = agl
            if self.simulated and agl < cfg.crash_height_m:
                return FlightOutcome(
                    Outcome.CRASHED,
                    f"hit the ground at t = {t_s:.1f} s ({agl:.2f} m above it, "
                    f"airspeed {state.airspeed_m_s:.1f} m/s)",
                    t_s,
                )
        if self.simulated and state.ground_contact:
            # Its wheels (or a wing tip) on the ground, the centre of gravity above 1 m.
            cg = (
                f", its centre of gravity {agl:.2f} m above it"
                if agl is not None and math.isfinite(agl)
                else ""
            )
            return FlightOutcome(
                Outcome.CRASHED,
                f"hit the ground at t = {t_s:.1f} s (in contact with it{cg}, "
                f"airspeed {state.airspeed_m_s:.1f} m/s)",
                t_s,
            )
        vehicle_t = state.t_s
        last_t = self._last_vehicle_t
        moved = last_t is None or vehicle_t != last_t
        self._last_vehicle_t = vehicle_t
        # Each timer is asked only while its condition holds or it runs: otherwise it
        # stays at 0, and the call was most of a judgement at 100 Hz.
        cond = not moved or not state.link.connected
        timer = self._stale
        stale = timer.held(t_s, cond) if cond or timer.since is not None else 0.0
        if stale > cfg.vehicle_timeout_s:
            what = "link down" if not state.link.connected else "no new state"
            return FlightOutcome(
                Outcome.VEHICLE_LOST, f"{what} for {stale:.1f} s at t = {t_s:.1f} s", t_s
            )
        if not moved:
            return None  # the checks below need a fresh state
        cond = state.airspeed_m_s < lim.stall_speed_m_s
        timer = self._stall
        stalled = timer.held(t_s, cond) if cond or timer.since is not None else 0.0
        if stalled > lim.stall_time_s:
            return FlightOutcome(
                Outcome.LOST_CONTROL,
                f"stalled: airspeed under {lim.stall_speed_m_s:.1f} m/s for {stalled:.1f} s "
                f"at t = {t_s:.1f} s",
                t_s,
            )
        cond = abs(state.roll_rad) > lim.lost_bank_rad or abs(state.pitch_rad) > lim.lost_pitch_rad
        timer = self._attitude
        upset = timer.held(t_s, cond) if cond or timer.since is not None else 0.0
        if upset > lim.lost_attitude_time_s:
            return FlightOutcome(
                Outcome.LOST_CONTROL,
                f"attitude beyond the envelope for {upset:.1f} s (roll "
                f"{math.degrees(state.roll_rad):.0f} deg, pitch "
                f"{math.degrees(state.pitch_rad):.0f} deg) at t = {t_s:.1f} s",
                t_s,
            )
        cond = mode is EnvelopeMode.RECOVERY
        timer = self._recovery
        recovering = timer.held(t_s, cond) if cond or timer.since is not None else 0.0
        if recovering > lim.recovery_time_max_s:
            return FlightOutcome(
                Outcome.LOST_CONTROL,
                f"not back inside the envelope after {recovering:.0f} s of recovery "
                f"at t = {t_s:.1f} s",
                t_s,
            )
        cond = error_m > cfg.divergence_bound_m
        timer = self._far
        far = timer.held(t_s, cond) if cond or timer.since is not None else 0.0
        if far > cfg.divergence_time_s:
            return FlightOutcome(
                Outcome.DIVERGED,
                f"tracking error over {cfg.divergence_bound_m:.0f} m for {far:.0f} s "
                f"({error_m:.0f} m at t = {t_s:.1f} s)",
                t_s,
            )
        return None

    def exception_outcome(self, t_s: float, exc: BaseException) -> FlightOutcome:
        """What an exception that ended the loop means: a simulator that blew up on the
        ground crashed, one that diverged in the air (JSBSim's ``VehicleDiverged``:
        runaway rates) lost control; anything else is the ground station's error."""
        text = f"{type(exc).__name__}: {exc}"
        agl = self.last_height_agl_m
        if self.simulated and agl is not None and agl < 2.0 * self.config.crash_height_m + 1.0:
            return FlightOutcome(
                Outcome.CRASHED, f"hit the ground at t = {t_s:.1f} s ({text})", t_s
            )
        if self.simulated and type(exc).__name__ == "VehicleDiverged":
            return FlightOutcome(Outcome.LOST_CONTROL, f"at t = {t_s:.1f} s: {text}", t_s)
        return FlightOutcome(Outcome.ERROR, text, t_s)
