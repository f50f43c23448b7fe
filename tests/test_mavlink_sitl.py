"""The simulated PX4's parts without a socket: telemetry encoders against the PX4 vehicle's
decoders, the commander's mode logic, setpoint decoding, the battery."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.aircraft.thrust import LinearThrustMap
from gcs.core.vehicle import LinkHealth, VehicleState
from gcs.mavlink.endpoint import Message, mavlink
from gcs.mavlink.px4 import Px4Mode
from gcs.vehicle.px4.telemetry import Received, state_from
from gcs.vehicle.sitl import PX4_DEFAULT_HOME, SitlParams
from gcs.vehicle.sitl.battery import Battery
from gcs.vehicle.sitl.commander import Commander, Setpoint
from gcs.vehicle.sitl.commands import Command, mode_from_set_mode, setpoint_from
from gcs.vehicle.sitl.telemetry import (
    DEFAULT_RATES_HZ,
    ENCODERS,
    Snapshot,
    TelemetrySchedule,
    message_name,
)

MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def wire(msg: Message) -> Message:
    return MAV.decode(bytearray(msg.pack(MAV)))


def flying(p_enu_m=(120.0, -40.0, 95.0), **changes: object) -> VehicleState:
    values: dict[str, object] = {
        "t_s": 12.5,
        "p_enu_m": np.array(p_enu_m),
        "v_enu_m_s": np.array([3.0, 13.0, 1.0]),
        "roll_rad": 0.2,
        "pitch_rad": 0.05,
        "yaw_rad": 2.0,
        "omega_frd_rad_s": np.array([0.01, -0.02, 0.15]),
        "airspeed_m_s": 14.2,
        "wind_enu_m_s": np.array([3.0, -2.0, 0.0]),
        "throttle": 0.6,
    }
    values.update(changes)
    return VehicleState(**values)  # type: ignore[arg-type]


def test_every_streamed_message_has_an_encoder() -> None:
    # AUTOPILOT_VERSION comes on request only, as from PX4.
    assert set(ENCODERS) - set(DEFAULT_RATES_HZ) == {"AUTOPILOT_VERSION"}
    assert set(DEFAULT_RATES_HZ) <= set(ENCODERS)
    for name in ENCODERS:
        assert message_name(getattr(mavlink, f"MAVLINK_MSG_ID_{name}")) == name
    assert message_name(9999) == "MSG_ID_9999"


def test_telemetry_round_trip_through_the_px4_decoders() -> None:
    """What the simulator encodes in PX4's frames and units, the vehicle decodes back."""
    truth = flying()
    battery = Battery(2200.0)
    battery.drain(10.0, 360.0)  # 1000 mAh of 2200
    # The engine's throttle (truth.throttle, 0.6) is not what PX4 reports: VFR_HUD
    # carries the commanded throttle (its thrust setpoint), here 0.45.
    snapshot = Snapshot(truth, 12.5, PX4_DEFAULT_HOME, battery.reading(5.0), throttle_setpoint=0.45)
    latest: dict[str, Received] = {
        name: (wire(encode(MAV, snapshot)), 1.0) for name, encode in ENCODERS.items()
    }
    state = state_from(latest, PX4_DEFAULT_HOME, mode="AUTO.LOITER", armed=True, link=LinkHealth())
    assert state.t_s == pytest.approx(12.5)
    np.testing.assert_allclose(state.p_enu_m, truth.p_enu_m, atol=0.02)  # degE7, mm
    np.testing.assert_allclose(state.v_enu_m_s, truth.v_enu_m_s, atol=1e-5)  # float32
    for got, want in [
        (state.roll_rad, truth.roll_rad),
        (state.pitch_rad, truth.pitch_rad),
        (state.yaw_rad, truth.yaw_rad),
    ]:
        assert got == pytest.approx(want, abs=1e-5)
    np.testing.assert_allclose(state.omega_frd_rad_s, truth.omega_frd_rad_s, atol=1e-6)
    np.testing.assert_allclose(state.wind_enu_m_s, truth.wind_enu_m_s, atol=1e-6)
    assert state.airspeed_m_s == pytest.approx(14.2, abs=1e-5)
    assert state.throttle == pytest.approx(0.45)
    assert state.battery_fraction == pytest.approx(0.55)  # 1200 of 2200 mAh left
    hud = latest["VFR_HUD"][0]
    assert hud.heading == round(math.degrees(2.0))  # compass degrees, clockwise from north
    assert hud.climb == pytest.approx(1.0)
    glob = latest["GLOBAL_POSITION_INT"][0]
    assert glob.relative_alt == 95000 and glob.hdg == round(math.degrees(2.0) * 100.0)


