"""Modes, OFFBOARD, link loss and state over real UDP on loopback against the simulator.

The tests wait for what must happen (with deadlines long enough for a loaded machine)
and check the order of events and where things ended up; how quickly the ground station
notices a lost link or PX4 falls back to Hold is a matter of its timeouts and of the
machine, not something a test on a shared machine can pin down.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
from pymavlink import mavutil

from gcs.core.frames import euler_from_quat_wxyz, quat_wxyz_from_euler
from gcs.core.vehicle import AttitudeCommand, Vehicle, VehicleState
from gcs.mavlink import CommandError, GcsLink, Px4Mode
from gcs.mavlink.endpoint import mavlink
from gcs.mavlink.relay import UdpRelay
from gcs.vehicle.pointmass import PointMassVehicle
from gcs.vehicle.px4.system import VehicleEvent
from gcs.vehicle.px4.vehicle import MavlinkVehicle, OffboardError
from gcs.vehicle.sitl import MavlinkSitl, SitlParams
from tests.support.wait import wait_until

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(120)]

WIND_ENU = np.array([3.0, -2.0, 0.0])
#: For what must come: a hang fails, a slow machine does not.
DEADLINE_S = 30.0
#: Ground speed bound for the aircraft at 14 m/s airspeed in WIND_ENU (3.6 m/s).
GROUND_SPEED_MAX_M_S = 18.0


def seen_kinds(vehicle: MavlinkVehicle, events: list[VehicleEvent]) -> set[str]:
    """Drain the vehicle's events into ``events``; the kinds seen so far."""
    events.extend(vehicle.events())
    return {e.kind for e in events}


def mode_change(sim: MavlinkSitl, mode: Px4Mode) -> tuple[float, str]:
    """Simulated time and reason of the simulator's latest switch to ``mode``."""
    t_s, _, reason = next(entry for entry in reversed(sim.mode_log) if entry[1] == mode.value)
    return t_s, reason


@pytest.fixture
def sitl() -> Iterator[MavlinkSitl]:
    with MavlinkSitl(PointMassVehicle(), port=0, wind_enu_m_s=WIND_ENU) as sim:
        yield sim


class Feeder:
    """What the flight loop does: a fresh AttitudeCommand every 20 ms, in a thread."""

    def __init__(self, vehicle: MavlinkVehicle, roll_rad: float = 0.2) -> None:
        self.vehicle = vehicle
        self.roll_rad = roll_rad
        self.running = threading.Event()
        self.running.set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(0.02):
            if self.running.is_set():
                self.vehicle.send(AttitudeCommand(time.monotonic(), self.roll_rad, 0.03, 0, 0, 2.1))

    def __enter__(self) -> Feeder:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def test_mode_changes_are_acked(sitl: MavlinkSitl) -> None:
    with GcsLink(sitl.connection_string).open() as link:
        vehicle = link.wait_for_vehicle(DEADLINE_S)
        assert vehicle.is_px4 and vehicle.is_fixed_wing
        assert (vehicle.system_id, vehicle.component_id) == (1, 1)
        link.wait_mode(Px4Mode.AUTO_LOITER, timeout_s=DEADLINE_S)
        link.set_mode(Px4Mode.AUTO_RTL)
        assert sitl.mode is Px4Mode.AUTO_RTL
        link.wait_mode("AUTO.RTL", timeout_s=DEADLINE_S)  # the next HEARTBEAT shows it
        link.set_mode("hold")
        assert sitl.mode is Px4Mode.AUTO_LOITER
        # No setpoint stream: PX4 refuses OFFBOARD and says why.
        refused = "DO_SET_MODE refused: MAV_RESULT_TEMPORARILY_REJECTED"
        with pytest.raises(CommandError, match=refused):
            link.set_mode(Px4Mode.OFFBOARD)
        # PX4 answers a mode it cannot switch to now TEMPORARILY_REJECTED, never DENIED.
        for mode in (Px4Mode.MANUAL, Px4Mode.STABILIZED, Px4Mode.POSCTL, Px4Mode.AUTO_MISSION):
            with pytest.raises(CommandError, match="TEMPORARILY_REJECTED"):
                link.set_mode(mode)
        assert sitl.mode is Px4Mode.AUTO_LOITER
        link.arm()
        with pytest.raises(CommandError, match="TEMPORARILY_REJECTED"):
            link.disarm()  # in the air
        with pytest.raises(CommandError, match="UNSUPPORTED"):
            link.command_long(mavlink.MAV_CMD_DO_CHANGE_SPEED, (0.0, 16.0))
        texts = [t.text for t in link.statustexts()]
        assert "Switching to Offboard is currently not available" in texts
        assert "Disarming denied: not landed" in texts


