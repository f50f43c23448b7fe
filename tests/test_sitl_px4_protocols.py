"""`gcs sitl` answers the parameter, mission and command protocols as PX4 does, over real
UDP, to pymavlink driven message by message as third-party scripts drive it: what PX4
refuses is refused the same way (and what PX4 does not answer is not answered), so a
client that works against the simulator works against PX4.

PX4's side is read from its sources: ``mavlink_parameters.cpp`` (PARAM_*),
``mavlink_mission.cpp`` (MavlinkMissionManager), ``Commander.cpp`` (modes, arming),
``mavlink_receiver.cpp`` (COMMAND_INT), ``streams/VFR_HUD.hpp``.
"""

from __future__ import annotations

import math
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from gcs.vehicle.pointmass import PointMassVehicle
from gcs.vehicle.sitl import MavlinkSitl
from tests.support.pymav import DEADLINE_S, M, PymavGcs
from tests.support.wait import wait_until

pytestmark = pytest.mark.timeout(180)

INT32, REAL32 = M.MAV_PARAM_TYPE_INT32, M.MAV_PARAM_TYPE_REAL32
NAV_WAYPOINT = 16
FENCE_VERTEX_INCLUSION = 5001
RALLY_POINT = 5100
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MISSION, FENCE, RALLY = 0, 1, 2
DO_SET_MODE = M.MAV_CMD_DO_SET_MODE
ARM_DISARM = M.MAV_CMD_COMPONENT_ARM_DISARM
ACCEPTED = M.MAV_RESULT_ACCEPTED
REJECTED = M.MAV_RESULT_TEMPORARILY_REJECTED
CUSTOM = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def bits_of_int(value: int) -> float:
    """An INT32 in PARAM_*'s float field, PX4's bytewise way."""
    return float(struct.unpack("<f", struct.pack("<i", value))[0])


@pytest.fixture
def sitl() -> Iterator[MavlinkSitl]:
    with MavlinkSitl(PointMassVehicle(), port=0) as sim:
        yield sim


@pytest.fixture
def gcs(sitl: MavlinkSitl) -> Iterator[PymavGcs]:
    with PymavGcs(sitl.port) as g:
        yield g


def read_param(gcs: PymavGcs, name: str) -> tuple[float, int]:
    gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
    msg = gcs.wait("PARAM_VALUE", lambda m: m.param_id == name)
    return float(msg.param_value), int(msg.param_type)


# -- parameters ----------------------------------------------------------------------------


def test_a_param_set_of_the_wrong_type_changes_nothing_and_is_not_answered(
    sitl: MavlinkSitl, gcs: PymavGcs
) -> None:
    """PX4 ("param types mismatch") keeps the value and sends no PARAM_VALUE: an INT32
    parameter set as REAL32 (pymavlink's ``param_set_send`` default), or the reverse."""
    with PymavGcs(sitl.port, sysid=250) as other:
        gcs.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", 3.0, REAL32)
        gcs.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", bits_of_int(3), INT32)
        assert gcs.collect(["PARAM_VALUE"], 1.5) == []
        assert sitl.param_table.offboard_loss_action == 5  # Hold, as it was
        assert sitl.param_table.offboard_loss_t_s == pytest.approx(1.0)
        assert read_param(gcs, "COM_OBL_RC_ACT") == (bits_of_int(5), INT32)
        assert read_param(gcs, "COM_OF_LOSS_T") == (pytest.approx(1.0), REAL32)
        # Of the right type, it is set and answered, to every ground station.
        gcs.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", bits_of_int(3), INT32)
        answer = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OBL_RC_ACT")
        assert (answer.param_value, answer.param_type) == (bits_of_int(3), INT32)
        other.wait(
            "PARAM_VALUE",
            lambda m: m.param_id == "COM_OBL_RC_ACT" and m.param_value == bits_of_int(3),
        )
        assert sitl.param_table.offboard_loss_action == 3