def test_telemetry_schedule() -> None:
    schedule = TelemetrySchedule({"ATTITUDE": 10.0, "VFR_HUD": 1.0})
    heartbeat, due = schedule.take_due(100.0)
    assert heartbeat and sorted(due) == ["ATTITUDE", "VFR_HUD"]
    assert schedule.take_due(100.05) == (False, [])
    assert schedule.take_due(100.1) == (False, ["ATTITUDE"])
    schedule.set_interval("ATTITUDE", -1.0)  # off
    schedule.request("VFR_HUD")  # once, now
    assert schedule.take_due(100.5) == (False, ["VFR_HUD"])
    schedule.set_interval("ATTITUDE", 0.0)  # back to the default rate
    assert schedule.take_due(101.0) == (True, ["VFR_HUD", "ATTITUDE"])
    assert schedule.streams("VFR_HUD") and not schedule.streams("SCALED_IMU")


# DO_SET_MODE's (main, sub) as PX4 defines them, and the mode each names.
SET_MODES = [
    ((6, 0), Px4Mode.OFFBOARD),
    ((6, 3), Px4Mode.OFFBOARD),  # a stale sub mode outside AUTO is ignored
    ((4, 3), Px4Mode.AUTO_LOITER),
    ((4, 5), Px4Mode.AUTO_RTL),
    ((4, 0), None),  # AUTO needs its sub mode
    ((9, 0), None),
    ((260, 0), None),  # not a byte: not a mode, not main mode 4
]


@pytest.mark.parametrize(("params", "mode"), SET_MODES)
def test_mode_from_set_mode(params: tuple[int, int], mode: Px4Mode | None) -> None:
    assert mode_from_set_mode(*params) is mode


class Texts:
    def __init__(self) -> None:
        self.texts: list[tuple[int, str]] = []

    def __call__(self, severity: int, text: str) -> None:
        self.texts.append((severity, text))


def commander(**params: object) -> tuple[Commander, Texts]:
    texts = Texts()
    c = Commander(SitlParams(**params), LinearThrustMap(), texts)  # type: ignore[arg-type]
    c.enter_hold(Px4Mode.AUTO_LOITER, flying(), 0.0, "start")
    return c, texts


def setpoint(t_s: float, roll_rad: float = 0.3, throttle: float | None = 0.5) -> Setpoint:
    return Setpoint(roll_rad, 0.05, 1.0, 0.0, 0.0, throttle, t_s)


def test_offboard_needs_a_setpoint_younger_than_com_of_loss_t() -> None:
    """PX4's offboardCheck: one setpoint is enough if it is fresh; a stale one is not."""
    c, texts = commander(com_of_loss_t_s=1.0)
    state = flying()
    rejected = mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # PX4's answer, not DENIED
    assert c.request_mode(Px4Mode.OFFBOARD, state, 10.0) == rejected
    assert texts.texts[-1][1] == "Switching to Offboard is currently not available"
    c.receive_setpoint(setpoint(8.8))  # 1.2 s old at 10.0
    assert c.request_mode(Px4Mode.OFFBOARD, state, 10.0) == rejected
    c.receive_setpoint(setpoint(9.8))  # one setpoint, 0.2 s old
    assert c.request_mode(Px4Mode.OFFBOARD, state, 10.0) == mavlink.MAV_RESULT_ACCEPTED
    assert c.mode is Px4Mode.OFFBOARD and c.loiter_target is None
    command = c.command(state, 0.01)
    assert (command.roll_rad, command.yaw_rad) == (0.3, 1.0)
    assert command.thrust_n == pytest.approx(0.5 * 4.3)  # throttle through the thrust map
    assert c.throttle_setpoint == pytest.approx(0.5)  # what VFR_HUD reports
    # Thrust ignored: the throttle commanded last stays (not the engine's, 0.6).
    c.receive_setpoint(setpoint(10.0, throttle=None))
    assert c.command(state, 0.01).thrust_n == pytest.approx(0.5 * 4.3)
    assert c.throttle_setpoint == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("action", "centre", "altitude_m", "text"),
    [
        (Px4Mode.AUTO_LOITER, (120.0, -40.0), 95.0, "switching to Hold"),
        (Px4Mode.AUTO_RTL, (0.0, 0.0), 95.0, "switching to Return"),
    ],
)
def test_setpoint_loss_runs_com_obl_rc_act(
    action: Px4Mode, centre: tuple[float, float], altitude_m: float, text: str
) -> None:
    c, texts = commander(com_obl_rc_act=action, com_of_loss_t_s=1.0)
    state = flying()
    for t in (9.2, 9.5, 9.8):
        c.receive_setpoint(setpoint(t))
    c.request_mode(Px4Mode.OFFBOARD, state, 10.0)
    c.check_offboard_loss(state, 10.7)  # 0.9 s after the last setpoint: still OFFBOARD
    assert c.mode is Px4Mode.OFFBOARD
    c.check_offboard_loss(state, 10.9)
    assert c.mode is action
    target = c.loiter_target
    assert target is not None and target.centre_enu_m == centre
    assert target.altitude_m == altitude_m and target.radius_m == 80.0 and target.clockwise
    assert texts.texts[-1] == (mavlink.MAV_SEVERITY_WARNING, f"Failsafe: offboard lost, {text}")
    assert [mode for _, mode, _ in c.mode_log] == ["AUTO.LOITER", "OFFBOARD", action.value]