def test_set_mode_as_qgroundcontrol_sends_it(sitl: MavlinkSitl) -> None:
    """QGroundControl's mode menu and its RTL and Hold buttons send SET_MODE (#11), not
    DO_SET_MODE: PX4 runs it as a DO_SET_MODE and acknowledges that. A command for
    another component (a camera) is left to it: the autopilot neither runs nor answers
    it. A pymavlink client as system 255, QGroundControl's id."""
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{sitl.port}", source_system=255)
    try:
        conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert conn.wait_heartbeat(timeout=DEADLINE_S) is not None
        rtl = Px4Mode.AUTO_RTL.do_set_mode_params()
        custom_mode = int(rtl[1]) << 16 | int(rtl[2]) << 24
        conn.mav.set_mode_send(1, int(rtl[0]), custom_mode)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=DEADLINE_S)
        assert ack is not None and ack.command == mavlink.MAV_CMD_DO_SET_MODE
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert (ack.target_system, ack.target_component) == (255, 0)
        assert sitl.mode is Px4Mode.AUTO_RTL
        loiter = Px4Mode.AUTO_LOITER.do_set_mode_params()
        conn.mav.command_long_send(1, 100, mavlink.MAV_CMD_DO_SET_MODE, 0, *loiter, 0, 0, 0, 0)
        assert conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0) is None
        assert sitl.mode is Px4Mode.AUTO_RTL
    finally:
        conn.close()


def test_commands_to_a_silent_vehicle_time_out(sitl: MavlinkSitl) -> None:
    with UdpRelay(sitl.port) as relay, GcsLink(relay.connection_string).open() as link:
        link.wait_for_vehicle(DEADLINE_S)
        relay.block()
        start = time.monotonic()
        with pytest.raises(CommandError, match="no COMMAND_ACK after 2 retries"):
            link.command_long(mavlink.MAV_CMD_DO_SET_MODE, (1, 4, 3), timeout_s=0.2, retries=2)
        # It gave each of its three tries the time it was told (a hang fails the
        # module's timeout instead).
        assert time.monotonic() - start >= 3 * 0.2


