"""The GCS link over each transport, its health figures, and STATUSTEXT delivery."""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from gcs.mavlink import GcsLink, LinkTimeoutError, StatusText
from gcs.mavlink.connection import UdpInTransport, open_transport
from gcs.mavlink.endpoint import MavlinkEndpoint, mavlink
from gcs.mavlink.relay import UdpRelay
from gcs.vehicle.pointmass import PointMassVehicle
from gcs.vehicle.sitl import MavlinkSitl
from tests.support.wait import wait_until

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(120)]

#: For what must come (heartbeats at 1 Hz, replies): a hang fails, a slow machine does not.
DEADLINE_S = 30.0


@pytest.fixture
def sitl() -> Iterator[MavlinkSitl]:
    with MavlinkSitl(PointMassVehicle(), port=0) as sim:
        yield sim


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_udpin_waits_for_a_vehicle_that_sends_first() -> None:
    """PX4 SITL style: the GCS listens, the vehicle sends to the GCS port."""
    port = free_udp_port()
    with (
        GcsLink(f"udpin:127.0.0.1:{port}").open() as link,
        MavlinkSitl(PointMassVehicle(), port=0, gcs_address=("127.0.0.1", port)),
    ):
        vehicle = link.wait_for_vehicle(DEADLINE_S)
        assert vehicle.is_px4
        link.set_mode("AUTO.RTL")  # commands reach the sitl at the learnt address
        link.wait_mode("AUTO.RTL", DEADLINE_S)


def test_tcp_transport_carries_mavlink() -> None:
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    heard: list[Any] = []  # what the GCS sent, as the vehicle parsed it
    done = threading.Event()

    def vehicle() -> None:
        conn, _ = server.accept()
        mav = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
        parser = mavlink.MAVLink(None)
        conn.settimeout(0.1)
        # A heartbeat every 0.1 s or so until the test is done with the link.
        while not done.is_set():
            hb = mav.heartbeat_encode(
                mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_PX4, 1, 0, 4
            )
            conn.sendall(bytes(hb.pack(mav)))
            with contextlib.suppress(TimeoutError):  # nothing from the GCS this round
                heard.extend(parser.parse_buffer(conn.recv(4096)) or [])
        conn.close()

    def gcs_heartbeat() -> bool:
        return any(m.get_type() == "HEARTBEAT" and m.type == mavlink.MAV_TYPE_GCS for m in heard)

    thread = threading.Thread(target=vehicle, daemon=True)
    thread.start()
    try:
        with GcsLink(f"tcp:127.0.0.1:{port}").open() as link:
            identity = link.wait_for_vehicle(DEADLINE_S)
            assert (identity.system_id, identity.is_px4, identity.is_fixed_wing) == (7, True, True)
            # The GCS heartbeat goes the other way.
            wait_until(gcs_heartbeat, DEADLINE_S, "the GCS heartbeat at the vehicle")
            done.set()  # the vehicle hangs up first
            thread.join(timeout=DEADLINE_S)
    finally:
        done.set()
        server.close()


def test_tcp_refused_is_a_clear_error() -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]  # bound, not listening: connection refused
        with pytest.raises(ConnectionError, match=f"tcp:127.0.0.1:{port}"):
            open_transport(f"tcp:127.0.0.1:{port}")


def test_serial_without_a_port_is_a_clear_error() -> None:
    with pytest.raises(ConnectionError, match=r"pyserial|cannot open the serial port"):
        open_transport("/dev/ttyDOES_NOT_EXIST:57600")


def test_no_vehicle_is_a_timeout_not_a_hang() -> None:
    transport = UdpInTransport("127.0.0.1", 0)
    with GcsLink(transport).open() as link:
        start = time.monotonic()
        with pytest.raises(LinkTimeoutError, match=r"no vehicle heartbeat .* within 0.3 s"):
            link.wait_for_vehicle(0.3)
        # It waited as long as it was told, and then gave up (a hang fails the module's
        # timeout instead).
        assert time.monotonic() - start >= 0.3
        assert not link.report().connected


def test_statustext_reaches_the_callback_and_the_queue(sitl: MavlinkSitl) -> None:
    seen: list[StatusText] = []
    with GcsLink(sitl.connection_string, on_statustext=seen.append).open() as link:
        link.wait_for_vehicle(DEADLINE_S)
        with pytest.raises(Exception, match="TEMPORARILY_REJECTED"):
            link.set_mode("OFFBOARD")
        # The callback runs once the text is queued.
        wait_until(lambda: seen, 30.0, "the STATUSTEXT that says why")
        texts = link.statustexts()
        assert [t.text for t in texts] == ["Switching to Offboard is currently not available"]
        assert texts[0].severity_name == "CRITICAL"
        assert seen == texts
        assert link.statustexts() == []  # drained


