"""The flight envelope and its protection (an addition to the paper, as TECS and PX4's
fixed-wing position controller have it).

The paper's controller tracks position; nothing in it keeps the aircraft flying when the
reference asks for more than the airframe can give (a gust at low speed, a climb the
motor cannot power, a field high above sea level where the stall is faster). Here:

- :class:`EnvelopeLimits` is the envelope, in one place: stall speed at the field's air
  density, bank, pitch and load-factor limits, and where recovery starts and ends. It is
  built from :class:`~gcs.aircraft.aero.AircraftParams` (:meth:`EnvelopeLimits.from_aircraft`,
  over a field: :func:`aircraft_over_field`), so an airframe profile feeds it by feeding
  the aircraft parameters.
- :class:`EnvelopeGuard` decides, each control step, which mode the controller flies in:
  ``normal`` (track the path), ``airspeed`` (within a margin above the stall: airspeed
  has priority, the bank and load factor shrink with the lift available and the flight
  path gives way, as TECS trades height for speed), or ``recovery`` (the state left the
  envelope: wings level, pitch for airspeed, full power when slow, until it is back
  inside with a margin; the flight then rejoins the mission on a planned leg).

The outcome of a flight that does not come back (stalled for over a second, attitude
beyond the envelope) is decided by the flight runner from the same limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

from gcs.aircraft.aero import AircraftParams
from gcs.core.atmosphere import isa_density_kg_m3


def aircraft_over_field(aircraft: AircraftParams, altitude_amsl_m: float) -> AircraftParams:
    """``aircraft`` in the ISA air of a field at ``altitude_amsl_m``: the stall speed (true
    airspeed) grows as ``sqrt(rho0 / rho)``, 8 % at 1500 m, and lift and thrust need
    more angle of attack and throttle."""
    return replace(aircraft, air_density_kg_m3=isa_density_kg_m3(altitude_amsl_m))


class EnvelopeMode(StrEnum):
    """What the controller gives priority to at a step."""

    NORMAL = "normal"
    """Inside the envelope: track the reference."""
    AIRSPEED = "airspeed"
    """Within the margin above the stall: airspeed first, then height, then path."""
    RECOVERY = "recovery"
    """Outside the envelope: wings level, pitch for airspeed; the path waits."""


@dataclass(frozen=True)
class EnvelopeLimits:
    """The flight envelope of one aircraft over one field.

    Speeds are true airspeeds (what the simulators and PX4's TAS report), so the stall
    speed grows with the field's altitude: ``V_s(h) = V_s0 sqrt(rho0 / rho(h))``.
    """

    stall_speed_m_s: float
    """1 g stall speed (true airspeed) at the field's air density."""
    cruise_airspeed_m_s: float = 14.0
    airspeed_margin_ratio: float = 1.3
    """Below ``margin x V_s`` airspeed has priority (PX4's FW_AIRSPD_MIN sits there)."""
    lift_margin_ratio: float = 1.2
    """The load factor asked for stays below ``(V / V_s)^2 / this``: a lift (angle of
    attack) margin, so a turn never stalls the wing at low speed."""
    bank_limit_rad: float = math.radians(45.0)
    pitch_max_rad: float = math.radians(25.0)
    pitch_min_rad: float = math.radians(-25.0)
    load_factor_max: float = 2.5
    # Recovery starts beyond these (well outside what the controller ever commands) ...
    recovery_bank_rad: float = math.radians(60.0)
    recovery_pitch_max_rad: float = math.radians(35.0)
    recovery_pitch_min_rad: float = math.radians(-35.0)
    recovery_stall_ratio: float = 1.08
    """Recovery starts below ``this x V_s``."""
    # ... and ends once the state is back inside these for ``recovery_hold_s``.
    recovered_bank_rad: float = math.radians(20.0)
    recovered_pitch_rad: float = math.radians(15.0)
    recovered_airspeed_ratio: float = 1.35
    recovery_hold_s: float = 1.0
    # Recovery commands: pitch for airspeed, within these.
    recovery_pitch_cmd_max_rad: float = math.radians(8.0)
    recovery_pitch_cmd_min_rad: float = math.radians(-15.0)
    recovery_pitch_per_m_s: float = math.radians(3.0)
    # The flight's end (judged by the runner): lost control.
    stall_time_s: float = 1.0
    """Below the stall speed for longer than this: lost control."""
    lost_bank_rad: float = math.radians(80.0)
    lost_pitch_rad: float = math.radians(50.0)
    lost_attitude_time_s: float = 3.0
    """Attitude beyond the lost-control limits for longer than this: lost control."""
    recovery_time_max_s: float = 20.0
    """In recovery for longer than this without coming back: lost control."""

    @classmethod
    def from_aircraft(cls, aircraft: AircraftParams, **overrides: float) -> EnvelopeLimits:
        """The envelope of ``aircraft`` in air of ``aircraft.air_density_kg_m3`` (see
        :func:`aircraft_over_field` for a field above sea level)."""
        return cls(
            stall_speed_m_s=aircraft.stall_speed_m_s,
            cruise_airspeed_m_s=aircraft.cruise_airspeed_m_s,
            **overrides,
        )

    @property
    def airspeed_min_m_s(self) -> float:
        """Below this airspeed has priority over the path."""
        return self.airspeed_margin_ratio * self.stall_speed_m_s

    def load_factor_available(self, airspeed_m_s: float) -> float:
        """The largest load factor to ask for at ``airspeed_m_s`` (lift margin kept), >= 1."""
        ratio = max(airspeed_m_s, 0.0) / self.stall_speed_m_s
        return max(1.0, min(self.load_factor_max, ratio * ratio / self.lift_margin_ratio))

    def bank_available_rad(self, airspeed_m_s: float) -> float:
        """The bank of a level turn at the load factor available, within the bank limit."""
        n = self.load_factor_available(airspeed_m_s)
        return min(self.bank_limit_rad, math.acos(min(1.0, 1.0 / n)))

    def recovery_pitch_rad(self, airspeed_m_s: float, trim_pitch_rad: float) -> float:
        """Pitch for airspeed: below the margin nose down, above cruise a little up."""
        target = 0.5 * (self.airspeed_min_m_s + self.cruise_airspeed_m_s)
        pitch = trim_pitch_rad + self.recovery_pitch_per_m_s * (airspeed_m_s - target)
        return min(self.recovery_pitch_cmd_max_rad, max(self.recovery_pitch_cmd_min_rad, pitch))

    def outside(self, airspeed_m_s: float, roll_rad: float, pitch_rad: float) -> str:
        """Why the state is outside the envelope (recovery starts), or ``""``."""
        if airspeed_m_s < self.recovery_stall_ratio * self.stall_speed_m_s:
            return (
                f"airspeed {airspeed_m_s:.1f} m/s under {self.recovery_stall_ratio:.2f} x "
                f"stall ({self.stall_speed_m_s:.1f} m/s)"
            )
        if abs(roll_rad) > self.recovery_bank_rad:
            limit_deg = math.degrees(self.recovery_bank_rad)
            return f"bank {math.degrees(roll_rad):.0f} deg beyond +/-{limit_deg:.0f}"
        if not self.recovery_pitch_min_rad <= pitch_rad <= self.recovery_pitch_max_rad:
            return f"pitch {math.degrees(pitch_rad):.0f} deg outside the envelope"
        return ""

    def recovered(self, airspeed_m_s: float, roll_rad: float, pitch_rad: float) -> bool:
        """Back inside with a margin (recovery may end once this has held a while)."""
        return (
            airspeed_m_s >= self.recovered_airspeed_ratio * self.stall_speed_m_s
            and abs(roll_rad) <= self.recovered_bank_rad
            and abs(pitch_rad) <= self.recovered_pitch_rad
        )


@dataclass(frozen=True)
class ModeChange:
    """The guard switched modes at ``t_s``; ``reason`` says why."""

    t_s: float
    before: EnvelopeMode
    after: EnvelopeMode
    reason: str


class EnvelopeGuard:
    """Chooses the controller's mode each step, with hysteresis (see the module docstring)."""

    def __init__(self, limits: EnvelopeLimits) -> None:
        self.limits = limits
        self.mode = EnvelopeMode.NORMAL
        self._inside_since: float | None = None
        self.changes: list[ModeChange] = []
        """Mode changes not yet taken by :meth:`take_changes` (the runner logs them)."""

    def reset(self) -> None:
        self.mode = EnvelopeMode.NORMAL
        self._inside_since = None

    def update(
        self, t_s: float, airspeed_m_s: float, roll_rad: float, pitch_rad: float
    ) -> EnvelopeMode:
        lim = self.limits
        before = self.mode
        reason = ""
        if self.mode is EnvelopeMode.RECOVERY:
            if lim.recovered(airspeed_m_s, roll_rad, pitch_rad):
                if self._inside_since is None:
                    self._inside_since = t_s
                elif t_s - self._inside_since >= lim.recovery_hold_s:
                    self.mode = EnvelopeMode.NORMAL
                    reason = f"back inside the envelope at {airspeed_m_s:.1f} m/s"
            else:
                self._inside_since = None
        else:
            why = lim.outside(airspeed_m_s, roll_rad, pitch_rad)
            if why:
                self.mode, reason = EnvelopeMode.RECOVERY, why
                self._inside_since = None
            elif airspeed_m_s < lim.airspeed_min_m_s:
                if self.mode is EnvelopeMode.NORMAL:
                    self.mode = EnvelopeMode.AIRSPEED
                    reason = f"airspeed {airspeed_m_s:.1f} m/s under {lim.airspeed_min_m_s:.1f} m/s"
            elif self.mode is EnvelopeMode.AIRSPEED and airspeed_m_s > lim.airspeed_min_m_s + 0.5:
                self.mode = EnvelopeMode.NORMAL
                reason = f"airspeed {airspeed_m_s:.1f} m/s"
        if self.mode is not before:
            self.changes.append(ModeChange(t_s, before, self.mode, reason))
        return self.mode

    def take_changes(self) -> list[ModeChange]:
        out, self.changes = self.changes, []
        return out


__all__ = [
    "EnvelopeGuard",
    "EnvelopeLimits",
    "EnvelopeMode",
    "ModeChange",
    "aircraft_over_field",
    "isa_density_kg_m3",
]
