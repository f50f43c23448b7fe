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
from collections.abc import Callable, Iterator
from typing import Any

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


# -- missions ------------------------------------------------------------------------------

MISSION_KINDS = (
    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_COUNT",
    "MISSION_ITEM_INT", "MISSION_ITEM",
)  # fmt: skip


def send_item(
    gcs: PymavGcs, seq: int, mission_type: int = MISSION, current: int = 0, as_int: bool = True
) -> None:
    command = {MISSION: NAV_WAYPOINT, FENCE: FENCE_VERTEX_INCLUSION, RALLY: RALLY_POINT}
    lat_e7, lon_e7 = 473977420 + 1000 * seq, 85455940 + 700 * (seq % 2)
    p1 = 4.0 if mission_type == FENCE else 0.0  # a fence vertex: the polygon's vertex count
    if as_int:
        gcs.mav.mission_item_int_send(
            1, 1, seq, FRAME_GLOBAL_RELATIVE_ALT_INT, command[mission_type], current, 1,
            p1, 0, 0, 0, lat_e7, lon_e7, 50.0 + seq, mission_type,
        )  # fmt: skip
    else:
        gcs.mav.mission_item_send(
            1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, command[mission_type], current, 1,
            p1, 0, 0, 0, lat_e7 / 1e7, lon_e7 / 1e7, 50.0 + seq, mission_type,
        )  # fmt: skip


def to_me(gcs: PymavGcs) -> Callable[[Any], bool]:
    """Messages addressed to this ground station (a vehicle sends to every one)."""
    return lambda m: int(m.target_system) == gcs.sysid


def ack_of(gcs: PymavGcs, timeout_s: float = DEADLINE_S) -> tuple[str, int]:
    ack = gcs.wait("MISSION_ACK", to_me(gcs), timeout_s=timeout_s)
    return M.enums["MAV_MISSION_RESULT"][ack.type].name, int(ack.mission_type)


def upload(gcs: PymavGcs, count: int, mission_type: int = MISSION) -> None:
    """An upload, item by item as the vehicle asks for them: ACCEPTED."""
    gcs.mav.mission_count_send(1, 1, count, mission_type)
    for _ in range(count):
        seq = gcs.wait("MISSION_REQUEST_INT", to_me(gcs)).seq
        send_item(gcs, seq, mission_type, current=int(seq == 0))
    assert ack_of(gcs) == ("MAV_MISSION_ACCEPTED", mission_type)


def download(gcs: PymavGcs, mission_type: int = MISSION, as_int: bool = True) -> list[object]:
    gcs.mav.mission_request_list_send(1, 1, mission_type)
    mine = to_me(gcs)
    count = gcs.wait("MISSION_COUNT", lambda m: mine(m) and m.mission_type == mission_type).count
    kind = "MISSION_ITEM_INT" if as_int else "MISSION_ITEM"
    items = []
    for seq in range(count):
        if as_int:
            gcs.mav.mission_request_int_send(1, 1, seq, mission_type)
        else:
            gcs.mav.mission_request_send(1, 1, seq, mission_type)
        items.append(gcs.wait(kind, lambda m, s=seq: mine(m) and m.seq == s))
    gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, mission_type)
    return items


def test_download_needs_a_request_list_and_marks_the_current_item(
    sitl: MavlinkSitl, gcs: PymavGcs
) -> None:
    upload(gcs, 4)
    # PX4 ignores an item request outside a download (one started by REQUEST_LIST).
    gcs.mav.mission_request_int_send(1, 1, 1, MISSION)
    assert gcs.collect(MISSION_KINDS, 0.6) == []
    gcs.mav.mission_set_current_send(1, 1, 2)
    current = gcs.wait("MISSION_CURRENT", lambda m: m.seq == 2)
    assert (current.total, current.mission_state) == (4, M.MISSION_STATE_NOT_STARTED)
    # Served back, the current item (2) is the one marked current, in either message.
    for as_int in (True, False):
        items = download(gcs, as_int=as_int)
        assert [item.current for item in items] == [0, 0, 1, 0]
    # Out of order in a download: PX4 ends it with MISSION_ERROR.
    gcs.mav.mission_request_list_send(1, 1, MISSION)
    gcs.wait("MISSION_COUNT")
    gcs.mav.mission_request_int_send(1, 1, 3, MISSION)
    assert ack_of(gcs) == ("MAV_MISSION_ERROR", MISSION)
    gcs.mav.mission_set_current_send(1, 1, 9)
    gcs.wait("STATUSTEXT", lambda m: m.text == "WPM: WP CURR CMD: Not in list")
    gcs.mav.mission_clear_all_send(1, 1, MISSION)
    assert ack_of(gcs) == ("MAV_MISSION_ACCEPTED", MISSION)
    # No mission: MISSION_CURRENT's total is UINT16_MAX, as PX4 sends it.
    assert gcs.wait("MISSION_CURRENT", lambda m: m.total != 4).total == 0xFFFF