@pytest.mark.parametrize(
    ("value", "mode", "armed"),
    [(5, Px4Mode.AUTO_LOITER, True), (3, Px4Mode.AUTO_RTL, True), (0, Px4Mode.AUTO_RTL, True),
     (7, Px4Mode.AUTO_LOITER, False)],
)  # fmt: skip
def test_the_loss_action_follows_com_obl_rc_act_as_set(
    value: int, mode: Px4Mode, armed: bool
) -> None:
    """PARAM_SET of COM_OBL_RC_ACT changes what setpoint loss does (PX4's numbering:
    5 Hold, 3 Return, 0 Position needs RC it has not, 7 Disarm stops the motor)."""
    c, texts = commander()
    c.table.set("COM_OBL_RC_ACT", value)
    c.table.set("COM_OF_LOSS_T", 0.5)
    state = flying()
    c.receive_setpoint(setpoint(9.9))
    assert c.request_mode(Px4Mode.OFFBOARD, state, 10.0) == mavlink.MAV_RESULT_ACCEPTED
    c.check_offboard_loss(state, 10.3)
    assert c.mode is Px4Mode.OFFBOARD
    c.check_offboard_loss(state, 10.5)
    assert (c.mode, c.armed) == (mode, armed)
    assert texts.texts[-1][1].startswith("Failsafe: offboard lost")


def test_datalink_loss_runs_nav_dll_act_once() -> None:
    c, texts = commander()
    state = flying()
    c.check_datalink_loss(state, 1.0, 30.0)  # NAV_DLL_ACT 0: disabled, as PX4's default
    assert c.mode is Px4Mode.AUTO_LOITER and not texts.texts
    c.table.set("NAV_DLL_ACT", 2)
    c.check_datalink_loss(state, 1.0, None)  # no GCS ever: nothing is lost
    c.check_datalink_loss(state, 1.0, 9.0)  # under COM_DL_LOSS_T (10 s)
    assert c.mode is Px4Mode.AUTO_LOITER
    c.check_datalink_loss(state, 2.0, 10.5)
    assert c.mode is Px4Mode.AUTO_RTL
    assert texts.texts[-1][1] == "Failsafe: no connection to the GCS, switching to Return"
    c.request_mode(Px4Mode.AUTO_LOITER, state, 3.0)
    c.check_datalink_loss(state, 3.0, 11.0)  # once per loss
    assert c.mode is Px4Mode.AUTO_LOITER


def test_commands_read_nan_as_unset() -> None:
    """MAVSDK sends NaN in every unused parameter; COMMAND_INT carries x, y, z."""
    nan = math.nan
    long_msg = wire(MAV.command_long_encode(1, 1, 400, 0, 1.0, nan, nan, nan, nan, nan, nan))
    command = Command.from_message(long_msg)
    assert command.params == (1.0, None, None, None, None, None, None)
    assert command.param(2) == 0.0 and command.param(2, 7.0) == 7.0
    int_msg = wire(
        MAV.command_int_encode(1, 1, 6, 179, 0, 0, nan, 0, 0, 0, 473977420, 85455940, 5.0)
    )
    # x, y in degrees, as PX4 reads COMMAND_INT (degE7 / 1e7); INT32_MAX for both is unset.
    assert Command.from_message(int_msg).params == (
        None, 0.0, 0.0, 0.0, pytest.approx(47.397742), pytest.approx(8.545594), 5.0,
    )  # fmt: skip
    unused = 2**31 - 1
    no_xy = wire(MAV.command_int_encode(1, 1, 0, 176, 0, 0, 1.0, 4, 3, 0, unused, unused, 0.0))
    assert Command.from_message(no_xy).params[4:6] == (None, None)


