"""Connection strings and the byte transports behind them (UDP, TCP, serial).

Accepted forms (the ones QGroundControl, MAVSDK and pymavlink users already know):

==========================  ===================================================
``udpin:HOST:PORT``          listen on HOST:PORT; answer whoever sends to us
                             (PX4 SITL sends to the GCS on 14550 / 14540)
``udp:HOST:PORT``            the same as ``udpin`` (pymavlink's meaning)
``udpout:HOST:PORT``         send to HOST:PORT from an ephemeral local port
``tcp:HOST:PORT``            connect to a TCP server (reconnects when dropped)
``/dev/ttyUSB0:57600``       serial device with baud rate (default 57600)
``serial:/dev/ttyACM0:921600`` the same, explicitly
``COM3:57600``               a Windows serial port
==========================  ===================================================

A transport moves whole datagrams or byte chunks; MAVLink framing is done by the link.
"""

from __future__ import annotations

import contextlib
import re
import select
import socket
import threading
import time
from dataclasses import dataclass
from typing import Literal, Protocol

__all__ = [
    "ConnectionSpec",
    "ConnectionStringError",
    "TcpTransport",
    "Transport",
    "UdpInTransport",
    "UdpOutTransport",
    "open_transport",
    "parse_connection",
]

DEFAULT_BAUD = 57600
Kind = Literal["udpin", "udpout", "tcp", "serial"]

_FORMS = (
    "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
    "or a serial device with optional baud such as /dev/ttyUSB0:57600"
)


class ConnectionStringError(ValueError):
    """A connection string that is not one of the accepted forms."""


@dataclass(frozen=True)
class ConnectionSpec:
    """A parsed connection string."""

    kind: Kind
    host: str | None = None
    port: int | None = None
    device: str | None = None
    baud: int | None = None

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.device}:{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


def _port(text: str, original: str, allow_zero: bool) -> int:
    if not text.isdigit():
        raise ConnectionStringError(f"{original!r}: port {text!r} is not a number; use {_FORMS}")
    port = int(text)
    low = 0 if allow_zero else 1
    if not low <= port <= 65535:
        raise ConnectionStringError(f"{original!r}: port {port} is outside {low}..65535")
    return port


#: Network schemes and the kind each names (bare ``udp`` listens: pymavlink's meaning).
_NETWORK_KINDS: dict[str, Kind] = {
    "udpin": "udpin",
    "udp": "udpin",
    "udpout": "udpout",
    "tcp": "tcp",
}


def parse_connection(text: str) -> ConnectionSpec:
    """Parse a connection string; :class:`ConnectionStringError` says what is wrong.

    ``udpin`` accepts port 0 (the system picks a free port: handy in tests).
    """
    original = text
    text = text.strip()
    if not text:
        raise ConnectionStringError(f"empty connection string; use {_FORMS}")
    scheme, sep, rest = text.partition(":")
    scheme_lower = scheme.lower()
    kind = _NETWORK_KINDS.get(scheme_lower)
    if sep and kind is not None:
        host, sep2, port_text = rest.rpartition(":")
        if not sep2 or not host:
            raise ConnectionStringError(f"{original!r}: expected {scheme_lower}:HOST:PORT")
        port = _port(port_text, original, allow_zero=kind == "udpin")
        return ConnectionSpec(kind=kind, host=host, port=port)
    if scheme_lower == "serial" and sep:
        text = rest
    if text.startswith("/dev/") or re.match(r"(?i)^com\d+(:|$)", text):
        device, sep3, baud_text = text.rpartition(":")
        if not sep3:
            device, baud_text = text, str(DEFAULT_BAUD)
        if not device:
            raise ConnectionStringError(f"{original!r}: no serial device")
        if not baud_text.isdigit() or int(baud_text) <= 0:
            raise ConnectionStringError(f"{original!r}: baud {baud_text!r} is not a number")
        return ConnectionSpec(kind="serial", device=device, baud=int(baud_text))
    raise ConnectionStringError(f"{original!r} is not a connection string; use {_FORMS}")


class Transport(Protocol):
    """Bytes in and out. ``read`` returns ``b""`` when nothing came within the timeout."""

    @property
    def description(self) -> str: ...

    def write(self, data: bytes) -> None: ...

    def read(self, timeout_s: float) -> bytes: ...

    def close(self) -> None: ...


def _resolve(host: str, port: int) -> tuple[str, int]:
    # AF_INET: the address is an IPv4 (host, port) pair, never IPv6's 4-tuple.
    address = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4]
    return str(address[0]), int(address[1])


def _receive(
    sock: socket.socket, closed: bool, timeout_s: float
) -> tuple[bytes, tuple[str, int] | None]:
    """One datagram and its sender within ``timeout_s``; ``(b"", None)`` if none came."""
    if closed:
        return b"", None
    try:
        ready, _, _ = select.select([sock], [], [], max(0.0, timeout_s))
        if not ready:
            return b"", None
        data, addr = sock.recvfrom(65535)
    except (OSError, ValueError):  # closed under us, or an ICMP error surfaced
        return b"", None
    return data, addr