@pytest.mark.slow
def test_a_new_upload_over_a_half_done_one_is_busy_until_that_one_times_out(
    sitl: MavlinkSitl, gcs: PymavGcs
) -> None:
    """PX4: a second MISSION_COUNT once items came is "WPM: REJ. CMD: Busy"
    (MAV_MISSION_ERROR), and the first upload goes on; 5 s without a message, it gives
    up with "Operation timeout" (a STATUSTEXT, no MISSION_ACK) and keeps the mission it
    had; then a new upload is taken."""
    upload(gcs, 2)
    before = sitl.mission.items
    gcs.mav.mission_count_send(1, 1, 5, MISSION)
    assert gcs.wait("MISSION_REQUEST_INT").seq == 0
    send_item(gcs, 0)
    assert gcs.wait("MISSION_REQUEST_INT").seq == 1
    send_item(gcs, 1)
    assert gcs.wait("MISSION_REQUEST_INT").seq == 2  # abandoned here
    gcs.mav.mission_count_send(1, 1, 3, MISSION)
    assert ack_of(gcs) == ("MAV_MISSION_ERROR", MISSION)
    assert "WPM: REJ. CMD: Busy" in gcs.texts()
    assert gcs.wait("MISSION_REQUEST_INT").seq == 2  # still asking for the first one
    start = time.monotonic()
    gcs.wait("STATUSTEXT", lambda m: m.text == "Operation timeout", timeout_s=DEADLINE_S)
    assert time.monotonic() - start > 4.0
    assert [m for m in gcs.collect(MISSION_KINDS, 1.0) if m.get_type() == "MISSION_ACK"] == []
    assert not sitl.mission.busy and sitl.mission.items == before
    upload(gcs, 3)
    assert len(sitl.mission.items) == 3


def test_the_ground_station_cancels_an_upload(sitl: MavlinkSitl, gcs: PymavGcs) -> None:
    """MISSION_ACK(OPERATION_CANCELLED) from the ground station ends the upload at once
    (no more requests, the mission kept): a download works right after it."""
    upload(gcs, 2)
    gcs.mav.mission_count_send(1, 1, 6, MISSION)
    gcs.wait("MISSION_REQUEST_INT")
    send_item(gcs, 0)
    gcs.wait("MISSION_REQUEST_INT", lambda m: m.seq == 1)
    gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, MISSION)
    time.sleep(0.1)  # a request on its way before the cancel may still come
    assert gcs.collect(["MISSION_REQUEST_INT"], 0.8) == []
    assert len(download(gcs)) == 2


def test_out_of_sequence_items_are_ignored_and_the_missing_one_asked_again(
    sitl: MavlinkSitl, gcs: PymavGcs
) -> None:
    gcs.mav.mission_count_send(1, 1, 3, MISSION)
    assert gcs.wait("MISSION_REQUEST_INT").seq == 0
    send_item(gcs, 2)
    send_item(gcs, 1)
    asked = gcs.collect(MISSION_KINDS, 0.8)
    assert asked and {(m.get_type(), m.seq) for m in asked} == {("MISSION_REQUEST_INT", 0)}
    for seq in range(3):
        send_item(gcs, seq)
    assert ack_of(gcs) == ("MAV_MISSION_ACCEPTED", MISSION)
    assert [i.x_lat_e7 for i in sitl.mission.items] == [473977420, 473978420, 473979420]
    # The last item again (our ACK was lost): acknowledged again; another one is an error.
    send_item(gcs, 2)
    assert ack_of(gcs) == ("MAV_MISSION_ACCEPTED", MISSION)
    send_item(gcs, 1)
    assert ack_of(gcs) == ("MAV_MISSION_ERROR", MISSION)
    assert "IGN MISSION_ITEM: No transfer" in gcs.texts()


def test_clear_all_during_an_upload_is_ignored_and_a_count_of_0_clears(
    sitl: MavlinkSitl, gcs: PymavGcs
) -> None:
    upload(gcs, 3)
    gcs.mav.mission_count_send(1, 1, 4, MISSION)
    gcs.wait("MISSION_REQUEST_INT")
    gcs.mav.mission_clear_all_send(1, 1, MISSION)
    gcs.wait("STATUSTEXT", lambda m: m.text == "WPM: IGN CLEAR CMD: Busy")
    assert [m for m in gcs.collect(["MISSION_ACK"], 0.5)] == []
    assert len(sitl.mission.items) == 3
    gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, MISSION)
    gcs.mav.mission_count_send(1, 1, 0, MISSION)
    assert ack_of(gcs) == ("MAV_MISSION_ACCEPTED", MISSION)
    assert sitl.mission.items == []
    assert download(gcs) == []