@pytest.mark.slow
def test_health_figures_on_a_lossy_link(sitl: MavlinkSitl) -> None:
    with (
        UdpRelay(sitl.port, drop_fraction=0.2, seed=3) as relay,
        GcsLink(relay.connection_string).open() as link,
    ):
        link.wait_for_vehicle(DEADLINE_S)
        assert link.request_telemetry({"ATTITUDE_QUATERNION": 50.0}) == {}
        with pytest.raises(ValueError, match="unknown MAVLink message 'FOO_BAR'"):
            link.request_telemetry({"FOO_BAR": 1.0})
        # Enough of the downlink for a fraction of a fifth to show (the estimate covers
        # the last few seconds: a few hundred messages, within +-0.08 at over 3 sigma).
        start = relay.counters()
        wait_until(
            lambda: relay.counters().down_forwarded - start.down_forwarded >= 400,
            120.0,
            "400 messages through the relay",
        )
        report = link.report()
        assert report.connected
        # Loss is estimated from the vehicle's sequence numbers (downlink only).
        assert 0.12 < report.loss_fraction < 0.28
        # The stream asked for arrives, thinned by the loss (how close to 50 Hz it comes
        # on a loaded machine is not the link's doing).
        assert 0.0 < report.rates_hz["ATTITUDE_QUATERNION"] < 50.0


def _one_heartbeat_over(listen: str, speak: str) -> None:
    """A vehicle on ``listen`` hears the GCS on ``speak`` and answers it."""
    vehicle_side = open_transport(listen)
    gcs = GcsLink(speak.format(port=vehicle_side.address[1])).open()  # type: ignore[attr-defined]
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    try:
        got = b""
        deadline = time.monotonic() + DEADLINE_S
        while not got and time.monotonic() < deadline:
            got = vehicle_side.read(0.2)  # the GCS heartbeat (1 Hz)
        assert got, f"nothing from the GCS over {speak}"
        heartbeat = mav.heartbeat_encode(
            mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_PX4, 1, 0, 4
        )
        wait_until(
            lambda: vehicle_side.write(bytes(heartbeat.pack(mav))) or gcs.vehicle,
            DEADLINE_S,
            f"the vehicle's heartbeat over {listen}",
        )
        assert gcs.vehicle is not None and gcs.vehicle.is_px4
    finally:
        gcs.close()
        vehicle_side.close()


def test_ipv6_loopback_carries_mavlink() -> None:
    _one_heartbeat_over("udpin://[::1]:0", "udpout://[::1]:{port}")


def test_tcpin_accepts_a_ground_station() -> None:
    _one_heartbeat_over("tcpin://127.0.0.1:0", "tcp://127.0.0.1:{port}")


def test_udpbcast_talks_to_whoever_answers() -> None:
    # Sent to the address given until the vehicle answers, then to the vehicle (a
    # broadcast address works the same way; loopback keeps the test on this machine).
    _one_heartbeat_over("udpin://127.0.0.1:0", "udpbcast:127.0.0.1:{port}")


class _TwoGroundStationsVehicle:
    """A vehicle on a link shared with a second ground station (system 255): it answers
    each request first to that one (DENIED, or a mission of 5 items), then to the one
    that asked. Only the answers addressed to this ground station are its own."""

    OTHER = (255, 190)

    def __init__(self) -> None:
        self.port = free_udp_port()
        self.endpoint = MavlinkEndpoint(open_transport(f"udpin:127.0.0.1:{self.port}"), 1, 1)
        self.endpoint.add_handler(self._on_message)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._heartbeats, daemon=True)

    def __enter__(self) -> _TwoGroundStationsVehicle:
        self.endpoint.start()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self.endpoint.close()

    def _heartbeats(self) -> None:
        heartbeat = self.endpoint.mav.heartbeat_encode(
            mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_PX4, 1, 0, 4
        )
        while not self._stop.wait(0.2):
            self.endpoint.send(heartbeat)

    def _on_message(self, msg: Any) -> None:
        mav, send = self.endpoint.mav, self.endpoint.send
        asker = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.get_type() == "COMMAND_LONG":
            send(mav.command_ack_encode(msg.command, mavlink.MAV_RESULT_DENIED, 0, 0, *self.OTHER))
            send(mav.command_ack_encode(msg.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, *asker))
        elif msg.get_type() == "MISSION_REQUEST_LIST":
            send(mav.mission_count_encode(*self.OTHER, 5, 0))
            send(mav.mission_count_encode(*asker, 0, 0))


def test_answers_to_another_ground_station_are_not_taken_for_ours() -> None:
    """MAVLink's target fields name the recipient: an ack or a mission count a vehicle
    sent to a second ground station on the link is not the answer to this one."""
    with (
        _TwoGroundStationsVehicle() as vehicle,
        GcsLink(f"udpout:127.0.0.1:{vehicle.port}").open() as link,
    ):
        link.wait_for_vehicle(DEADLINE_S)
        for _ in range(5):
            link.set_mode("AUTO.RTL")  # the DENIED to system 255 came first each time
        assert link.mission.download() == []  # not the other one's 5 items