def test_state_is_enu_around_home(sitl: MavlinkSitl) -> None:
    vehicle = MavlinkVehicle(sitl.connection_string)
    assert isinstance(vehicle, Vehicle)
    vehicle.connect()
    try:
        assert vehicle.home == sitl.params.home
        wait_until(lambda: vehicle.link.latest("WIND_COV") is not None, DEADLINE_S, "WIND_COV")

        def agreeing() -> tuple[VehicleState, VehicleState] | None:
            state, truth = vehicle.state(), sitl.vehicle_state()
            close = (
                np.linalg.norm(state.p_enu_m - truth.p_enu_m) < 2.0
                and np.linalg.norm(state.v_enu_m_s - truth.v_enu_m_s) < 1.0
            )
            return (state, truth) if close else None

        # 14 m/s and a few tens of ms of telemetry age: within a metre or two. The two are
        # read one after the other, and a loaded machine can put time between the reads:
        # wait for a pair read close together (a wrong frame or sign never agrees).
        state, truth = wait_until(agreeing, DEADLINE_S, "the estimate to agree with the truth")
        assert state.p_enu_m[2] == pytest.approx(100.0, abs=5.0)
        assert state.roll_rad == pytest.approx(truth.roll_rad, abs=0.05)
        assert state.pitch_rad == pytest.approx(truth.pitch_rad, abs=0.05)
        assert math.remainder(state.yaw_rad - truth.yaw_rad, 2 * math.pi) == pytest.approx(
            0.0, abs=0.1
        )
        np.testing.assert_allclose(state.wind_enu_m_s, WIND_ENU, atol=1e-4)
        assert state.airspeed_m_s == pytest.approx(truth.airspeed_m_s, abs=0.3)
        assert state.mode == "AUTO.LOITER" and state.armed
        assert state.battery_fraction is not None and 0.9 < state.battery_fraction <= 1.0
        assert state.link.connected and state.link.loss_fraction == 0.0
        # The vehicle asked for ATTITUDE_QUATERNION at 50 Hz (PX4's default is 10 Hz): by
        # the simulator's own clock, the stamps of what arrives are 20 ms apart, not 100.
        with vehicle.link.endpoint.subscription(("ATTITUDE_QUATERNION",)) as sub:
            received = [m for m in (sub.get(DEADLINE_S) for _ in range(21)) if m is not None]
        assert len(received) == 21
        interval_ms = np.median(np.diff([m.time_boot_ms for m in received]))
        assert interval_ms < 50.0, interval_ms
        assert vehicle.step(0.02).t_s >= state.t_s  # step never blocks, returns the estimate
    finally:
        vehicle.close()


def test_offboard_flies_the_commanded_attitude_and_close_holds(sitl: MavlinkSitl) -> None:
    vehicle = MavlinkVehicle(sitl.connection_string)
    vehicle.connect()
    try:
        with Feeder(vehicle, roll_rad=0.3):
            vehicle.start_offboard()
            assert sitl.mode is Px4Mode.OFFBOARD and vehicle.offboard_active
            wait_until(
                lambda: abs(sitl.vehicle_state().roll_rad - 0.3) < 0.02,
                DEADLINE_S,
                "the commanded bank",
            )
            vehicle.close()
        assert sitl.mode is Px4Mode.AUTO_LOITER
    finally:
        vehicle.close()


def test_stale_commands_hand_the_aircraft_to_hold() -> None:
    """The ground station's watchdog asks for Hold itself, before PX4's own failsafe (here
    set far off, so that the Hold seen can only be the ground station's)."""
    params = SitlParams(com_of_loss_t_s=60.0)
    with MavlinkSitl(PointMassVehicle(), port=0, params=params) as sitl:
        vehicle = MavlinkVehicle(sitl.connection_string, command_timeout_s=0.5)
        vehicle.connect()
        try:
            with Feeder(vehicle) as feeder:
                vehicle.start_offboard()
                feeder.running.clear()  # the flight loop hangs
                wait_until(lambda: sitl.mode is Px4Mode.AUTO_LOITER, DEADLINE_S, "Hold")
                assert mode_change(sitl, Px4Mode.AUTO_LOITER)[1] == "commanded"
                events: list[VehicleEvent] = []
                wait_until(
                    lambda: "command_timeout" in seen_kinds(vehicle, events),
                    DEADLINE_S,
                    "command_timeout",
                )
                assert not vehicle.offboard_active
        finally:
            vehicle.close()


