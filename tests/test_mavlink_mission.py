"""Mission protocol over real UDP on loopback, against the simulator, with and without loss."""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import replace

import pytest

from gcs.mavlink import GcsLink, MissionServer, MissionTimeouts, MissionTransferError
from gcs.mavlink.mission_protocol import item_from_message
from gcs.mavlink.relay import UdpRelay
from gcs.mission import (
    Loiter,
    LoiterExit,
    MavMissionItem,
    Mission,
    MissionError,
    Waypoint,
    to_mav_items,
)
from gcs.vehicle.pointmass import PointMassVehicle
from gcs.vehicle.px4.vehicle import MavlinkVehicle
from gcs.vehicle.sitl import PX4_DEFAULT_HOME, MavlinkSitl

pytestmark = pytest.mark.timeout(120)

HOME = PX4_DEFAULT_HOME
NAV_WAYPOINT = 16
NAV_LOITER_TURNS = 18
NAV_VTOL_TAKEOFF = 84
DO_JUMP = 177
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_MISSION = 2


def raw_items(count: int) -> list[MavMissionItem]:
    """Waypoints on a spiral, a loiter every fifth item, a final DO_JUMP: every field used."""
    items = []
    for seq in range(count - 1):
        loiter = seq % 5 == 4
        items.append(
            MavMissionItem(
                seq=seq,
                frame=FRAME_GLOBAL_RELATIVE_ALT_INT,
                command=NAV_LOITER_TURNS if loiter else NAV_WAYPOINT,
                current=int(seq == 0),
                autocontinue=1,
                param1=2.0 if loiter else 0.0,
                param2=0.0,
                param3=-60.0 if loiter else 0.0,  # counter-clockwise
                param4=float("nan") if not loiter else 0.0,
                x_lat_e7=473977420 + 1234 * seq,
                y_lon_e7=85455940 - 987 * seq * (-1) ** seq,
                z_alt_m=50.0 + 2.5 * seq,
            )
        )
    items.append(
        MavMissionItem(count - 1, FRAME_MISSION, DO_JUMP, 0, 1, 0.0, -1.0, 0.0, 0.0, 0, 0, 0.0)
    )
    return items


def same_items(a: list[MavMissionItem], b: list[MavMissionItem]) -> bool:
    # NaN (an unset parameter) survives the trip but never compares equal: compare reprs.
    return [repr(x) for x in a] == [repr(x) for x in b]


@pytest.fixture
def sitl() -> Iterator[MavlinkSitl]:
    with MavlinkSitl(PointMassVehicle(), port=0) as sim:
        yield sim


def open_link(connection: str, timeouts: MissionTimeouts | None = None) -> GcsLink:
    link = GcsLink(connection, mission_timeouts=timeouts).open()
    link.wait_for_vehicle(30.0)  # a deadline, not a requirement: heartbeats come at 1 Hz
    return link


def test_upload_then_download_keeps_every_item(sitl: MavlinkSitl) -> None:
    items = raw_items(25)
    with open_link(sitl.connection_string) as link:
        link.mission.upload(items)
        assert same_items(sitl.mission.items, items)
        assert same_items(link.mission.download(), items)
        assert link.mission.last_resends == 0
        link.mission.upload([])
        assert sitl.mission.items == []
        assert link.mission.download() == []
        link.mission.upload(items[:3])
        link.mission.clear()
        assert sitl.mission.items == []


def test_upload_refuses_badly_numbered_items(sitl: MavlinkSitl) -> None:
    items = raw_items(3)
    with open_link(sitl.connection_string) as link, pytest.raises(ValueError, match="seq"):
        link.mission.upload([items[1], items[0]])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_transfers_through_a_relay_dropping_20_percent(sitl: MavlinkSitl, seed: int) -> None:
    """Retries carry the transfer through 20% loss; if they run out, the error says so."""
    items = raw_items(12)
    with (
        UdpRelay(sitl.port, drop_fraction=0.2, seed=seed) as relay,
        open_link(relay.connection_string) as link,
    ):
        # Worst case by the protocol: every step uses all its retries, 1.5 s each.
        bound_s = (len(items) + 1) * 6 * 1.5
        outcomes = []
        for transfer in ("upload", "download"):
            start = time.monotonic()
            try:
                if transfer == "upload":
                    link.mission.upload(items)
                    assert same_items(sitl.mission.items, items)
                else:
                    assert same_items(link.mission.download(), items)
                outcomes.append("ok")
            except MissionTransferError as err:
                message = str(err)
                assert "retries" in message or "refused" in message, message
                outcomes.append(message)
            assert time.monotonic() - start < bound_s
        counters = relay.counters()
        dropped = counters.up_dropped + counters.down_dropped
        total = dropped + counters.up_forwarded + counters.down_forwarded
        assert 0.15 < dropped / total < 0.25
        # With 5 retries per step a 12-item transfer fails well under 5% of the time.
        assert outcomes.count("ok") >= 1, outcomes


def test_a_silent_vehicle_gives_a_clear_error_in_bounded_time(sitl: MavlinkSitl) -> None:
    timeouts = MissionTimeouts(reply_s=0.2, item_s=0.05, retries=2)
    with UdpRelay(sitl.port) as relay, open_link(relay.connection_string, timeouts) as link:
        relay.block()
        for transfer in (lambda: link.mission.upload(raw_items(4)), link.mission.download):
            start = time.monotonic()
            with pytest.raises(MissionTransferError, match=r"no reply from the vehicle.*2 retries"):
                transfer()
            # Bounded: it gave each of its three tries the reply time, then gave up (a
            # hang fails the module's timeout instead).
            assert time.monotonic() - start >= 3 * 0.2


