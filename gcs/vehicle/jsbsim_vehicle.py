"""The JSBSim aircraft behind the :class:`~gcs.core.vehicle.Vehicle` interface (DESIGN 6).

A Bixler-3-class model (``aircraft/bixler3``) flown by the PX4-like inner loop of
:mod:`gcs.vehicle.inner_loop` at the physics rate (120 Hz by default). The flight runner
sends :class:`~gcs.core.vehicle.AttitudeCommand` (paper ``u_c``) and reads
:class:`~gcs.core.vehicle.VehicleState` in the world frame (local ENU at the home point).

JSBSim works in feet, slugs and NED internally; every conversion happens here, and names
say which side of it a number is on.

Frames and conventions pinned here:

- Home ``(lat_deg, lon_deg, alt_m)``: geodetic WGS-84, altitude AMSL. JSBSim's world is
  shifted down by the home's altitude: its sea level is the field (flat terrain at 0),
  and its atmosphere is the ISA of the field (sea-level pressure and temperature set to
  the ISA values at the home's altitude, so density, pressure and temperature at every
  height above the field are the real ones to 1e-5). The reason is the turbulence:
  JSBSim 1.3.3 evaluates the MIL-F-8785C model at the altitude above *sea level*
  (``FGWinds::Run`` calls ``Turbulence(in.AltitudeASL)``), so over a field at 500 m the
  aircraft 50 m above it got the 1000-2000 ft blend of the low- and high-altitude models
  and over 1500 m the high-altitude one (sigma_w twice the low-altitude one and a
  vertical scale length ten times longer: minute-long up- and downdrafts). Shifted,
  the low-altitude intensities and scale lengths apply above the ground, as the
  specification means them. Positions are relative to the (shifted) home, so the world
  frame is unchanged; its horizontal scale differs by ``alt / R_earth`` (0.2 m in 1 km at
  1500 m).
- Wind: ``wind_from_deg`` is where the wind blows *from* (meteorological), clockwise from
  north. The air then moves towards ``wind_from_deg + 180``; JSBSim's
  ``atmosphere/psiw-rad`` is that "towards" direction, and ``wind_enu_m_s`` in the state is
  the velocity of the air (ground velocity minus air-relative velocity). A 2 m/s wind from
  45 deg (north-east) is ``wind_enu_m_s = (-1.41, -1.41, 0)``.
- :class:`~gcs.core.vehicle.InitialCondition` ``v_enu_m_s`` is the ground velocity, like the
  state's; the aircraft starts pointing along the air-relative velocity
  ``v_enu_m_s - wind`` (no sideslip), trimmed at that airspeed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import jsbsim
import numpy as np
import pymap3d

from gcs.aircraft.airframe import (
    DEFAULT_AIRFRAME,
    Airframe,
    AirframeError,
    JsbsimModel,
    load_airframe,
    resolve_jsbsim_model,
)
from gcs.core.frames import (
    heading_from_enu,
    ned_from_enu,
    ned_from_enu_f,
    rotation_from_euler,
)
from gcs.core.geodesy import R_enu_ecef
from gcs.core.jit import kernel
from gcs.core.vehicle import (
    AttitudeCommand,
    InitialCondition,
    LinkHealth,
    VehicleInfo,
    VehicleState,
)
from gcs.core.wind import Wind

from .inner_loop import InnerLoop, InnerLoopParams, ThrottleMap, update_step

FT_M = 0.3048
"""Metres per foot (exact)."""
LBF_N = 4.4482216152605
"""Newtons per pound-force."""
KT_M_S = 1852.0 / 3600.0
"""Metres per second per knot."""

PSF_PA = 47.880258980
"""Pascals per pound-force per square foot."""
ISA_T0_K = 288.15
ISA_P0_PA = 101325.0
ISA_LAPSE_K_M = 0.0065
ISA_PRESSURE_EXPONENT = 5.255877
"""``g / (R L)`` of the ISA troposphere."""

AIRCRAFT_MODEL = "bixler3"
PHYSICS_DT_MAX_S = 1.0 / 120.0
"""Largest physics step: the brushless motor model and the 40 rad/s roll mode need it."""

TurbulenceLevel = Literal["none", "light", "moderate", "severe"]

# MIL-F-8785C low-altitude turbulence: wind speed at 20 ft sets the intensity below
# 1000 ft (sigma_w = 0.1 W20); light 15 kt, moderate 30 kt, severe 45 kt. Above 2000 ft
# JSBSim uses the probability-of-exceedance curves instead, so the matching severity
# index is set too (3: 1e-2 light, 4: 1e-3 moderate, 6: 1e-5 severe); with the world
# shifted to the field (module docstring) those apply only 600 m above the ground.
MILSPEC_TURBULENCE: dict[str, tuple[float, int]] = {
    "none": (0.0, 0),
    "light": (15.0, 3),
    "moderate": (30.0, 4),
    "severe": (45.0, 6),
}

# JSBSim's atmosphere/turb-type: 3 = ttMilspec (MIL-STD-1797A Dryden form).
_TURB_TYPE_MILSPEC = 3
# simulation/do_simple_trim modes: 1 = full (straight flight), 5 = coordinated turn.
_TRIM_FULL = 1
_TRIM_TURN = 5
# Grid of the measured throttle map (thrust against airspeed and throttle); it reaches at
# least this far, further for an airframe that flies faster.
_THROTTLE_MAP_AIRSPEEDS_M_S = tuple(float(v) for v in range(6, 28, 2))
_THROTTLE_MAP_THROTTLES = tuple(round(0.05 * i, 2) for i in range(21))
# Divergence guards: body rates or airspeed beyond these are not flight any more.
_RATE_LIMIT_RAD_S = 60.0
_AIRSPEED_LIMIT_M_S = 120.0
_INTEGRATORS = (
    "simulation/integrator/rate/rotational",
    "simulation/integrator/rate/translational",
    "simulation/integrator/position/rotational",
    "simulation/integrator/position/translational",
)


class ModelLoadError(ValueError):
    """A JSBSim model that JSBSim does not load (bad XML, a missing engine file)."""


class VehicleDiverged(RuntimeError):  # noqa: N818 (name agreed with the flight runner)
    """The JSBSim model left the physically meaningful range (NaN, runaway rates).

    Raised instead of ever returning a state with NaN in it; the vehicle must be
    ``reset`` before it flies again.
    """


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of white noise added to the reported state (seeded).

    The inner loop flies on the true state, as PX4 flies on its own estimator; the noise
    models what the ground station sees.
    """

    position_m: float = 0.0
    velocity_m_s: float = 0.0
    attitude_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("position_m", "velocity_m_s", "attitude_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"SensorNoise.{name} must be finite and >= 0, got {v}")


@dataclass(frozen=True)
class TrimPoint:
    """The aircraft's trim at reset (air-relative, as JSBSim found it).

    Surface values are normalised inner-loop outputs (positive moment = positive,
    see :mod:`gcs.vehicle.inner_loop`).
    """

    airspeed_m_s: float
    alpha_rad: float
    roll_rad: float
    pitch_rad: float
    throttle: float
    thrust_n: float
    lift_to_drag: float
    aileron: float
    elevator: float
    rudder: float
    jsbsim_trimmed: bool
    """False if JSBSim's trimmer failed and the level-flight trim was used instead."""


def aircraft_root() -> Path:
    """Directory holding the built-in JSBSim aircraft (``<root>/bixler3/bixler3.xml``).

    Package data of :mod:`gcs.aircraft`, found with importlib.resources; the package must
    be installed as files on disk (a regular or editable install), which JSBSim needs to
    read them.
    """
    return default_model().root_dir


def default_model() -> JsbsimModel:
    """The JSBSim model of the default airframe (the Bixler-3)."""
    return resolve_jsbsim_model(AIRCRAFT_MODEL)


_QUIET_LOGGER = jsbsim.FGLogger()
#: A simulator's link never degrades: one value shared by every state.
_PERFECT_LINK = LinkHealth()


@contextmanager
def _quiet_jsbsim() -> Iterator[None]:
    """Silence JSBSim's console messages (load banner, trim reports) for this block.

    JSBSim's logger is per thread, so it is swapped for the duration and put back: other
    JSBSim users in the process keep theirs.
    """
    previous = jsbsim.get_logger()
    jsbsim.set_logger(_QUIET_LOGGER)
    try:
        yield
    finally:
        jsbsim.set_logger(previous)


def _new_fdm(dt_s: float, model: JsbsimModel | None = None) -> jsbsim.FGFDMExec:
    """Load the aircraft into a fresh FGFDMExec with output files and messages off."""
    model = model or default_model()
    with _quiet_jsbsim():
        # The startup banner is printed by the constructor; debug_lvl is JSBSim-global.
        jsbsim.FGJSBBase().debug_lvl = 0
        # Our model's folder as JSBSim's root, not the package's default: JSBSim finds
        # that only in a site-packages folder, which a vendored or path-installed copy
        # of it is not.
        fdm = jsbsim.FGFDMExec(str(model.root_dir))
        fdm.set_debug_level(0)
        # A model's <output> file is created when the model loads, before its output
        # can be switched off (below): into a folder that goes with this call, never
        # the user's working or aircraft folder.
        with tempfile.TemporaryDirectory(prefix="gcs-jsbsim-") as scratch:
            fdm.set_output_path(scratch)
            try:
                # From the XML's own folder, whatever its name: with the model's name
                # added to the path JSBSim wants NAME/NAME.xml, and a profile pointing
                # at m/bixler3.xml was refused ("could not load").
                ok = fdm.load_model_with_paths(
                    model.name,
                    str(model.aircraft_dir),
                    str(model.engine_dir),
                    str(model.systems_dir),
                    False,
                )
            except jsbsim.BaseError as exc:
                raise ModelLoadError(
                    f"JSBSim could not load {model.xml_path.name}: {exc}"
                ) from None
    if not ok:
        raise ModelLoadError(f"JSBSim could not load aircraft {model.name!r} from {model.xml_path}")
    # A model's default output writes CSV files next to the script (DESIGN 6).
    fdm.disable_output()
    fdm.set_dt(dt_s)
    return fdm


def _engine_count(fdm: jsbsim.FGFDMExec) -> int:
    return int(fdm.get_propulsion().get_num_engines())


def _total_thrust_n(fdm: jsbsim.FGFDMExec, n_engines: int) -> float:
    """Thrust of all the model's engines (N): a twin flies on both."""
    if n_engines <= 1:
        return fdm["propulsion/engine/thrust-lbs"] * LBF_N
    return sum(fdm[f"propulsion/engine[{i}]/thrust-lbs"] for i in range(n_engines)) * LBF_N


def _set_throttles(fdm: jsbsim.FGFDMExec, n_engines: int, throttle: float) -> None:
    """Every engine's throttle (JSBSim's ``fcs/throttle-cmd-norm`` is engine 0's only)."""
    fdm["fcs/throttle-cmd-norm"] = throttle
    for i in range(1, n_engines):
        fdm[f"fcs/throttle-cmd-norm[{i}]"] = throttle


def _zero_controls(fdm: jsbsim.FGFDMExec, n_engines: int) -> None:
    """Surfaces, pitch trim and every engine's throttle at zero: where a trim starts."""
    for name in (
        "fcs/aileron-cmd-norm",
        "fcs/elevator-cmd-norm",
        "fcs/rudder-cmd-norm",
        "fcs/pitch-trim-cmd-norm",
    ):
        fdm[name] = 0.0
    _set_throttles(fdm, n_engines, 0.0)


def _isa_pressure_pa(altitude_m: float) -> float:
    t_k = ISA_T0_K - ISA_LAPSE_K_M * altitude_m
    return ISA_P0_PA * (t_k / ISA_T0_K) ** ISA_PRESSURE_EXPONENT


def field_mixture(field_altitude_m: float) -> float:
    """The mixture lever of a piston engine flown from a field ``field_altitude_m`` high.

    JSBSim's piston engine burns at an equivalence ratio of ``1.3 x mixture x p0 / p``
    and makes no power beyond a fuel-air ratio of 0.125 (equivalence 1.84): full rich,
    right at sea level (1.3, the rich end of its full-efficiency band), is too rich
    higher up (half the power at 2500 m, none from about 3000 m). A pilot leans it; here
    it is leaned to 1.3 at the field, ``p / p0`` (1 at sea level, as before).
    """
    return min(1.0, _isa_pressure_pa(field_altitude_m) / ISA_P0_PA)


def _start_engines(
    fdm: jsbsim.FGFDMExec,
    model: JsbsimModel,
    field_altitude_m: float,
    pitch_deg: tuple[float, ...] | None = None,
) -> None:
    """Start a user's model's engines; the project's own electric models need nothing and
    are left exactly as they were flown before airframes existed.

    A piston engine starts stopped. Before JSBSim starts it (``propulsion/set-running``,
    which puts every mixture lever full rich), every variable-pitch propeller is held at
    a fixed blade angle, ``pitch_deg`` (:func:`_cruise_pitch`), else its finest: JSBSim's
    steady-state solver (its start, its trim and the throttle map all use it) steps a
    constant-speed governor half a second at a time, and the governor's hunting stalled
    the engines of the Cessna 182, the PA-28 and the Cessna 310 (JSBSim could not trim
    them, or the throttle map held no thrust up to 48 m/s). JSBSim's start leans each
    engine to ``1.3 x P / P_sl``, the pressure ratio of its own sea level; over a high
    field this module makes the field JSBSim's sea level (the module docstring), so that
    ratio is 1 and the start drowned the engine (the J-3 Cub's, from a 1500 m field): the
    engines are started in the standard atmosphere, then the field's is put back, and
    every mixture is leaned for the field (:func:`field_mixture`; full rich at 2500 m, the
    Cub's engine stopped at idle). The calls to ``run_ic`` carry the levers and the air
    into the engines' inputs.
    """
    if model.builtin:
        return
    n = _engine_count(fdm)
    _hold_pitch(fdm, n, pitch_deg)
    p_sl_psf = fdm["atmosphere/P-sl-psf"]
    delta_t_r = fdm["atmosphere/delta-T"]
    shifted = abs(p_sl_psf - ISA_P0_PA / PSF_PA) > 1e-6 or delta_t_r != 0.0
    if shifted:
        fdm["atmosphere/P-sl-psf"] = ISA_P0_PA / PSF_PA
        fdm["atmosphere/delta-T"] = 0.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1  # sets every mixture lever to 1: leaned after
    mixture = field_mixture(field_altitude_m)
    for i in range(n):
        fdm[f"fcs/mixture-cmd-norm[{i}]"] = mixture
    if shifted:
        fdm["atmosphere/P-sl-psf"] = p_sl_psf
        fdm["atmosphere/delta-T"] = delta_t_r
    fdm.run_ic()


def _propeller_nodes(fdm: jsbsim.FGFDMExec, n_engines: int) -> list[int]:
    """The engines that turn a variable-pitch propeller (JSBSim gives those a governor)."""
    pm = fdm.get_property_manager()
    return [
        i
        for i in range(n_engines)
        if pm.get_node(f"propulsion/engine[{i}]/constant-speed-mode") is not None
        and pm.get_node(f"propulsion/engine[{i}]/blade-angle") is not None
    ]


def _hold_pitch(fdm: jsbsim.FGFDMExec, n_engines: int, pitch_deg: tuple[float, ...] | None) -> None:
    """Every variable-pitch propeller in JSBSim's manual pitch mode, at ``pitch_deg[i]``
    (None: at its finest, where JSBSim starts it), with its lever full forward."""
    for k, i in enumerate(_propeller_nodes(fdm, n_engines)):
        fdm[f"fcs/advance-cmd-norm[{i}]"] = 1.0
        fdm[f"propulsion/engine[{i}]/constant-speed-mode"] = 0
        if pitch_deg is not None and k < len(pitch_deg):
            fdm[f"propulsion/engine[{i}]/blade-angle"] = pitch_deg[k]


#: Seconds the governor of a variable-pitch propeller is let settle (it takes about 3).
_GOVERNOR_SETTLE_S = 6.0


@functools.cache
def _cruise_pitch(
    model: JsbsimModel, altitude_m: float, airspeed_m_s: float
) -> tuple[float, ...] | None:
    """The blade angle each variable-pitch propeller of a user's model flies at: the one
    its own governor holds at full throttle, lever full forward (its highest rpm), at
    ``airspeed_m_s`` ``altitude_m`` AMSL (None: no such propeller, or no running engine).

    Found by stepping the governor in real time (1/120 s, where it is stable), the
    airframe frozen, in a JSBSim instance of its own. The aircraft then flies on a
    fixed-pitch propeller at that angle (the Cessna 182's: 24.6 deg at 55 m/s, 2400 rpm
    at full throttle): its thrust map and its trim hold, unlike those of the governor
    under JSBSim's steady-state solver (:func:`_start_engines`).
    """
    if model.builtin:
        return None
    fdm = _new_fdm(PHYSICS_DT_MAX_S, model)
    n = _engine_count(fdm)
    propellers = _propeller_nodes(fdm, n)
    if not propellers:
        return None
    with _quiet_jsbsim():
        fdm["ic/terrain-elevation-ft"] = 0.0
        fdm["ic/h-sl-ft"] = (altitude_m + 200.0) / FT_M
        fdm["ic/vt-fps"] = airspeed_m_s / FT_M
        fdm["ic/alpha-rad"] = 0.0
        fdm.run_ic()
        _start_engines(fdm, model, altitude_m)
        if not engines_running(fdm):
            return None
        _freeze_airframe(fdm)
        for i in propellers:
            fdm[f"propulsion/engine[{i}]/constant-speed-mode"] = 1
        _set_throttles(fdm, n, 1.0)
        for _ in range(round(_GOVERNOR_SETTLE_S / PHYSICS_DT_MAX_S)):
            fdm.run()
        if not engines_running(fdm):
            return None
        return tuple(float(fdm[f"propulsion/engine[{i}]/blade-angle"]) for i in propellers)


def engines_running(fdm: jsbsim.FGFDMExec) -> bool:
    """Whether every engine of the model runs."""
    return all(fdm[f"propulsion/engine[{i}]/set-running"] > 0.5 for i in range(_engine_count(fdm)))


def _freeze_airframe(fdm: jsbsim.FGFDMExec) -> None:
    """Switch JSBSim's four state integrators off (0 = none).

    Forces and the propeller's own spin-up still run; the airframe's position, attitude
    and velocities stay put.
    """
    for name in _INTEGRATORS:
        fdm[name] = 0


def check_model(model: JsbsimModel) -> None:
    """Load a model once, as a flight would; ModelLoadError with JSBSim's reason if not."""
    fdm = _new_fdm(PHYSICS_DT_MAX_S, model)
    if fdm.get_propulsion().get_num_engines() < 1:
        raise ModelLoadError(f"{model.xml_path.name} has no engine to fly on")


def measure_throttle_map(
    altitude_m: float,
    model: JsbsimModel | None = None,
    max_airspeed_m_s: float = 22.0,
    pitch_deg: tuple[float, ...] | None = None,
) -> ThrottleMap:
    """:func:`_measure_throttle_map` of a model (the default airframe's when None), on a
    grid of airspeeds reaching beyond ``max_airspeed_m_s``, its variable-pitch
    propellers held at ``pitch_deg`` (:func:`_cruise_pitch`)."""
    top = max(_THROTTLE_MAP_AIRSPEEDS_M_S[-1], 2.0 * math.ceil(max_airspeed_m_s / 2.0) + 4.0)
    speeds = tuple(float(v) for v in range(6, int(top) + 1, 2))
    return _measure_throttle_map(altitude_m, model or default_model(), speeds, pitch_deg)


@functools.cache
def _measure_throttle_map(
    altitude_m: float,
    model: JsbsimModel,
    airspeeds_m_s: tuple[float, ...],
    pitch_deg: tuple[float, ...] | None = None,
) -> ThrottleMap:
    """Steady thrust of the model's motor and propeller over airspeed and throttle.

    Measured from JSBSim itself, in a JSBSim instance of its own, with the airframe frozen
    (integrators off) at zero angle of attack and ``altitude_m`` AMSL, using the
    propulsion's steady-state solver; cached per altitude (callers round it to 100 m), as
    it depends only on the model. Takes about 0.1 s. The thrust is all the engines'
    (each throttle moved together), a user's model's engines started as for a flight
    (:func:`_start_engines`).
    """
    fdm = _new_fdm(PHYSICS_DT_MAX_S, model)
    prop = fdm.get_propulsion()
    n_engines = _engine_count(fdm)
    rows: list[tuple[float, ...]] = []
    with _quiet_jsbsim():
        for v in airspeeds_m_s:
            fdm["ic/terrain-elevation-ft"] = 0.0
            fdm["ic/h-sl-ft"] = (altitude_m + 200.0) / FT_M
            fdm["ic/vt-fps"] = v / FT_M
            fdm["ic/alpha-rad"] = 0.0
            fdm.run_ic()
            _start_engines(fdm, model, altitude_m, pitch_deg)
            _freeze_airframe(fdm)
            row = []
            for throttle in _THROTTLE_MAP_THROTTLES:
                _set_throttles(fdm, n_engines, throttle)
                fdm.run()  # loads the throttle into the engine's inputs
                prop.get_steady_state()
                row.append(_total_thrust_n(fdm, n_engines))
            rows.append(tuple(row))
    return ThrottleMap(airspeeds_m_s, _THROTTLE_MAP_THROTTLES, tuple(rows))


def inner_loop_params_of(airframe: Airframe) -> InnerLoopParams:
    """The simulated autopilot's gains of an airframe (trims are found at reset)."""
    return InnerLoopParams(**dataclasses.asdict(airframe.inner_loop))


_TWO_PI = 2.0 * math.pi
# What the inner loop reads from JSBSim every physics step, and writes.
_STEP_INPUTS = (
    "attitude/phi-rad",
    "attitude/theta-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/vt-fps",
)
_STEP_OUTPUTS = ("fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm")
#: :meth:`JsbsimVehicle._run`'s kit: the inputs' getters, the outputs' (and throttle's)
#: setters, the inner loop's memory, gains and inverse throttle table.
_StepKit = tuple[
    Callable[[], float],
    Callable[[], float],
    Callable[[], float],
    Callable[[], float],
    Callable[[], float],
    Callable[[], float],
    Callable[[float], object],
    Callable[[float], object],
    Callable[[float], object],
    Callable[[float], object],
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
]
_new_object = object.__new__
_empty = np.empty


def _no_force() -> float:
    """The force of a ground contact the model does not have."""
    return 0.0


@kernel
def _physics_step(
    roll_cmd_rad: float,
    pitch_cmd_rad: float,
    roll_rate_ff_rad_s: float,
    pitch_rate_ff_rad_s: float,
    thrust_cmd_n: float,
    roll_rad: float,
    pitch_rad: float,
    p_rad_s: float,
    q_rad_s: float,
    r_rad_s: float,
    vt_fps: float,
    dt_s: float,
    memory: np.ndarray,
    gains: np.ndarray,
    airspeeds_m_s: np.ndarray,
    inverse_thrust_n: np.ndarray,
    inverse_throttle: np.ndarray,
) -> tuple[bool, float, float, float, float]:
    """One physics step's control: the divergence check on JSBSim's state, then the inner
    loop (:func:`~gcs.vehicle.inner_loop.update_step`, its memory updated in place).

    Returns ``(diverged, aileron, elevator, rudder, throttle)`` with the surfaces in the
    model's signs (the aircraft's surfaces follow Beard & McLain's, elevator > 0 trailing
    edge down, rudder > 0 trailing edge left; the inner loop's are PX4's moment signs:
    elevator and rudder flip). Diverged: no outputs, the memory as it was.
    """
    v = vt_fps * FT_M
    if not math.isfinite(roll_rad + pitch_rad + p_rad_s + q_rad_s + r_rad_s + v) or (
        abs(p_rad_s) > _RATE_LIMIT_RAD_S
        or abs(q_rad_s) > _RATE_LIMIT_RAD_S
        or abs(r_rad_s) > _RATE_LIMIT_RAD_S
        or v > _AIRSPEED_LIMIT_M_S
    ):
        return (True, 0.0, 0.0, 0.0, 0.0)
    aileron, elevator, rudder, throttle = update_step(
        roll_cmd_rad,
        pitch_cmd_rad,
        roll_rate_ff_rad_s,
        pitch_rate_ff_rad_s,
        thrust_cmd_n,
        roll_rad,
        pitch_rad,
        p_rad_s,
        q_rad_s,
        r_rad_s,
        v,
        dt_s,
        memory,
        gains,
        airspeeds_m_s,
        inverse_thrust_n,
        inverse_throttle,
    )
    return (False, aileron, -elevator, -rudder, throttle)


@kernel
def _world_state(
    x_ecef_ft: float,
    y_ecef_ft: float,
    z_ecef_ft: float,
    v_north_fps: float,
    v_east_fps: float,
    v_down_fps: float,
    wind_north_fps: float,
    wind_east_fps: float,
    wind_down_fps: float,
    p_rad_s: float,
    q_rad_s: float,
    r_rad_s: float,
    roll_rad: float,
    pitch_rad: float,
    yaw_rad: float,
    vt_fps: float,
    agl_ft: float,
    fx_gear_lbs: float,
    fy_gear_lbs: float,
    fz_gear_lbs: float,
    home_ecef_m: np.ndarray,
    R_enu_ecef: np.ndarray,
    p_enu_m: np.ndarray,
    v_enu_m_s: np.ndarray,
    wind_enu_m_s: np.ndarray,
    omega_frd_rad_s: np.ndarray,
) -> tuple[bool, float, float, bool]:
    """JSBSim's state in the world frame: ``(finite, airspeed, height_agl,
    ground_contact)``, and the state's vectors written into the four arrays given (ENU
    from NED: east, north, up = e, n, -d). The caller allocates them: numpy arrays made
    in Python cost less than ones the kernel hands back.

    ENU from JSBSim's ECEF position (WGS-84, as pymap3d's geodetic2ecef of JSBSim's
    geodetic position to 0.1 mm) with the home rotation computed once: pymap3d's
    per-call cost (~30 us) would be most of a 50 Hz control step. ``finite``: the sum of
    the numbers the state is made of is, so each of them is.
    """
    dx = x_ecef_ft * FT_M - home_ecef_m[0]
    dy = y_ecef_ft * FT_M - home_ecef_m[1]
    dz = z_ecef_ft * FT_M - home_ecef_m[2]
    R = R_enu_ecef
    e = R[0, 0] * dx + R[0, 1] * dy + R[0, 2] * dz
    n = R[1, 0] * dx + R[1, 1] * dy + R[1, 2] * dz
    u = R[2, 0] * dx + R[2, 1] * dy + R[2, 2] * dz
    finite = math.isfinite(
        e
        + n
        + u
        + v_north_fps
        + v_east_fps
        + v_down_fps
        + wind_north_fps
        + wind_east_fps
        + wind_down_fps
        + p_rad_s
        + q_rad_s
        + r_rad_s
        + roll_rad
        + pitch_rad
        + yaw_rad
        + vt_fps
    )
    p_enu_m[0] = e
    p_enu_m[1] = n
    p_enu_m[2] = u
    v_enu_m_s[0] = v_east_fps * FT_M
    v_enu_m_s[1] = v_north_fps * FT_M
    v_enu_m_s[2] = -v_down_fps * FT_M
    wind_enu_m_s[0] = wind_east_fps * FT_M
    wind_enu_m_s[1] = wind_north_fps * FT_M
    wind_enu_m_s[2] = -wind_down_fps * FT_M
    omega_frd_rad_s[0] = p_rad_s
    omega_frd_rad_s[1] = q_rad_s
    omega_frd_rad_s[2] = r_rad_s
    on_ground = fx_gear_lbs != 0.0 or fy_gear_lbs != 0.0 or fz_gear_lbs != 0.0
    return finite, vt_fps * FT_M, agl_ft * FT_M, on_ground


class JsbsimVehicle:
    """JSBSim Bixler-3 with a PX4-like inner loop, implementing the Vehicle Protocol.

    ``step(dt_s)`` runs as many physics steps of ``dt_s`` (constructor) as fit, carrying
    the remainder to the next call so that simulated time never drifts. Raises
    :class:`VehicleDiverged` rather than ever returning NaN.
    """

    #: The JSBSim properties read and written every step, by name (bound once).
    _nodes: dict[str, jsbsim.FGPropertyNode]
    _step_kit: _StepKit

    def __init__(
        self,
        home: tuple[float, float, float],
        *,
        dt_s: float = PHYSICS_DT_MAX_S,
        wind_speed_m_s: float = 0.0,
        wind_from_deg: float = 0.0,
        turbulence: TurbulenceLevel = "none",
        sensor_noise: SensorNoise | None = None,
        seed: int = 0,
        inner_loop_params: InnerLoopParams | None = None,
        airframe: Airframe | None = None,
    ) -> None:
        """Load the aircraft; call :meth:`reset` before flying.

        Args:
            home: ``(lat_deg, lon_deg, alt_m_amsl)`` of the world frame's origin.
            dt_s: physics step, at most 1/120 s.
            wind_speed_m_s: steady wind speed.
            wind_from_deg: direction the wind blows from, clockwise from north.
            turbulence: MIL-F-8785C intensity, ``none|light|moderate|severe``.
            sensor_noise: noise on the reported state; ``None`` reports the truth.
            seed: seeds the turbulence and the sensor noise (same seed, same flight).
            inner_loop_params: gains and limits; trims are filled in at reset.
                Without them, the airframe's gains.
            airframe: the aircraft (its JSBSim model and inner-loop gains); None: the
                default airframe (the Bixler-3).
        """
        lat, lon, alt = (float(x) for x in home)
        if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(alt)):
            raise ValueError(f"home must be finite (lat, lon, alt), got {home}")
        if not -90.0 < lat < 90.0:
            raise ValueError(f"home latitude must be within (-90, 90) deg, got {lat}")
        if not (math.isfinite(dt_s) and 0.0 < dt_s <= PHYSICS_DT_MAX_S + 1e-12):
            raise ValueError(f"dt_s must be in (0, 1/120] s, got {dt_s}")
        if not (math.isfinite(wind_speed_m_s) and wind_speed_m_s >= 0.0):
            raise ValueError(f"wind_speed_m_s must be finite and >= 0, got {wind_speed_m_s}")
        if not math.isfinite(wind_from_deg):
            raise ValueError(f"wind_from_deg must be finite, got {wind_from_deg}")
        if turbulence not in MILSPEC_TURBULENCE:
            raise ValueError(
                f"turbulence must be one of {sorted(MILSPEC_TURBULENCE)}, got {turbulence!r}"
            )
        self._home = (lat, lon, alt)
        # JSBSim's world: sea level at the field (see the module docstring).
        self._sim_home = (lat, lon, 0.0)
        # As the kernel of state() takes them.
        self._home_ecef_m = np.array(pymap3d.geodetic2ecef(lat, lon, 0.0), dtype=np.float64)
        self._R_enu_ecef = np.array(R_enu_ecef(lat, lon), dtype=np.float64)
        self._dt_s = float(dt_s)
        self._turbulence: TurbulenceLevel = turbulence
        self._noise = sensor_noise
        self._seed = int(seed)
        self._airframe = airframe or load_airframe(DEFAULT_AIRFRAME)
        try:
            self._model = self._airframe.jsbsim()
        except AirframeError as exc:
            raise ModelLoadError(str(exc)) from None
        self._base_params = inner_loop_params or inner_loop_params_of(self._airframe)
        wind_enu = Wind(wind_speed_m_s, wind_from_deg).enu_m_s
        self._wind_enu_m_s = (float(wind_enu[0]), float(wind_enu[1]), 0.0)
        # The field to the nearest 100 m: the throttle map's altitude (cached per
        # altitude) and the mixture lever's (the same engine in both).
        self._engine_altitude_m = round(alt, -2)
        self._pitch_deg = _cruise_pitch(
            self._model, self._engine_altitude_m, self._airframe.envelope.cruise_airspeed_m_s
        )
        self._throttle_map = measure_throttle_map(
            self._engine_altitude_m,
            self._model,
            self._airframe.envelope.max_airspeed_m_s,
            self._pitch_deg,
        )
        self._fdm: jsbsim.FGFDMExec | None = _new_fdm(self._dt_s, self._model)
        self._n_engines = _engine_count(self._fdm)
        self._bind_properties()
        self._use_inner_loop(InnerLoop(self._base_params, self._throttle_map))
        self._trim: TrimPoint | None = None
        self._hold_cmd = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._cmd = self._hold_cmd
        self._mode = "UNINITIALISED"
        self._debt_s = 0.0
        self._rng = np.random.default_rng(self._seed)
        # The inner loop's inputs as state() read them last (attitude, body rates, true
        # airspeed in ft/s): the next physics step's, unless JSBSim has run or been
        # re-initialised since (then None).
        self._step_inputs: tuple[float, float, float, float, float, float] | None = None

    # -- Vehicle Protocol ---------------------------------------------------------------

    @property
    def info(self) -> VehicleInfo:
        return VehicleInfo(
            name="jsbsim",
            simulated=True,
            description=f"JSBSim {jsbsim.__version__}, {self._model.name} "
            f"({self._airframe.description or self._airframe.name})",
        )

    def connect(self) -> None:
        """Nothing to connect to: the model is loaded by the constructor."""
        self._require_fdm()

    def close(self) -> None:
        """Release the JSBSim instance; the vehicle cannot fly afterwards."""
        self._fdm = None
        self._nodes = {}
        self._step_inputs = None

    def reset(self, initial: InitialCondition) -> VehicleState:
        """Start airborne at ``initial``, trimmed, wind and turbulence on.

        JSBSim's trimmer runs in still air at the air-relative velocity (trim does not
        depend on a steady wind, and JSBSim's trimmer resets the wind to the initial
        condition's, which cannot be set through properties); the trimmed state is then
        re-initialised with the wind added to the ground velocity, so that the aircraft
        starts in equilibrium in the moving air mass. Banked starts use JSBSim's
        coordinated-turn trim. If JSBSim cannot trim (steep climbs), the level trim at
        the same airspeed is used and the inner loop settles the rest.
        """
        fdm = self._require_fdm()
        p_enu = np.asarray(initial.p_enu_m, dtype=float).reshape(3)
        v_enu = np.asarray(initial.v_enu_m_s, dtype=float).reshape(3)
        roll = float(initial.roll_rad)
        if not (np.all(np.isfinite(p_enu)) and np.all(np.isfinite(v_enu)) and math.isfinite(roll)):
            raise ValueError("initial condition must be finite")
        if abs(roll) > math.radians(60.0):
            raise ValueError(f"initial roll must be within +/-60 deg, got {math.degrees(roll)}")
        wind = np.array(self._wind_enu_m_s)
        # Not flyable until this reset has succeeded (a failed trim leaves JSBSim mid-way).
        self._trim = None
        self._step_inputs = None
        v_air = v_enu - wind
        airspeed = float(np.linalg.norm(v_air))
        env = self._airframe.envelope
        # With a hair of tolerance: a start at the envelope's minimum in wind comes out
        # of |v_ground - wind| a rounding error under it (a campaign's flight at 30 m/s
        # in 4 m/s of wind was refused "30.0 m/s is outside 30..75 m/s").
        slack = 1e-9 * env.max_airspeed_m_s
        if not env.min_airspeed_m_s - slack <= airspeed <= env.max_airspeed_m_s + slack:
            raise ValueError(
                f"initial airspeed |v - wind| = {airspeed:.1f} m/s is outside "
                f"{env.min_airspeed_m_s:g}..{env.max_airspeed_m_s:g} m/s "
                "(the airframe's minimum to maximum airspeed)"
            )
        heading = heading_from_enu(v_air[0], v_air[1])
        gamma = math.asin(max(-1.0, min(1.0, v_air[2] / airspeed)))
        lat, lon, alt = pymap3d.enu2geodetic(
            p_enu[0], p_enu[1], p_enu[2], *self._sim_home, deg=True
        )

        with _quiet_jsbsim():
            # Re-initialise every model (turbulence filter states, actuators, engine): a
            # plain run_ic keeps the Dryden filters' memory of the previous flight.
            fdm.reset_to_initial_conditions(0)
            self._apply_field_atmosphere()  # the reset put the standard one back
            fdm["atmosphere/turb-type"] = 0
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = 0.0
            fdm["atmosphere/turbulence/milspec/severity"] = 0
            # The trimmer starts from the current controls: the same start every reset
            # makes the same seed give the same flight to the last digit.
            _zero_controls(fdm, self._n_engines)
            trimmed = self._trim_at(
                float(lat), float(lon), float(alt), airspeed, heading, gamma, roll
            )
            if not trimmed:
                trimmed_level = self._trim_at(
                    float(lat), float(lon), float(alt), airspeed, heading, 0.0, 0.0
                )
                if not trimmed_level:
                    raise ValueError(f"JSBSim cannot trim the aircraft at {airspeed:.1f} m/s")
            trim = self._read_trim(jsbsim_trimmed=trimmed)
            # From here on the inner loop supplies the trims: the trimmer's pitch-trim
            # input goes back to zero and the surfaces take the trimmed deflections.
            fdm["fcs/pitch-trim-cmd-norm"] = 0.0
            self._write_surfaces(trim.aileron, trim.elevator, trim.rudder, trim.throttle)
            self._reinit_with_wind(wind)
            self._apply_turbulence()
            # One pass of the models with integration suspended (dt = 0): the air data
            # (airspeed, total wind) take the new wind without time or state moving.
            fdm.suspend_integration()
            fdm.run()
            fdm.resume_integration()

        self._trim = trim
        self._use_inner_loop(
            InnerLoop(
                replace(
                    self._base_params,
                    trim_aileron=trim.aileron,
                    trim_elevator=trim.elevator,
                    trim_rudder=trim.rudder,
                ),
                self._throttle_map,
            )
        )
        # No command yet: hold wings level at the trim's pitch and thrust.
        self._hold_cmd = (0.0, self._level_pitch_rad(trim), 0.0, 0.0, trim.thrust_n)
        self._cmd = self._hold_cmd
        self._mode = "STABILIZED"
        self._debt_s = 0.0
        self._rng = np.random.default_rng(self._seed)
        return self.state()

    def trim_check(
        self, airspeed_m_s: float, height_m: float, roll_rad: float = 0.0
    ) -> TrimPoint | None:
        """JSBSim's own trim of the aircraft, in still air: straight and level (``roll_rad``
        0) or in a coordinated level turn banked ``roll_rad``, ``height_m`` above home at
        ``airspeed_m_s`` (true). Its trim point, or None where JSBSim cannot trim it (no
        fallback, unlike :meth:`reset`). The vehicle must be reset before it flies."""
        fdm = self._require_fdm()
        if not (math.isfinite(airspeed_m_s) and airspeed_m_s > 0.0):
            raise ValueError(f"airspeed must be finite and > 0, got {airspeed_m_s}")
        self._trim = None
        self._step_inputs = None
        lat, lon, alt = pymap3d.enu2geodetic(0.0, 0.0, height_m, *self._sim_home, deg=True)
        with _quiet_jsbsim():
            fdm.reset_to_initial_conditions(0)
            self._apply_field_atmosphere()
            fdm["atmosphere/turb-type"] = 0
            _zero_controls(fdm, self._n_engines)
            ok = self._trim_at(
                float(lat), float(lon), float(alt), float(airspeed_m_s), 0.0, 0.0, roll_rad
            )
            return self._read_trim(jsbsim_trimmed=True) if ok else None

    @property
    def engines_running(self) -> bool:
        """Whether every engine of the model runs (after a reset or a trim check)."""
        return engines_running(self._require_fdm())

    def send(self, command: AttitudeCommand) -> None:
        """Store the command for the inner loop (applied from the next physics step)."""
        roll, pitch, p_ff, q_ff, thrust = values = (
            float(command.roll_rad),
            float(command.pitch_rad),
            float(command.roll_rate_rad_s),
            float(command.pitch_rate_rad_s),
            float(command.thrust_n),
        )
        isfinite = math.isfinite
        if not (
            isfinite(roll)
            and isfinite(pitch)
            and isfinite(p_ff)
            and isfinite(q_ff)
            and isfinite(thrust)
        ):
            raise ValueError(f"command must be finite, got {command}")
        self._cmd = values
        self._mode = "OFFBOARD"

    def step(self, dt_s: float) -> VehicleState:
        """Advance by ``dt_s`` seconds of simulated time (whole physics steps)."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s must be finite and >= 0, got {dt_s}")
        fdm = self._fdm
        if fdm is None:
            raise RuntimeError("vehicle is closed")
        if self._trim is None:
            raise RuntimeError("reset() the vehicle before stepping it")
        debt_s = self._debt_s + dt_s
        # A hair of tolerance so that 0.05 s is 6 steps of 1/120 s, not 5.
        n = int(debt_s / self._dt_s + 1e-6)
        debt_s -= n * self._dt_s
        self._debt_s = debt_s if debt_s > 0.0 else 0.0
        self._run(fdm, n)
        return self.state()

    def state(self) -> VehicleState:
        """Current state in the world frame (ENU at home), with sensor noise if configured."""
        if self._fdm is None:
            raise RuntimeError("vehicle is closed")
        (
            x_ft,
            y_ft,
            z_ft,
            vn,
            ve,
            vd,
            wn,
            we,
            wd,
            p,
            q,
            r,
            roll,
            pitch,
            psi,
            vt_fps,
            throttle,
            t_s,
            agl_ft,
            fx_gear_lbs,
            fy_gear_lbs,
            fz_gear_lbs,
        ) = [get() for get in self._state_getters]
        # The true ones (before any sensor noise), for the next physics step.
        self._step_inputs = (roll, pitch, p, q, r, vt_fps)
        p_enu = _empty(3)
        v_enu = _empty(3)
        wind_enu = _empty(3)
        omega = _empty(3)
        finite, airspeed, height_agl_m, on_ground = _world_state(
            x_ft,
            y_ft,
            z_ft,
            vn,
            ve,
            vd,
            wn,
            we,
            wd,
            p,
            q,
            r,
            roll,
            pitch,
            psi,
            vt_fps,
            agl_ft,
            fx_gear_lbs,
            fy_gear_lbs,
            fz_gear_lbs,
            self._home_ecef_m,
            self._R_enu_ecef,
            p_enu,
            v_enu,
            wind_enu,
            omega,
        )
        if not finite:
            raise VehicleDiverged(f"JSBSim state is not finite at t = {t_s:.3f} s")
        yaw = math.remainder(psi, _TWO_PI)
        if self._noise is not None:
            nz = self._noise
            rng = self._rng
            p_enu = p_enu + rng.normal(0.0, nz.position_m, 3)
            v_enu = v_enu + rng.normal(0.0, nz.velocity_m_s, 3)
            d_att = rng.normal(0.0, nz.attitude_rad, 3)
            roll += d_att[0]
            pitch += d_att[1]
            yaw = math.remainder(yaw + d_att[2], _TWO_PI)
        # Built field by field (every field of VehicleState, checked by the tests): the
        # frozen dataclass's __init__ sets each through object.__setattr__, 3 us a state.
        state = _new_object(VehicleState)
        state.__dict__.update(
            t_s=t_s,
            p_enu_m=p_enu,
            v_enu_m_s=v_enu,
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            omega_frd_rad_s=omega,
            airspeed_m_s=airspeed,
            wind_enu_m_s=wind_enu,
            throttle=throttle,
            mode=self._mode,
            armed=True,
            battery_fraction=None,
            link=_PERFECT_LINK,
            # JSBSim's terrain is flat at home's altitude (ic/terrain-elevation-ft).
            height_agl_m=height_agl_m,
            ground_contact=on_ground,
        )
        return state

    # -- extras --------------------------------------------------------------------------

    @property
    def trim(self) -> TrimPoint | None:
        """Trim found at the last :meth:`reset` (``None`` before the first)."""
        return self._trim

    @property
    def hold_command(self) -> AttitudeCommand:
        """The wings-level command at trim pitch and thrust that the vehicle holds by default."""
        roll, pitch, p_ff, q_ff, thrust = self._hold_cmd
        return AttitudeCommand(
            t_s=self._get("simulation/sim-time-sec"),
            roll_rad=roll,
            pitch_rad=pitch,
            roll_rate_rad_s=p_ff,
            pitch_rate_rad_s=q_ff,
            thrust_n=thrust,
        )

    @property
    def wind_enu_m_s(self) -> np.ndarray:
        """Steady wind: the velocity of the air mass over the ground, ENU, m/s."""
        return np.array(self._wind_enu_m_s)

    def set_wind(self, wind_enu_m_s: np.ndarray | tuple[float, float, float]) -> None:
        """Change the steady wind (ENU air velocity, m/s), as the point-mass vehicle does.

        In flight the new wind applies from the next physics step (a step change, felt
        as a gust); :meth:`reset` starts in equilibrium with it.
        """
        w = np.asarray(wind_enu_m_s, dtype=float).reshape(3)
        if not np.all(np.isfinite(w)):
            raise ValueError(f"wind must be finite, got {wind_enu_m_s}")
        self._wind_enu_m_s = (float(w[0]), float(w[1]), float(w[2]))
        self._step_inputs = None
        if self._fdm is not None and self._trim is not None:
            north, east, down = ned_from_enu_f(float(w[0]), float(w[1]), float(w[2]))
            self._fdm["atmosphere/wind-north-fps"] = north / FT_M
            self._fdm["atmosphere/wind-east-fps"] = east / FT_M
            self._fdm["atmosphere/wind-down-fps"] = down / FT_M

    @property
    def physics_dt_s(self) -> float:
        return self._dt_s

    @property
    def throttle_map(self) -> ThrottleMap:
        return self._throttle_map

    @property
    def inner_loop(self) -> InnerLoop:
        return self._inner

    # -- internals -----------------------------------------------------------------------

    @property
    def airframe(self) -> Airframe:
        return self._airframe

    def _require_fdm(self) -> jsbsim.FGFDMExec:
        if self._fdm is None:
            raise RuntimeError("vehicle is closed")
        return self._fdm

    def _bind_properties(self) -> None:
        """Look up property nodes once: a node read is ~0.1 us, a by-name read 0.2-0.6 us."""
        fdm = self._require_fdm()
        pm = fdm.get_property_manager()
        names = (
            "attitude/phi-rad",
            "attitude/theta-rad",
            "attitude/psi-rad",
            "velocities/p-rad_sec",
            "velocities/q-rad_sec",
            "velocities/r-rad_sec",
            "velocities/vt-fps",
            "velocities/v-north-fps",
            "velocities/v-east-fps",
            "velocities/v-down-fps",
            "position/lat-geod-deg",
            "position/long-gc-deg",
            "position/h-sl-meters",
            "atmosphere/total-wind-north-fps",
            "atmosphere/total-wind-east-fps",
            "atmosphere/total-wind-down-fps",
            "fcs/throttle-pos-norm",
            "fcs/aileron-cmd-norm",
            "fcs/elevator-cmd-norm",
            "fcs/rudder-cmd-norm",
            "fcs/throttle-cmd-norm",
            "simulation/sim-time-sec",
            "position/ecef-x-ft",
            "position/ecef-y-ft",
            "position/ecef-z-ft",
            "position/h-agl-ft",
        )
        nodes: dict[str, jsbsim.FGPropertyNode] = {}
        for name in names:
            node = pm.get_node(name)
            if node is None:
                raise RuntimeError(f"JSBSim property {name!r} missing")
            nodes[name] = node
        self._nodes = nodes
        # Every engine's throttle (a twin's second engine is fcs/throttle-cmd-norm[1]).
        throttles = [nodes["fcs/throttle-cmd-norm"]]
        for i in range(1, self._n_engines):
            node = pm.get_node(f"fcs/throttle-cmd-norm[{i}]")
            if node is None:
                raise RuntimeError(f"JSBSim property fcs/throttle-cmd-norm[{i}] missing")
            throttles.append(node)
        setters = tuple(node.set_double_value for node in throttles)
        self._set_throttle: Callable[[float], object]
        if len(setters) == 1:
            self._set_throttle = setters[0]
        else:

            def set_all(throttle: float) -> None:
                for set_one in setters:
                    set_one(throttle)

            self._set_throttle = set_all
        # A gear leg or a structure point touching the ground pushes on the airframe (a
        # model without one of the properties has no force there).
        ground_force_getters = tuple(
            node.get_double_value if (node := pm.get_node(name)) is not None else _no_force
            for name in ("forces/fbx-gear-lbs", "forces/fby-gear-lbs", "forces/fbz-gear-lbs")
        )
        self._state_getters = (
            *(
                nodes[name].get_double_value
                for name in (
                    "position/ecef-x-ft",
                    "position/ecef-y-ft",
                    "position/ecef-z-ft",
                    "velocities/v-north-fps",
                    "velocities/v-east-fps",
                    "velocities/v-down-fps",
                    "atmosphere/total-wind-north-fps",
                    "atmosphere/total-wind-east-fps",
                    "atmosphere/total-wind-down-fps",
                    "velocities/p-rad_sec",
                    "velocities/q-rad_sec",
                    "velocities/r-rad_sec",
                    "attitude/phi-rad",
                    "attitude/theta-rad",
                    "attitude/psi-rad",
                    "velocities/vt-fps",
                    "fcs/throttle-pos-norm",
                    "simulation/sim-time-sec",
                    "position/h-agl-ft",
                )
            ),
            *ground_force_getters,
        )

    def _use_inner_loop(self, inner: InnerLoop) -> None:
        """Fly with ``inner``; what a physics step needs, in the order :meth:`_run` takes it:
        JSBSim's inner-loop inputs and outputs, and the loop's memory, gains and inverse
        throttle table (looked up once, not every tick)."""
        self._inner = inner
        nodes = self._nodes
        get = {name: nodes[name].get_double_value for name in _STEP_INPUTS}
        put = {name: nodes[name].set_double_value for name in _STEP_OUTPUTS}
        airspeeds, inverse_thrust, inverse_throttle = inner.throttle_map.inverse_tables
        self._step_kit = (
            get["attitude/phi-rad"],
            get["attitude/theta-rad"],
            get["velocities/p-rad_sec"],
            get["velocities/q-rad_sec"],
            get["velocities/r-rad_sec"],
            get["velocities/vt-fps"],
            put["fcs/aileron-cmd-norm"],
            put["fcs/elevator-cmd-norm"],
            put["fcs/rudder-cmd-norm"],
            self._set_throttle,
            inner.memory,
            inner.gains,
            airspeeds,
            inverse_thrust,
            inverse_throttle,
        )

    def _get(self, name: str) -> float:
        return self._nodes[name].get_double_value()

    def _write_surfaces(
        self, aileron: float, elevator: float, rudder: float, throttle: float
    ) -> None:
        """Inner-loop outputs to the model's command properties.

        The aircraft's surfaces follow Beard & McLain's signs (elevator > 0 trailing edge
        down, rudder > 0 trailing edge left), the inner loop PX4's moment signs: elevator
        and rudder flip.
        """
        nodes = self._nodes
        nodes["fcs/aileron-cmd-norm"].set_double_value(aileron)
        nodes["fcs/elevator-cmd-norm"].set_double_value(-elevator)
        nodes["fcs/rudder-cmd-norm"].set_double_value(-rudder)
        self._set_throttle(throttle)

    def _run(self, fdm: jsbsim.FGFDMExec, n_steps: int) -> None:
        """The hot loop: inner loop plus one JSBSim step, ``n_steps`` times.

        A step's arithmetic is one kernel (:func:`_physics_step`), which carries the inner
        loop's memory in place; JSBSim's properties are read and written around it. The
        first step's inputs are the ones :meth:`state` read at the end of the last tick
        (nothing has run JSBSim since: whatever does clears them).
        """
        (
            get_phi,
            get_theta,
            get_p,
            get_q,
            get_r,
            get_vt,
            set_ail,
            set_ele,
            set_rud,
            set_thr,
            memory,
            gains,
            airspeeds,
            inverse_thrust,
            inverse_throttle,
        ) = self._step_kit
        roll_c, pitch_c, p_ff, q_ff, thrust_c = self._cmd
        dt = self._dt_s
        run = fdm.run
        step = _physics_step
        inputs = self._step_inputs
        self._step_inputs = None
        for _ in range(n_steps):
            if inputs is None:
                inputs = (get_phi(), get_theta(), get_p(), get_q(), get_r(), get_vt())
            phi, theta, p, q, r, vt_fps = inputs
            inputs = None
            diverged, aileron, elevator, rudder, throttle = step(
                roll_c,
                pitch_c,
                p_ff,
                q_ff,
                thrust_c,
                phi,
                theta,
                p,
                q,
                r,
                vt_fps,
                dt,
                memory,
                gains,
                airspeeds,
                inverse_thrust,
                inverse_throttle,
            )
            if diverged:
                self._trim = None  # must reset before flying again
                raise self._diverged(fdm, p, q, r, vt_fps * FT_M)
            set_ail(aileron)
            set_ele(elevator)
            set_rud(rudder)
            set_thr(throttle)
            run()

    @staticmethod
    def _diverged(
        fdm: jsbsim.FGFDMExec, p: float, q: float, r: float, airspeed_m_s: float
    ) -> VehicleDiverged:
        agl_m = fdm["position/h-agl-ft"] * FT_M
        where = "on hitting the ground" if agl_m < 1.0 else f"at {agl_m:.0f} m above ground"
        return VehicleDiverged(
            f"JSBSim diverged {where}: p, q, r = {p:.3g}, {q:.3g}, {r:.3g} rad/s, "
            f"airspeed {airspeed_m_s:.3g} m/s"
        )

    def _trim_at(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        airspeed_m_s: float,
        heading_rad: float,
        gamma_rad: float,
        roll_rad: float,
    ) -> bool:
        """Initial condition in still air and JSBSim's trim; True if the trim converged."""
        fdm = self._require_fdm()
        fdm["ic/terrain-elevation-ft"] = self._sim_home[2] / FT_M
        fdm["ic/lat-geod-deg"] = lat_deg
        fdm["ic/long-gc-deg"] = lon_deg
        fdm["ic/h-sl-ft"] = alt_m / FT_M
        # Every initial-condition input is written, so that nothing of the previous flight
        # (its alpha, its wind) seeds this trim.
        for name in ("atmosphere/wind-north-fps", "atmosphere/wind-east-fps"):
            fdm[name] = 0.0
        fdm["atmosphere/wind-down-fps"] = 0.0
        fdm["ic/alpha-rad"] = 0.0
        fdm["ic/vt-fps"] = airspeed_m_s / FT_M
        fdm["ic/beta-rad"] = 0.0
        fdm["ic/psi-true-rad"] = heading_rad
        fdm["ic/gamma-rad"] = gamma_rad
        fdm["ic/phi-rad"] = roll_rad
        fdm["ic/p-rad_sec"] = 0.0
        fdm["ic/q-rad_sec"] = 0.0
        fdm["ic/r-rad_sec"] = 0.0
        fdm.run_ic()
        _start_engines(fdm, self._model, self._engine_altitude_m, self._pitch_deg)
        try:
            fdm["simulation/do_simple_trim"] = _TRIM_TURN if abs(roll_rad) > 1e-3 else _TRIM_FULL
        except jsbsim.TrimFailureError:
            return False
        controls = (
            fdm["fcs/throttle-cmd-norm"],
            fdm["fcs/pitch-trim-cmd-norm"],
            fdm["fcs/aileron-cmd-norm"],
            fdm["fcs/rudder-cmd-norm"],
        )
        return all(math.isfinite(c) for c in controls)

    def _read_trim(self, *, jsbsim_trimmed: bool) -> TrimPoint:
        fdm = self._require_fdm()
        return TrimPoint(
            airspeed_m_s=fdm["velocities/vt-fps"] * FT_M,
            alpha_rad=fdm["aero/alpha-rad"],
            roll_rad=fdm["attitude/phi-rad"],
            pitch_rad=fdm["attitude/theta-rad"],
            throttle=fdm["fcs/throttle-cmd-norm"],
            thrust_n=_total_thrust_n(fdm, self._n_engines),
            lift_to_drag=fdm["forces/lod-norm"],
            aileron=fdm["fcs/aileron-cmd-norm"],
            elevator=-(fdm["fcs/pitch-trim-cmd-norm"] + fdm["fcs/elevator-cmd-norm"]),
            rudder=-fdm["fcs/rudder-cmd-norm"],
            jsbsim_trimmed=jsbsim_trimmed,
        )

    def _reinit_with_wind(self, wind_enu_m_s: np.ndarray) -> None:
        """Re-initialise the trimmed (still-air) state with the wind added.

        Keeps attitude, body rates and the air-relative velocity; the body-axis ground
        velocity becomes air velocity + wind. Then sets the atmosphere's steady wind.
        JSBSim's run_ic keeps the propeller's rpm, so thrust is continuous.
        """
        fdm = self._require_fdm()
        phi = fdm["attitude/phi-rad"]
        theta = fdm["attitude/theta-rad"]
        psi = fdm["attitude/psi-rad"]
        rates = (
            fdm["velocities/p-rad_sec"],
            fdm["velocities/q-rad_sec"],
            fdm["velocities/r-rad_sec"],
        )
        uvw_fps = np.array(
            [fdm["velocities/u-fps"], fdm["velocities/v-fps"], fdm["velocities/w-fps"]]
        )
        wind_ned_fps = ned_from_enu(np.asarray(wind_enu_m_s, dtype=float)) / FT_M
        R_frd_ned = rotation_from_euler(phi, theta, psi).T
        uvw_ground_fps = uvw_fps + R_frd_ned @ wind_ned_fps
        lat = fdm["position/lat-geod-deg"]
        lon = fdm["position/long-gc-deg"]
        h_ft = fdm["position/h-sl-ft"]
        fdm["ic/lat-geod-deg"] = lat
        fdm["ic/long-gc-deg"] = lon
        fdm["ic/h-sl-ft"] = h_ft
        # Angles before velocities: the body-velocity setters work in the body frame.
        fdm["ic/phi-rad"] = phi
        fdm["ic/theta-rad"] = theta
        fdm["ic/psi-true-rad"] = psi
        fdm["ic/u-fps"] = float(uvw_ground_fps[0])
        fdm["ic/v-fps"] = float(uvw_ground_fps[1])
        fdm["ic/w-fps"] = float(uvw_ground_fps[2])
        fdm["ic/p-rad_sec"] = rates[0]
        fdm["ic/q-rad_sec"] = rates[1]
        fdm["ic/r-rad_sec"] = rates[2]
        fdm.run_ic()
        # After run_ic: JSBSim's initialisation sets the atmosphere's wind from the
        # initial condition (zero here).
        fdm["atmosphere/wind-north-fps"] = float(wind_ned_fps[0])
        fdm["atmosphere/wind-east-fps"] = float(wind_ned_fps[1])
        fdm["atmosphere/wind-down-fps"] = float(wind_ned_fps[2])

    def _apply_field_atmosphere(self) -> None:
        """JSBSim's sea level is the field: its atmosphere is the ISA from the field up.

        The ISA troposphere at the home's altitude ``h``: ``T = T0 - L h``,
        ``P = P0 (T / T0)^(g / (R L))``, set as JSBSim's sea-level pressure and a
        temperature offset (Rankine); JSBSim's own lapse rate does the rest.
        """
        fdm = self._require_fdm()
        h = self._home[2]
        t_k = ISA_T0_K - ISA_LAPSE_K_M * h
        p_pa = ISA_P0_PA * (t_k / ISA_T0_K) ** ISA_PRESSURE_EXPONENT
        fdm["atmosphere/P-sl-psf"] = p_pa / PSF_PA
        fdm["atmosphere/delta-T"] = (t_k - ISA_T0_K) * 1.8

    def _apply_turbulence(self) -> None:
        fdm = self._require_fdm()
        w20_kt, severity = MILSPEC_TURBULENCE[self._turbulence]
        # A fresh generator from the seed at every reset: same seed, same gusts. JSBSim's
        # generator takes a seed of 0 as 1 (seeds 0 and 1 flew the same gusts), so the
        # seed is shifted by one: every seed gives gusts of its own.
        fdm["atmosphere/randomseed"] = self._seed + 1
        if severity == 0:
            fdm["atmosphere/turb-type"] = 0
            return
        fdm["atmosphere/turb-type"] = _TURB_TYPE_MILSPEC
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w20_kt * KT_M_S / FT_M
        fdm["atmosphere/turbulence/milspec/severity"] = severity

    @staticmethod
    def _level_pitch_rad(trim: TrimPoint) -> float:
        """Pitch of the wings-level hold: the trim's pitch if trimmed wings level, else alpha."""
        return trim.pitch_rad if abs(trim.roll_rad) < 1e-6 else trim.alpha_rad
