"""MAVSDK, the library PX4 users script with (pip ``mavsdk`` 4.x, which bundles the C++
library: no server process, no network), against this project's MAVLink code.

As a ground station against ``gcs sitl``: it must take the simulator for a PX4 (find it
on its default address, report healthy, arm, transfer missions, fly OFFBOARD, hold). As
an autopilot (MAVSDK's server plugins) against the ground station's link: missions
must make the round trip. Everything runs on 127.0.0.1; only the default-address test
uses PX4 SITL's fixed ports.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action, ActionError, ActionResult
from mavsdk.plugins.info import Info
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw, MissionRawError
from mavsdk.plugins.mission_raw_server import MissionRawServer
from mavsdk.plugins.offboard import Attitude, Offboard
from mavsdk.plugins.param import Param, ParamError
from mavsdk.plugins.telemetry import Telemetry

from gcs.mavlink import GcsLink
from gcs.mavlink.connection import UdpInTransport
from gcs.mavlink.relay import UdpRelay
from gcs.mission import MavMissionItem
from gcs.vehicle.pointmass import PointMassVehicle
from gcs.vehicle.sitl import MavlinkSitl
from gcs.vehicle.sitl.server import PX4_SITL_LINKS
from tests.support.wait import wait_until

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(300)]

#: For what must come (heartbeats at 1 Hz, replies): a hang fails, a slow machine does not.
DEADLINE_S = 30.0
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17


def mavsdk_items(count: int) -> list[MissionItem]:
    """``count`` items as MAVSDK users build them (MISSION_ITEM_INT fields)."""
    items = []
    for seq in range(count):
        command = NAV_LOITER_UNLIM if seq == count - 1 else NAV_WAYPOINT
        items.append(
            MissionItem(
                seq=seq,
                frame=FRAME_GLOBAL_RELATIVE_ALT_INT,
                command=command,
                current=1 if seq == 0 else 0,
                autocontinue=1,
                param1=0.0,
                param2=0.0,
                param3=45.0 if command == NAV_LOITER_UNLIM else 0.0,
                param4=0.0,
                x=473977420 + 900 * seq,
                y=85455940 + 1300 * seq,
                z=50.0 + seq,
                mission_type=0,
            )
        )
    return items


def as_tuples(items: list[MissionItem] | list[MavMissionItem]) -> list[tuple[object, ...]]:
    out = []
    for i in items:
        x = getattr(i, "x", None)
        x = x if x is not None else i.x_lat_e7  # type: ignore[union-attr]
        y = getattr(i, "y", None)
        y = y if y is not None else i.y_lon_e7  # type: ignore[union-attr]
        z = getattr(i, "z", None)
        z = z if z is not None else i.z_alt_m  # type: ignore[union-attr]
        out.append((i.seq, i.frame, i.command, i.param3, x, y, round(float(z), 3)))
    return out


def ground_station(url: str) -> tuple[Mavsdk, object]:
    """A MAVSDK ground station on ``url`` and the first autopilot it finds."""
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection_with_handle(url)
    system = sdk.first_autopilot(DEADLINE_S)
    if system is None:
        sdk.destroy()
        raise AssertionError(f"MAVSDK found no autopilot on {url} within {DEADLINE_S:g} s")
    return sdk, system


@pytest.fixture
def sitl() -> Iterator[MavlinkSitl]:
    with MavlinkSitl(PointMassVehicle(), port=0) as sim:
        yield sim


@pytest.fixture
def system(sitl: MavlinkSitl) -> Iterator[object]:
    sdk, found = ground_station(f"udpout://127.0.0.1:{sitl.port}")
    try:
        yield found
    finally:
        sdk.destroy()


def test_mavsdk_finds_gcs_sitl_on_its_default_address() -> None:
    """``gcs sitl`` on PX4 SITL's ports pushes to 14540 from boot, where MAVSDK's default
    ``udpin://0.0.0.0:14540`` listens (here on loopback: tests bind 127.0.0.1 only)."""
    with MavlinkSitl(PointMassVehicle(), links=PX4_SITL_LINKS) as sim:
        assert sorted(sim.ports) == [14580, 18570]
        sdk, system = ground_station("udpin://127.0.0.1:14540")
        try:
            telemetry = Telemetry(system)
            wait_until(lambda: telemetry.armed(), DEADLINE_S, "MAVSDK to see the vehicle armed")
        finally:
            sdk.destroy()