def test_a_lost_ack_of_the_switch_is_no_stalled_loop(sitl: MavlinkSitl) -> None:
    """One COMMAND_ACK of the OFFBOARD switch lost: the switch is retried and accepted a
    second later, and the controller's commands start only then (as the flight loop's
    do). The watchdog must count from the accepted switch, not from the start of the
    setpoint stream, or it hands the aircraft to Hold at once."""
    with UdpRelay(sitl.port) as relay:
        vehicle = MavlinkVehicle(relay.connection_string, command_timeout_s=1.0)
        vehicle.connect()
        try:
            relay.drop_next(mavlink.MAVLINK_MSG_ID_COMMAND_ACK)
            vehicle.start_offboard()
            assert relay.counters().down_dropped == 1  # the retry was needed
            with Feeder(vehicle):
                time.sleep(2.0)  # twice the watchdog's timeout, commands flowing
                events: list[VehicleEvent] = []
                assert "command_timeout" not in seen_kinds(vehicle, events)
                assert vehicle.offboard_active
                assert sitl.mode is Px4Mode.OFFBOARD
        finally:
            vehicle.close()


def test_arming_needs_confirmation(sitl: MavlinkSitl) -> None:
    vehicle = MavlinkVehicle(sitl.connection_string)
    vehicle.connect()
    try:
        with pytest.raises(ValueError, match="confirm=True"):
            vehicle.arm()
        vehicle.arm(confirm=True)
        with pytest.raises(CommandError, match="TEMPORARILY_REJECTED"):
            vehicle.disarm()
    finally:
        vehicle.close()


@pytest.mark.slow
def test_radio_cut_for_3_s(sitl: MavlinkSitl) -> None:
    """Both directions cut: PX4 leaves OFFBOARD and loiters; the GCS sees the loss fast."""
    with UdpRelay(sitl.port) as relay:
        vehicle = MavlinkVehicle(relay.connection_string)
        vehicle.connect()
        try:
            with Feeder(vehicle):
                vehicle.start_offboard()
                wait_until(
                    lambda: abs(sitl.vehicle_state().roll_rad - 0.2) < 0.02,
                    DEADLINE_S,
                    "the commanded bank",
                )
                at_cut = sitl.vehicle_state().p_enu_m.copy()
                cut_sim_s = sitl.sim_time_s
                cut = time.monotonic()
                relay.block()
                wait_until(lambda: not vehicle.state().link.connected, DEADLINE_S, "the link lost")
                wait_until(lambda: sitl.mode is Px4Mode.AUTO_LOITER, DEADLINE_S, "PX4 in Hold")
                hold_sim_s, reason = mode_change(sitl, Px4Mode.AUTO_LOITER)
                assert reason == "offboard setpoints lost"  # PX4's failsafe: nobody asked
                # The worker raises the events at its next check (every 20 ms), which can
                # come just after state() has already seen the silence.
                events: list[VehicleEvent] = []
                wait_until(
                    lambda: {"link_lost", "offboard_lost"} <= seen_kinds(vehicle, events),
                    DEADLINE_S,
                    "link_lost and offboard_lost",
                )
                lost_at = next(e.t_s for e in events if e.kind == "link_lost")
                assert lost_at > cut  # not before the cut: it is the silence it saw
                assert not vehicle.offboard_active and not vehicle.streaming
                # Hold circles around where the aircraft was when PX4 gave up: no further
                # from the cut than it flew before the failsafe (in simulated time).
                target = sitl.loiter_target
                assert target is not None
                flown_s = hold_sim_s - cut_sim_s
                assert math.dist(target.centre_enu_m, at_cut[:2]) <= (
                    GROUND_SPEED_MAX_M_S * flown_s + 2.0
                )
                assert target.altitude_m == pytest.approx(at_cut[2], abs=3.0 + flown_s)
                time.sleep(max(0.0, cut + 3.0 - time.monotonic()))  # the cut lasts 3 s
                relay.unblock()
                wait_until(lambda: vehicle.state().link.connected, DEADLINE_S, "the link back")
                assert vehicle.state().mode == "AUTO.LOITER"
                wait_until(
                    lambda: "link_restored" in seen_kinds(vehicle, events),
                    DEADLINE_S,
                    "link_restored",
                )
                # On request, OFFBOARD again.
                vehicle.start_offboard()
                assert sitl.mode is Px4Mode.OFFBOARD
        finally:
            vehicle.close()
        assert sitl.mode is Px4Mode.AUTO_LOITER