def test_a_float_ground_station_is_asked_in_floats(sitl: MavlinkSitl, gcs: PymavGcs) -> None:
    """PX4 switches to the deprecated MISSION_REQUEST when a ground station answers with
    MISSION_ITEM (degrees in float32), and back on MISSION_ITEM_INT."""
    gcs.mav.mission_count_send(1, 1, 3, MISSION)
    assert gcs.wait("MISSION_REQUEST_INT").seq == 0
    send_item(gcs, 0, as_int=False)
    assert gcs.wait("MISSION_REQUEST").seq == 1
    send_item(gcs, 1, as_int=False)
    assert gcs.wait("MISSION_REQUEST").seq == 2
    send_item(gcs, 2)
    assert ack_of(gcs) == ("MAV_MISSION_ACCEPTED", MISSION)
    lats = [i.x_lat_e7 for i in sitl.mission.items]
    assert lats[2] == 473979420  # the last came as MISSION_ITEM_INT
    # float32 degrees: about 0.4 m of resolution at 47 deg
    assert abs(lats[0] - 473977420) <= 40 and abs(lats[1] - 473978420) <= 40


def test_fence_and_rally_points_are_stored_apart_from_the_mission(
    sitl: MavlinkSitl, gcs: PymavGcs
) -> None:
    """PX4 keeps a geofence (mission type 1) and rally points (2) beside the mission and
    says so in AUTOPILOT_VERSION: QGroundControl and MAVSDK's upload_geofence use them."""
    gcs.mav.command_long_send(
        1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
    )
    capabilities = gcs.wait("AUTOPILOT_VERSION").capabilities
    assert capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    assert capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    upload(gcs, 2)
    upload(gcs, 4, FENCE)
    upload(gcs, 1, RALLY)
    fence = download(gcs, FENCE)
    assert [(m.command, m.mission_type) for m in fence] == [(FENCE_VERTEX_INCLUSION, FENCE)] * 4
    assert [(m.command, m.mission_type) for m in download(gcs, RALLY)] == [(RALLY_POINT, RALLY)]
    assert [m.command for m in download(gcs)] == [NAV_WAYPOINT] * 2
    assert len(sitl.mission.items_of(FENCE)) == 4
    gcs.mav.mission_clear_all_send(1, 1, RALLY)
    assert ack_of(gcs) == ("MAV_MISSION_ACCEPTED", RALLY)
    assert download(gcs, RALLY) == [] and len(download(gcs, FENCE)) == 4
    gcs.mav.mission_clear_all_send(1, 1, M.MAV_MISSION_TYPE_ALL)
    assert ack_of(gcs) == ("MAV_MISSION_ACCEPTED", M.MAV_MISSION_TYPE_ALL)
    assert download(gcs) == [] and download(gcs, FENCE) == []
    gcs.mav.mission_count_send(1, 1, 65, FENCE)  # more vertices than PX4 keeps
    assert ack_of(gcs) == ("MAV_MISSION_NO_SPACE", FENCE)


def test_a_second_ground_station_is_refused_while_the_first_uploads(
    sitl: MavlinkSitl, gcs: PymavGcs
) -> None:
    """PX4 serves one transfer at a time: another ground station's MISSION_COUNT is
    MAV_MISSION_ERROR and its download is ignored with a STATUSTEXT; the first upload is
    not disturbed."""
    with PymavGcs(sitl.port, sysid=250) as other:
        gcs.mav.mission_count_send(1, 1, 3, MISSION)
        assert gcs.wait("MISSION_REQUEST_INT").seq == 0
        send_item(gcs, 0, current=1)
        other.mav.mission_count_send(1, 1, 2, MISSION)
        refused = other.wait("MISSION_ACK", lambda m: m.target_system == 250)
        assert refused.type == M.MAV_MISSION_ERROR
        other.mav.mission_request_list_send(1, 1, MISSION)
        other.wait(
            "STATUSTEXT", lambda m: m.text == "Mission download request ignored, already active"
        )
        for seq in (1, 2):
            gcs.wait("MISSION_REQUEST_INT", lambda m, s=seq: m.seq == s and m.target_system == 255)
            send_item(gcs, seq)
        assert gcs.wait("MISSION_ACK", lambda m: m.target_system == 255).type == 0
        assert len(sitl.mission.items) == 3
        upload(other, 2)  # then it is the other's turn
        assert len(download(gcs)) == 2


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