def test_vehicle_side_gives_up_and_keeps_its_old_mission(sitl: MavlinkSitl) -> None:
    """The GCS vanishes mid-upload: the vehicle cancels after its retries, mission kept."""
    old = raw_items(3)
    sitl.set_mission(old)
    with UdpRelay(sitl.port) as relay, open_link(relay.connection_string) as link:
        # Items never reach the vehicle: it re-requests, then cancels; the GCS hears that.
        relay.block(message_ids=[73])  # MISSION_ITEM_INT
        with pytest.raises(MissionTransferError, match=r"OPERATION_CANCELLED|retries"):
            link.mission.upload(raw_items(6))
    assert same_items(sitl.mission.items, old)


def paper_like_mission() -> Mission:
    return Mission(
        name="racetrack",
        home=HOME,
        items=(
            Loiter(47.3990, 8.5440, 50.0, 45.0, clockwise=True, exit=LoiterExit.TURNS, turns=1),
            Waypoint(47.4000, 8.5470, 50.0),
            Waypoint(47.4005, 8.5500, 55.0),
            Loiter(47.3995, 8.5520, 60.0, 45.0, clockwise=False, exit=LoiterExit.TURNS, turns=2),
            Waypoint(47.3980, 8.5490, 55.0),
        ),
    ).with_settings(loop_to=0)


def test_vehicle_push_and_pull_round_trip(sitl: MavlinkSitl) -> None:
    mission = paper_like_mission()
    vehicle = MavlinkVehicle(sitl.connection_string)
    vehicle.connect()
    try:
        vehicle.push_mission(mission)
        assert same_items(sitl.mission.items, to_mav_items(mission))
        pulled = vehicle.pull_mission(name="racetrack")
        assert pulled.items == mission.items
        assert pulled.settings.loop_to == 0
        assert pulled.home == HOME  # the vehicle's HOME_POSITION
    finally:
        vehicle.close()


def test_vtol_takeoff_in_the_vehicle_mission_is_named(sitl: MavlinkSitl) -> None:
    items = to_mav_items(paper_like_mission().with_settings(loop_to=None))
    vtol = MavMissionItem(
        1, FRAME_GLOBAL_RELATIVE_ALT_INT, NAV_VTOL_TAKEOFF, 0, 1, 0.0, 0.0, 0.0, 0.0,
        473990000, 85440000, 30.0,
    )  # fmt: skip
    items = [items[0], vtol] + [
        MavMissionItem(**{**item.__dict__, "seq": item.seq + 1}) for item in items[1:]
    ]
    sitl.set_mission(items)
    vehicle = MavlinkVehicle(sitl.connection_string)
    vehicle.connect()
    try:
        with pytest.raises(MissionError, match=r"item 1: command 84 \(NAV_VTOL_TAKEOFF\)"):
            vehicle.pull_mission()
        assert sitl.mode.value == "AUTO.LOITER"  # nothing was flown
        assert not vehicle.offboard_active
    finally:
        vehicle.close()


def close_items(a: list[MavMissionItem], b: list[MavMissionItem]) -> bool:
    """Equal but for float32 coordinates: MISSION_ITEM carries degrees in a float32,
    about 4e-6 deg (0.4 m) of resolution at 47 deg: why MISSION_ITEM_INT replaced it."""
    return len(a) == len(b) and all(
        abs(x.x_lat_e7 - y.x_lat_e7) <= 40
        and abs(x.y_lon_e7 - y.y_lon_e7) <= 40
        and same_items([replace(x, x_lat_e7=0, y_lon_e7=0)], [replace(y, x_lat_e7=0, y_lon_e7=0)])
        for x, y in zip(a, b, strict=True)
    )


def test_deprecated_float_messages_both_ways(sitl: MavlinkSitl) -> None:
    """MISSION_REQUEST is answered with MISSION_ITEM (degrees), on both sides."""
    items = raw_items(6)
    # A vehicle that asks with MISSION_REQUEST: the GCS must answer with MISSION_ITEM.
    sitl.mission = MissionServer(sitl.endpoint, request_int=False)
    with open_link(sitl.connection_string) as link:
        link.mission.upload(items)
        assert close_items(sitl.mission.items, items)
        assert not same_items(sitl.mission.items, items)  # float32 did round
        # A GCS that asks with MISSION_REQUEST gets MISSION_ITEM in degrees (in a
        # download: MISSION_REQUEST_LIST first, then the items in order, as PX4 wants).
        with link.endpoint.subscription(("MISSION_COUNT", "MISSION_ITEM"), (1, 1)) as sub:
            link.send(link.mav.mission_request_list_encode(1, 1, 0))
            count = sub.get(30.0)
            assert count is not None and count.get_type() == "MISSION_COUNT"
            assert count.count == 6
            for seq in range(3):
                link.send(link.mav.mission_request_encode(1, 1, seq, 0))
                msg = sub.get(30.0)
                assert msg is not None and msg.get_type() == "MISSION_ITEM"
            link.send(link.mav.mission_ack_encode(1, 1, 0, 0))
        assert msg.seq == 2
        assert msg.x == pytest.approx(items[2].x_lat_e7 / 1e7, abs=1e-5)
        assert close_items([item_from_message(msg)], [items[2]])