def test_health_all_ok_version_and_arm(sitl: MavlinkSitl, system: object) -> None:
    telemetry = Telemetry(system)
    # MAVSDK's usual "wait until healthy" loop ends (SYS_STATUS bits, GPS_RAW_INT, home).
    wait_until(telemetry.health_all_ok, DEADLINE_S, "MAVSDK's health_all_ok")
    health = telemetry.health()
    assert health.is_global_position_ok and health.is_home_position_ok and health.is_armable
    version = Info(system).get_version()  # from AUTOPILOT_VERSION
    assert (version.flight_sw_major, version.flight_sw_minor) == (1, 15)
    sitl_arm_before = sitl.armed
    Action(system).arm()  # raises unless COMMAND_ACK says ACCEPTED (MAVSDK sends NaNs)
    assert sitl_arm_before and sitl.armed
    wait_until(telemetry.armed, DEADLINE_S, "MAVSDK to see the vehicle armed")


def test_parameters_by_px4_names(sitl: MavlinkSitl, system: object) -> None:
    param = Param(system)
    assert param.get_param_float("COM_OF_LOSS_T") == pytest.approx(1.0)
    assert param.get_param_int("COM_OBL_RC_ACT") == 5  # Hold
    param.set_param_int("COM_OBL_RC_ACT", 3)  # Return
    assert param.get_param_int("COM_OBL_RC_ACT") == 3
    assert sitl.param_table.offboard_loss_action == 3
    param.set_param_float("COM_OF_LOSS_T", 2.5)
    assert sitl.param_table.offboard_loss_t_s == pytest.approx(2.5)
    everything = param.get_all_params()
    names = {p.name for p in everything.int_params} | {p.name for p in everything.float_params}
    assert {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "NAV_DLL_ACT", "FW_AIRSPD_MIN"} <= names


def test_a_parameter_set_with_the_wrong_type_fails_and_changes_nothing(
    sitl: MavlinkSitl, system: object
) -> None:
    """PX4 ignores a PARAM_SET whose type is not the parameter's and does not answer:
    MAVSDK's set times out and the vehicle keeps its value (MAVSDK must not be told
    WRONG_TYPE by a vehicle that changed the parameter all the same)."""
    param = Param(system)
    with pytest.raises(ParamError, match="TIMEOUT"):
        param.set_param_float("COM_OBL_RC_ACT", 3.0)  # an INT32 parameter
    with pytest.raises(ParamError, match="TIMEOUT"):
        param.set_param_int("COM_OF_LOSS_T", 2)  # a REAL32 one
    assert param.get_param_int("COM_OBL_RC_ACT") == 5
    assert param.get_param_float("COM_OF_LOSS_T") == pytest.approx(1.0)
    assert sitl.param_table.offboard_loss_action == 5


def test_action_arms_refuses_to_disarm_in_the_air_and_changes_modes(
    sitl: MavlinkSitl, system: object
) -> None:
    action, telemetry = Action(system), Telemetry(system)
    action.arm()  # armed already: PX4 accepts
    with pytest.raises(ActionError) as refused:
        action.disarm()  # in the air: PX4's TEMPORARILY_REJECTED
    assert refused.value.result is ActionResult.COMMAND_DENIED
    assert sitl.armed
    action.return_to_launch()
    assert sitl.mode.value == "AUTO.RTL"
    wait_until(
        lambda: telemetry.flight_mode().name == "RETURN_TO_LAUNCH", DEADLINE_S, "MAVSDK's RTL"
    )
    action.hold()
    assert sitl.mode.value == "AUTO.LOITER"
    for unsimulated in (action.land, action.takeoff, action.terminate):
        with pytest.raises(ActionError, match="UNSUPPORTED"):
            unsimulated()  # not simulated (docs/sitl.md), said so
    action.kill()  # a forced disarm: the motor stops
    assert not sitl.armed
    wait_until(lambda: not telemetry.armed(), DEADLINE_S, "MAVSDK to see it disarmed")
    action.arm()
    assert sitl.armed