def test_return_climbs_to_rtl_return_alt() -> None:
    c, _ = commander()
    low = flying(p_enu_m=(300.0, 200.0, 30.0))
    assert c.request_mode(Px4Mode.AUTO_RTL, low, 5.0) == mavlink.MAV_RESULT_ACCEPTED
    target = c.loiter_target
    assert target is not None and target.centre_enu_m == (0.0, 0.0)
    assert target.altitude_m == 60.0


def test_modes_the_simulator_refuses() -> None:
    c, texts = commander()
    state = flying()
    rejected = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert c.request_mode(Px4Mode.POSCTL, state, 1.0) == rejected
    assert texts.texts[-1][1] == "No manual control input"
    assert c.request_mode(Px4Mode.AUTO_MISSION, state, 1.0) == rejected
    assert texts.texts[-1][1] == "AUTO.MISSION is not simulated"
    assert c.mode is Px4Mode.AUTO_LOITER


def test_disarming_in_the_air_needs_force() -> None:
    c, texts = commander()
    accepted = mavlink.MAV_RESULT_ACCEPTED
    assert c.request_arming(arm=True, forced=False) == accepted  # armed already: no change
    rejected = mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # PX4's commander, not DENIED
    assert c.request_arming(arm=False, forced=False) == rejected
    assert c.armed and texts.texts[-1][1] == "Disarming denied: not landed"
    assert c.request_arming(arm=False, forced=True) == accepted
    assert not c.armed
    assert c.command(flying(), 0.01).thrust_n == 0.0  # motor off
    assert c.throttle_setpoint == 0.0
    assert c.request_arming(arm=False, forced=False) == accepted  # disarmed already
    assert c.request_arming(arm=True, forced=False) == accepted


def attitude_target(type_mask: int, q: list[float], thrust: float = 0.5) -> Message:
    return wire(MAV.set_attitude_target_encode(0, 1, 1, type_mask, q, 0.1, -0.2, 0.3, thrust))


def test_setpoint_decoding_honours_the_ignore_bits() -> None:
    state = flying()
    s = math.sqrt(0.5)
    sp = setpoint_from(attitude_target(4, [s, 0.0, 0.0, s]), state, 3.0)
    assert sp is not None
    assert (sp.roll_rad, sp.pitch_rad, sp.yaw_rad) == pytest.approx((0.0, 0.0, math.pi / 2))
    assert (sp.roll_rate_rad_s, sp.pitch_rate_rad_s, sp.throttle) == pytest.approx((0.1, -0.2, 0.5))
    assert sp.received_sim_s == 3.0
    mask = (
        mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
        | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
        | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
    )
    kept = setpoint_from(attitude_target(mask, [s, 0.0, 0.0, s]), state, 3.0)
    assert kept is not None
    assert (kept.roll_rad, kept.pitch_rad, kept.yaw_rad) == (0.2, 0.05, 2.0)  # the aircraft's
    assert (kept.roll_rate_rad_s, kept.throttle) == (0.0, None)
    assert setpoint_from(attitude_target(4, [0.0, 0.0, 0.0, 0.0]), state, 3.0) is None
    assert setpoint_from(attitude_target(4, [1.0, 0.0, 0.0, 0.0], math.nan), state, 3.0) is None


def test_battery_drains_with_throttle() -> None:
    battery = Battery(2200.0)
    full = battery.reading(Battery.current_a(0.0, armed=True))
    assert (full.remaining, full.voltage_mv, full.current_ca) == (1.0, 12600, 50)
    assert Battery.current_a(1.0, armed=True) == pytest.approx(12.5)
    assert Battery.current_a(1.0, armed=False) == pytest.approx(0.1)
    battery.drain(11.0, 360.0)  # 1100 mAh: half
    half = battery.reading(11.0)
    assert half.remaining == pytest.approx(0.5) and half.voltage_mv == 11550
    battery.drain(50.0, 3600.0)
    assert battery.reading(0.0).remaining == 0.0  # never below empty