@pytest.mark.slow
def test_setpoint_stream_cut_for_3_s(sitl: MavlinkSitl) -> None:
    """Only SET_ATTITUDE_TARGET lost (link fine): offboard loss reported from the heartbeat."""
    with UdpRelay(sitl.port) as relay:
        vehicle = MavlinkVehicle(relay.connection_string)
        vehicle.connect()
        try:
            with Feeder(vehicle):
                vehicle.start_offboard()
                wait_until(
                    lambda: abs(sitl.vehicle_state().roll_rad - 0.2) < 0.02,
                    DEADLINE_S,
                    "the commanded bank",
                )
                relay.block(message_ids=[mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET])
                cut = time.monotonic()
                wait_until(lambda: sitl.mode is Px4Mode.AUTO_LOITER, DEADLINE_S, "PX4 in Hold")
                assert mode_change(sitl, Px4Mode.AUTO_LOITER)[1] == "offboard setpoints lost"
                # The next heartbeat carries the mode.
                wait_until(lambda: not vehicle.offboard_active, DEADLINE_S, "the GCS to see it")
                assert vehicle.state().link.connected
                events: list[VehicleEvent] = []
                wait_until(
                    lambda: "offboard_lost" in seen_kinds(vehicle, events),
                    DEADLINE_S,
                    "offboard_lost",
                )
                lost = [e for e in events if e.kind == "offboard_lost"]
                assert "AUTO.LOITER" in lost[0].detail
                time.sleep(max(0.0, cut + 3.0 - time.monotonic()))
                relay.unblock()
                vehicle.start_offboard()
                assert sitl.mode is Px4Mode.OFFBOARD
        finally:
            vehicle.close()


def test_offboard_refused_is_reported(sitl: MavlinkSitl) -> None:
    with UdpRelay(sitl.port) as relay:
        vehicle = MavlinkVehicle(relay.connection_string, prestream_s=0.3)
        vehicle.connect()
        try:
            relay.block(message_ids=[mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET])
            with pytest.raises(OffboardError, match=r"PX4 refused OFFBOARD.*TEMPORARILY_REJECTED"):
                vehicle.start_offboard()
            assert not vehicle.streaming and sitl.mode is Px4Mode.AUTO_LOITER
        finally:
            vehicle.close()


@pytest.mark.slow
def test_hold_circles_where_it_was() -> None:
    """The simulator's own loiter controller, at 10x real time, in wind."""
    params = SitlParams(nav_loiter_rad_m=80.0)
    with MavlinkSitl(PointMassVehicle(), port=0, speed=10.0, params=params) as sim:
        sim.vehicle.set_wind(WIND_ENU)  # type: ignore[attr-defined]
        target = sim.loiter_target
        assert target is not None and target.centre_enu_m == (0.0, 0.0)
        wait_until(lambda: sim.sim_time_s > 60.0, 120.0, "a minute of Hold", poll_s=0.05)
        radii, altitudes = [], []
        end = sim.sim_time_s + 40.0
        while sim.sim_time_s < end:
            s = sim.vehicle_state()
            radii.append(math.hypot(s.p_enu_m[0], s.p_enu_m[1]))
            altitudes.append(s.p_enu_m[2])
            time.sleep(0.02)
        assert min(radii) > 75.0 and max(radii) < 85.0
        assert min(altitudes) > 97.0 and max(altitudes) < 103.0