class UdpInTransport:
    """Listen on a UDP port; send to every peer heard from in the last ``peer_timeout_s``.

    ``initial_peer`` is sent to from the start and never expires, which is how PX4 SITL
    talks to a GCS that has not spoken yet.
    """

    def __init__(
        self,
        host: str,
        port: int,
        initial_peer: tuple[str, int] | None = None,
        peer_timeout_s: float = 10.0,
    ) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self._peer_timeout_s = peer_timeout_s
        self._fixed_peer = _resolve(*initial_peer) if initial_peer else None
        self._peers: dict[tuple[str, int], float] = {}
        self._lock = threading.Lock()
        self._closed = False

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port), useful after binding port 0."""
        return self._sock.getsockname()[:2]

    @property
    def description(self) -> str:
        host, port = self.address
        return f"udpin:{host}:{port}"

    def peers(self) -> list[tuple[str, int]]:
        """Addresses that writes go to now."""
        now = time.monotonic()
        with self._lock:
            live = [a for a, t in self._peers.items() if now - t < self._peer_timeout_s]
        if self._fixed_peer and self._fixed_peer not in live:
            live.append(self._fixed_peer)
        return live

    def write(self, data: bytes) -> None:
        for peer in self.peers():
            # A peer that went away must not take the link down with it.
            with contextlib.suppress(OSError):
                self._sock.sendto(data, peer)

    def read(self, timeout_s: float) -> bytes:
        data, addr = _receive(self._sock, self._closed, timeout_s)
        if addr is not None:
            with self._lock:
                self._peers[addr[:2]] = time.monotonic()
        return data

    def close(self) -> None:
        self._closed = True
        self._sock.close()


class UdpOutTransport:
    """Send to a fixed UDP address from an ephemeral port; accept replies on that port."""

    def __init__(self, host: str, port: int) -> None:
        self._target = _resolve(host, port)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # Bind on the interface that reaches the target (loopback stays loopback).
        self._sock.bind(("127.0.0.1" if self._target[0].startswith("127.") else "0.0.0.0", 0))
        self._closed = False

    @property
    def description(self) -> str:
        return f"udpout:{self._target[0]}:{self._target[1]}"

    def write(self, data: bytes) -> None:
        with contextlib.suppress(OSError):
            self._sock.sendto(data, self._target)

    def read(self, timeout_s: float) -> bytes:
        return _receive(self._sock, self._closed, timeout_s)[0]

    def close(self) -> None:
        self._closed = True
        self._sock.close()


class TcpTransport:
    """A TCP client that reconnects (at most once a second) when the server drops it."""

    def __init__(self, host: str, port: int, connect_timeout_s: float = 2.0) -> None:
        self._address = (host, port)
        self._connect_timeout_s = connect_timeout_s
        self._sock: socket.socket | None = None
        self._lock = threading.Lock()
        self._next_attempt = 0.0
        self._closed = False
        self._connect()
        if self._sock is None:
            raise ConnectionError(f"tcp:{host}:{port}: connection refused or timed out")

    @property
    def description(self) -> str:
        return f"tcp:{self._address[0]}:{self._address[1]}"

    def _connect(self) -> None:
        now = time.monotonic()
        if self._closed or now < self._next_attempt:
            return
        self._next_attempt = now + 1.0
        try:
            sock = socket.create_connection(self._address, timeout=self._connect_timeout_s)
        except OSError:
            return
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock

    def _drop(self) -> None:
        with self._lock:
            if self._sock is not None:
                self._sock.close()
                self._sock = None

    def write(self, data: bytes) -> None:
        with self._lock:
            sock = self._sock
            if sock is None:
                return
            try:
                sock.sendall(data)
            except OSError:
                sock.close()
                self._sock = None

    def read(self, timeout_s: float) -> bytes:
        if self._sock is None:
            with self._lock:
                self._connect()
            if self._sock is None:
                time.sleep(min(timeout_s, 0.1))
                return b""
        sock = self._sock
        try:
            ready, _, _ = select.select([sock], [], [], max(0.0, timeout_s))
            if not ready:
                return b""
            data = sock.recv(65535)
        except (OSError, ValueError):
            data = b""
            self._drop()
            return data
        if not data:  # orderly shutdown by the server
            self._drop()
        return data

    def close(self) -> None:
        self._closed = True
        self._drop()


class SerialTransport:
    """A serial port (telemetry radio, USB). Needs the optional ``pyserial`` package."""

    def __init__(self, device: str, baud: int) -> None:
        try:
            import serial  # optional dependency: only serial links need it
        except ImportError as exc:
            raise ConnectionError(
                f"{device}: serial links need the pyserial package (pip install pyserial)"
            ) from exc
        self._device = device
        self._baud = baud
        try:
            self._port = serial.Serial(device, baudrate=baud, timeout=0)
        except (OSError, ValueError, serial.SerialException) as exc:
            raise ConnectionError(f"{device}:{baud}: cannot open the serial port: {exc}") from exc

    @property
    def description(self) -> str:
        return f"{self._device}:{self._baud}"

    def write(self, data: bytes) -> None:
        with contextlib.suppress(OSError):
            self._port.write(data)

    def read(self, timeout_s: float) -> bytes:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                data = self._port.read(4096)
            except OSError:
                data = b""
            if data or time.monotonic() >= deadline:
                return data
            time.sleep(0.005)

    def close(self) -> None:
        self._port.close()


def open_transport(spec: ConnectionSpec | str) -> Transport:
    """Open the transport a connection string names."""
    if isinstance(spec, str):
        spec = parse_connection(spec)
    if spec.kind == "udpin":
        assert spec.host is not None and spec.port is not None
        return UdpInTransport(spec.host, spec.port)
    if spec.kind == "udpout":
        assert spec.host is not None and spec.port is not None
        return UdpOutTransport(spec.host, spec.port)
    if spec.kind == "tcp":
        assert spec.host is not None and spec.port is not None
        return TcpTransport(spec.host, spec.port)
    assert spec.device is not None and spec.baud is not None
    return SerialTransport(spec.device, spec.baud)