def test_param_reads_by_list_index_and_name(sitl: MavlinkSitl, gcs: PymavGcs) -> None:
    gcs.mav.param_request_list_send(1, 1)
    listed = gcs.collect(["PARAM_VALUE"], 2.0)
    count = len(sitl.param_table.defs)
    assert sorted(int(m.param_index) for m in listed) == list(range(count))
    assert {int(m.param_count) for m in listed} == {count}
    by_index = {int(m.param_index): m.param_id for m in listed}
    # By index, the name is not looked at (PX4 reads the name only for index -1).
    gcs.mav.param_request_read_send(1, 1, b"NAV_DLL_ACT", 0)
    assert gcs.wait("PARAM_VALUE").param_id == by_index[0]
    gcs.mav.param_request_read_send(1, 1, b"", 3)
    assert gcs.wait("PARAM_VALUE").param_id == by_index[3]
    gcs.mav.param_request_read_send(1, 1, b"NAV_DLL_ACT", -1)
    named = gcs.wait("PARAM_VALUE")
    assert (named.param_id, named.param_index) == (
        "NAV_DLL_ACT",
        sitl.param_table.index("NAV_DLL_ACT"),
    )
    # PX4 (v1.15) stays silent about what it has not: an unknown name, an index past the
    # end, an empty name.
    gcs.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    gcs.mav.param_request_read_send(1, 1, b"", count)
    gcs.mav.param_request_read_send(1, 1, b"", -1)
    gcs.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, REAL32)
    assert gcs.collect(["PARAM_VALUE"], 1.0) == []


def test_parameters_answer_only_this_system_and_component(sitl: MavlinkSitl, gcs: PymavGcs) -> None:
    """PX4's parameter manager takes its own system id exactly (a broadcast, system 0,
    is not for it) and its own component or all (0)."""
    for target in ((0, 1), (0, 0), (2, 1), (1, 100)):
        gcs.mav.param_request_read_send(*target, b"NAV_DLL_ACT", -1)
        gcs.mav.param_request_list_send(*target)
        gcs.mav.param_set_send(*target, b"NAV_DLL_ACT", bits_of_int(2), INT32)
    assert gcs.collect(["PARAM_VALUE"], 1.0) == []
    assert sitl.param_table.value("NAV_DLL_ACT") == 0
    gcs.mav.param_request_read_send(1, 0, b"NAV_DLL_ACT", -1)
    assert gcs.wait("PARAM_VALUE").param_id == "NAV_DLL_ACT"


# -- commands ------------------------------------------------------------------------------


@pytest.mark.parametrize("as_int", [False, True], ids=["COMMAND_LONG", "COMMAND_INT"])
def test_refusals_are_temporarily_rejected_as_by_px4s_commander(
    sitl: MavlinkSitl, gcs: PymavGcs, as_int: bool
) -> None:
    """PX4 answers a mode it cannot switch to, or a disarm in the air, with
    TEMPORARILY_REJECTED (never DENIED), the same whether the command comes as
    COMMAND_LONG or COMMAND_INT; what changes nothing is ACCEPTED."""
    assert gcs.command(DO_SET_MODE, CUSTOM, 6, 0, as_int=as_int) == REJECTED  # no setpoints
    assert gcs.command(DO_SET_MODE, CUSTOM, 3, 0, as_int=as_int) == REJECTED  # POSCTL: no RC
    assert gcs.command(DO_SET_MODE, CUSTOM, 4, 0, as_int=as_int) == REJECTED  # AUTO: Mission
    assert gcs.command(DO_SET_MODE, CUSTOM, 4, 7, as_int=as_int) == REJECTED  # no such AUTO
    assert gcs.command(ARM_DISARM, 0, as_int=as_int) == REJECTED  # in the air
    assert sitl.armed and sitl.mode.value == "AUTO.LOITER"
    assert gcs.command(ARM_DISARM, 1, as_int=as_int) == ACCEPTED  # armed already
    assert gcs.command(ARM_DISARM, 2, as_int=as_int) == M.MAV_RESULT_UNSUPPORTED
    # No mode named (PX4: an unknown main mode, no flags): nothing changes, ACCEPTED.
    assert gcs.command(DO_SET_MODE, CUSTOM, 9, 0, as_int=as_int) == ACCEPTED
    assert gcs.command(DO_SET_MODE, 0, 0, 0, as_int=as_int) == ACCEPTED
    assert gcs.command(DO_SET_MODE, M.MAV_MODE_FLAG_AUTO_ENABLED, as_int=as_int) == REJECTED
    assert sitl.mode.value == "AUTO.LOITER"
    assert gcs.command(DO_SET_MODE, CUSTOM, 4, 5, as_int=as_int) == ACCEPTED
    assert sitl.mode.value == "AUTO.RTL"
    assert gcs.command(M.MAV_CMD_NAV_LOITER_UNLIM, as_int=as_int) == ACCEPTED
    assert sitl.mode.value == "AUTO.LOITER"
    assert gcs.command(ARM_DISARM, 0, 21196, as_int=as_int) == ACCEPTED  # forced
    assert not sitl.armed
    assert gcs.command(ARM_DISARM, 0, as_int=as_int) == ACCEPTED  # disarmed already
    texts = gcs.texts()
    assert "Switching to Offboard is currently not available" in texts
    assert "Disarming denied: not landed" in texts
    assert "Unsupported auto mode" in texts