@pytest.mark.slow
def test_short_radio_cut_while_px4_stays_in_offboard_ends_in_hold() -> None:
    """A cut shorter than COM_OF_LOSS_T: when the link returns, the GCS hands over to Hold.

    COM_OF_LOSS_T is a minute here, so that however long a loaded machine takes to see
    the cut, PX4 is still in OFFBOARD when the link comes back."""
    params = SitlParams(com_of_loss_t_s=60.0)
    with (
        MavlinkSitl(PointMassVehicle(), port=0, params=params) as sim,
        UdpRelay(sim.port) as relay,
    ):
        vehicle = MavlinkVehicle(relay.connection_string)
        vehicle.connect()
        try:
            with Feeder(vehicle):
                vehicle.start_offboard()
                relay.block()
                wait_until(lambda: not vehicle.state().link.connected, DEADLINE_S, "the link lost")
                assert sim.mode is Px4Mode.OFFBOARD  # PX4 has not given up yet
                relay.unblock()
                wait_until(lambda: sim.mode is Px4Mode.AUTO_LOITER, DEADLINE_S, "Hold")
                assert mode_change(sim, Px4Mode.AUTO_LOITER)[1] == "commanded"  # by the GCS
                assert not vehicle.offboard_active
        finally:
            vehicle.close()


@pytest.mark.slow
@pytest.mark.jsbsim
def test_offboard_on_the_jsbsim_aircraft() -> None:
    """The default simulated vehicle (JSBSim) flies OFFBOARD attitudes and Hold."""
    with MavlinkSitl(port=0, speed=2.0) as sim:
        assert sim.vehicle.info.name == "jsbsim"
        vehicle = MavlinkVehicle(sim.connection_string)
        vehicle.connect()
        try:
            with Feeder(vehicle, roll_rad=0.35):
                vehicle.start_offboard()
                wait_until(
                    lambda: abs(sim.vehicle_state().roll_rad - 0.35) < 0.05,
                    DEADLINE_S,
                    "the commanded bank",
                )
                assert vehicle.state().roll_rad == pytest.approx(0.35, abs=0.08)
            vehicle.hold()
            assert sim.mode is Px4Mode.AUTO_LOITER
        finally:
            vehicle.close()


def test_setpoints_on_the_wire(sitl: MavlinkSitl) -> None:
    """SET_ATTITUDE_TARGET: quaternion from roll, pitch and the current yaw (FRD w.r.t. NED),
    body rates, normalised thrust from the thrust map, yaw rate ignored, streamed (50 Hz:
    how steadily, on a loaded machine, is not the test's to say)."""
    vehicle = MavlinkVehicle(sitl.connection_string)
    vehicle.connect()
    try:
        command = AttitudeCommand(0.0, 0.3, 0.05, 0.1, -0.02, 2.15)
        vehicle.send(command)
        with sitl.endpoint.subscription(("SET_ATTITUDE_TARGET",)) as sub:
            yaw_before = vehicle.state().yaw_rad
            vehicle.start_setpoints()
            first = sub.get(DEADLINE_S)
            following = [m for m in (sub.get(DEADLINE_S) for _ in range(20)) if m is not None]
            vehicle.send(command)  # keep the watchdog fed
        assert first is not None
        assert first.type_mask == 4  # ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
        assert (first.target_system, first.target_component) == (1, 1)
        roll, pitch, yaw = euler_from_quat_wxyz(np.array(first.q))
        assert (roll, pitch) == (pytest.approx(0.3, abs=1e-6), pytest.approx(0.05, abs=1e-6))
        # The current yaw (the aircraft turns in Hold: it moved a little since).
        assert math.remainder(yaw - yaw_before, 2 * math.pi) == pytest.approx(0.0, abs=0.05)
        np.testing.assert_allclose(first.q, quat_wxyz_from_euler(0.3, 0.05, yaw), atol=1e-6)
        assert (first.body_roll_rate, first.body_pitch_rate) == pytest.approx((0.1, -0.02))
        assert first.thrust == pytest.approx(2.15 / 4.3)  # default linear map, 4.3 N max
        # A stream, in order, of the same setpoint.
        assert len(following) == 20
        stamps = [m.time_boot_ms for m in (first, *following)]
        assert stamps == sorted(stamps) and stamps[-1] > stamps[0]
        assert all(m.thrust == first.thrust for m in following)
    finally:
        vehicle.stop_setpoints()
        vehicle.close()