def test_geofence_and_rally_points_round_trip(sitl: MavlinkSitl, system: object) -> None:
    """MAVSDK's upload_geofence and upload_rally_points (mission types 1 and 2), which PX4
    stores beside the mission."""
    mission = MissionRaw(system)
    mission.upload_mission(mavsdk_items(3))
    vertices = [
        MissionItem(
            seq=i, frame=5, command=5001, current=0, autocontinue=0, param1=4.0, param2=0.0,
            param3=0.0, param4=0.0, x=473977420 + 9000 * (i in (1, 2)),
            y=85455940 + 13000 * (i in (2, 3)), z=0.0, mission_type=1,
        )
        for i in range(4)
    ]  # fmt: skip
    rally = [
        MissionItem(
            seq=0, frame=6, command=5100, current=0, autocontinue=0, param1=0.0, param2=0.0,
            param3=0.0, param4=0.0, x=473980000, y=85460000, z=60.0, mission_type=2,
        )
    ]  # fmt: skip
    mission.upload_geofence(vertices)
    mission.upload_rally_points(rally)
    assert as_tuples(mission.download_geofence()) == as_tuples(vertices)
    assert as_tuples(mission.download_rallypoints()) == as_tuples(rally)
    assert as_tuples(mission.download_mission()) == as_tuples(mavsdk_items(3))
    assert len(sitl.mission.items_of(1)) == 4 and len(sitl.mission.items_of(2)) == 1


def test_a_cancelled_upload_frees_the_vehicle_at_once(sitl: MavlinkSitl) -> None:
    """MAVSDK's cancel_mission_upload sends MISSION_ACK(OPERATION_CANCELLED); PX4 ends the
    upload then, so a download right after it works (it timed out while the simulator
    went on asking for items for 5 s)."""
    with UdpRelay(sitl.port) as relay:
        sdk, system = ground_station(relay.connection_string.replace("udpout:", "udpout://"))
        try:
            mission = MissionRaw(system)
            mission.upload_mission(mavsdk_items(3))
            relay.block(message_ids=[73])  # MISSION_ITEM_INT never reaches the vehicle
            results: list[object] = []
            mission.upload_mission_async(mavsdk_items(6), lambda result, *_: results.append(result))
            wait_until(lambda: sitl.mission.receiving, DEADLINE_S, "the upload to start")
            mission.cancel_mission_upload()
            wait_until(lambda: not sitl.mission.busy, 3.0, "the vehicle to end the upload")
            relay.unblock()
            start = time.monotonic()
            assert as_tuples(mission.download_mission()) == as_tuples(mavsdk_items(3))
            assert time.monotonic() - start < 2.0
            wait_until(lambda: results, DEADLINE_S, "MAVSDK's upload callback")
        finally:
            sdk.destroy()


def test_mission_upload_download_and_current_item(sitl: MavlinkSitl, system: object) -> None:
    mission = MissionRaw(system)
    items = mavsdk_items(6)
    mission.upload_mission(items)
    assert as_tuples(sitl.mission.items) == as_tuples(items)
    assert as_tuples(mission.download_mission()) == as_tuples(items)
    mission.set_current_mission_item(2)  # MAV_CMD_DO_SET_MISSION_CURRENT
    wait_until(
        lambda: mission.mission_progress().current == 2,
        DEADLINE_S,
        "MISSION_CURRENT to say item 2",
    )
    with pytest.raises(MissionRawError):
        mission.set_current_mission_item(17)  # no such item: refused, not ignored