def test_command_int_carries_the_same_command_as_command_long(
    sitl: MavlinkSitl, gcs: PymavGcs
) -> None:
    """COMMAND_INT's x and y are degE7 (PX4 divides them by 1e7; INT32_MAX is unset):
    a command means the same thing in either message."""
    unused = 2**31 - 1
    gcs.mav.command_int_send(
        1, 1, 0, M.MAV_CMD_REQUEST_MESSAGE, 0, 0,
        M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, unused, unused, 0,
    )  # fmt: skip
    ack = gcs.wait("COMMAND_ACK", lambda m: m.command == M.MAV_CMD_REQUEST_MESSAGE)
    assert ack.result == ACCEPTED
    assert gcs.wait("AUTOPILOT_VERSION").flight_sw_version >> 24 == 1
    assert gcs.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, as_int=True) == ACCEPTED
    assert sitl.mode.value == "AUTO.RTL"
    assert "Returning to launch" in gcs.texts()  # PX4 says so
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, as_int=True) == M.MAV_RESULT_UNSUPPORTED


# -- VFR_HUD ---------------------------------------------------------------------------------


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.realtime
@pytest.mark.jsbsim
def test_vfr_hud_throttle_is_the_commanded_thrust_not_the_engines() -> None:
    """`gcs sitl` (the JSBSim aircraft) in OFFBOARD at thrust 0.6: PX4 reports its thrust
    setpoint, 60 %, in VFR_HUD.throttle (``streams/VFR_HUD.hpp``). The engine turns the
    thrust into a throttle of its own (above 80 % here), which is not what PX4 reports;
    disarmed, PX4 reports 0."""
    port = free_udp_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "gcs", "sitl", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with PymavGcs(port) as gcs:
            level = [1.0, 0.0, 0.0, 0.0]  # wings level, the nose on the horizon
            gcs.mav.set_attitude_target_send(0, 1, 1, 0b111, level, 0, 0, 0, 0.6)
            assert gcs.command(DO_SET_MODE, CUSTOM, 6, 0) == ACCEPTED
            throttles = []
            end = time.time() + 4.0
            while time.time() < end:
                gcs.mav.set_attitude_target_send(0, 1, 1, 0b111, level, 0, 0, 0, 0.6)
                throttles += [m.throttle for m in gcs.collect(["VFR_HUD"], 0.02)]
            assert len(throttles) > 5 and set(throttles[-5:]) == {60}, throttles
            assert gcs.command(ARM_DISARM, 0, 21196) == ACCEPTED
            hud = gcs.wait("VFR_HUD", lambda m: m.throttle == 0, timeout_s=10.0)
            assert hud.throttle == 0
    finally:
        server.terminate()
        server.wait(timeout=30)


def test_heartbeat_and_status_say_what_px4_says(sitl: MavlinkSitl, gcs: PymavGcs) -> None:
    hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_PX4)
    assert hb.base_mode & CUSTOM and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert (hb.custom_mode >> 16) & 0xFF == 4 and hb.custom_mode >> 24 == 3  # AUTO.LOITER
    assert hb.system_status == M.MAV_STATE_ACTIVE
    gcs.command(ARM_DISARM, 0, 21196)
    hb = gcs.wait("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb.system_status == M.MAV_STATE_STANDBY
    status = gcs.wait("SYS_STATUS")
    assert status.onboard_control_sensors_health == status.onboard_control_sensors_present
    assert math.isfinite(status.voltage_battery) and status.voltage_battery > 11000
    wait_until(lambda: not sitl.armed, DEADLINE_S, "the forced disarm")