def test_offboard_after_one_attitude_setpoint_then_hold(sitl: MavlinkSitl, system: object) -> None:
    offboard = Offboard(system)
    offboard.set_attitude(Attitude(roll_deg=25.0, pitch_deg=3.0, yaw_deg=0.0, thrust_value=0.6))
    offboard.start()  # PX4's rule: the last setpoint is younger than COM_OF_LOSS_T
    assert sitl.mode.value == "OFFBOARD"
    # The aircraft flies the setpoint: it banks towards 25 degrees.
    wait_until(
        lambda: math.degrees(sitl.vehicle_state().roll_rad) > 15.0,
        DEADLINE_S,
        "the aircraft to bank to the setpoint",
    )
    Action(system).hold()
    assert sitl.mode.value == "AUTO.LOITER"
    telemetry = Telemetry(system)
    wait_until(lambda: telemetry.flight_mode().name == "HOLD", DEADLINE_S, "MAVSDK to report Hold")


def test_mavsdk_autopilot_servers_against_the_ground_station() -> None:
    """The ground station's mission protocol against MAVSDK's autopilot side: a mission
    uploaded arrives whole, and downloads back equal."""
    received: list[object] = []
    transport = UdpInTransport("127.0.0.1", 0)
    link = GcsLink(transport).open()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    try:
        sdk.add_any_connection_with_handle(f"udpout://127.0.0.1:{transport.address[1]}")
        server = MissionRawServer(sdk.server_component(0))
        server.subscribe_incoming_mission(lambda result, plan, *_: received.append(plan))
        link.wait_for_vehicle(DEADLINE_S)
        items = [
            MavMissionItem(
                seq=i.seq, frame=i.frame, command=i.command, current=i.current,
                autocontinue=i.autocontinue, param1=i.param1, param2=i.param2,
                param3=i.param3, param4=i.param4, x_lat_e7=i.x, y_lon_e7=i.y, z_alt_m=i.z,
            )
            for i in mavsdk_items(5)
        ]  # fmt: skip
        link.mission.upload(items)
        plan = wait_until(lambda: received, DEADLINE_S, "MAVSDK's incoming mission")[0]
        assert as_tuples(plan.mission_items) == as_tuples(items)  # type: ignore[attr-defined]
        assert as_tuples(link.mission.download()) == as_tuples(items)
    finally:
        sdk.destroy()
        link.close()


@pytest.mark.slow
def test_uploads_over_a_lossy_reordering_link_end_never_hang(sitl: MavlinkSitl) -> None:
    """20 % of the datagrams dropped and 10 % reordered, both ways: each of five MAVSDK
    uploads completes, or fails with MAVSDK's reason; none hangs, none leaves part of a
    mission on the vehicle."""
    outcomes: list[str] = []
    with UdpRelay(sitl.port, drop_fraction=0.2, reorder_fraction=0.1, seed=7) as relay:
        sdk, system = ground_station(relay.connection_string.replace("udpout:", "udpout://"))
        try:
            mission = MissionRaw(system)
            for attempt in range(5):
                items = mavsdk_items(8 + attempt)
                before = as_tuples(sitl.mission.items)
                start = time.monotonic()
                try:
                    mission.upload_mission(items)
                except MissionRawError as err:
                    outcomes.append(f"failed: {err}")
                    assert str(err), "a failure names its reason"
                    # Never a part: the vehicle kept the mission it had, or (when only its
                    # closing MISSION_ACK was lost, so MAVSDK timed out after the vehicle
                    # had every item) holds the whole new one, as PX4 does.
                    wait_until(lambda: not sitl.mission.receiving, DEADLINE_S, "the upload to end")
                    assert as_tuples(sitl.mission.items) in (before, as_tuples(items))
                else:
                    outcomes.append("completed")
                    assert as_tuples(sitl.mission.items) == as_tuples(items)
                # Bounded: PX4's own timeouts end a transfer well before this.
                assert time.monotonic() - start < 120.0
        finally:
            sdk.destroy()
    print("uploads over the lossy link:", outcomes)
    assert len(outcomes) == 5
