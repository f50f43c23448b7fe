"""A minimal PX4 ULog writer, for tests that need a ``.ulg`` without a PX4 on disk.

It writes what the ULog file format (PX4 docs, "ULog File Format") asks of a log: the
16-byte header (magic, version 1, start timestamp), the flag bits message, one format
message ``'F'`` per topic, one add-subscription ``'A'`` per topic instance and the data
messages ``'D'``, little-endian and unpadded. Enough for pyulog to read it back.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gcs.aircraft import Airframe

_MAGIC = b"ULog\x01\x12\x35"
_TYPES = {
    "uint64_t": "Q",
    "int64_t": "q",
    "uint32_t": "I",
    "int32_t": "i",
    "uint16_t": "H",
    "int16_t": "h",
    "uint8_t": "B",
    "int8_t": "b",
    "float": "f",
    "double": "d",
    "bool": "?",
}


@dataclass(frozen=True)
class Topic:
    """A uORB topic's layout: ``(type, name)`` fields, arrays as ``("float[4]", "q")``.
    The first field must be ``("uint64_t", "timestamp")`` (the format requires it)."""

    name: str
    fields: tuple[tuple[str, str], ...]

    def pack(self, values: dict[str, float | Sequence[float]]) -> bytes:
        out = b""
        for kind, name in self.fields:
            base, _, count = kind.partition("[")
            code = _TYPES[base]
            if count:
                n = int(count.rstrip("]"))
                seq = values[name]
                assert isinstance(seq, Sequence) and len(seq) == n, (self.name, name)
                out += struct.pack(f"<{n}{code}", *seq)
            else:
                out += struct.pack(f"<{code}", values[name])
        return out


def _message(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


class UlogWriter:
    """Topics first (:meth:`add`), then samples (:meth:`write`) in time order."""

    def __init__(self, path: Path, start_us: int = 0) -> None:
        # Held open across add() and write() calls; closed by close() or the with block.
        self._fh = open(path, "wb")  # noqa: SIM115
        self._fh.write(_MAGIC + b"\x01" + struct.pack("<Q", start_us))
        self._fh.write(_message(b"B", bytes(16) + bytes(24)))
        self._topics: dict[str, tuple[int, Topic]] = {}
        self._started = False

    def add(self, topic: Topic) -> None:
        assert not self._started, "topics are defined before the first sample"
        assert topic.fields[0] == ("uint64_t", "timestamp"), topic.name
        fields = "".join(f"{kind} {name};" for kind, name in topic.fields)
        self._fh.write(_message(b"F", f"{topic.name}:{fields}".encode()))
        self._topics[topic.name] = (len(self._topics), topic)

    def write(self, name: str, values: dict[str, float | Sequence[float]]) -> None:
        if not self._started:
            for msg_id, topic in self._topics.values():
                self._fh.write(_message(b"A", struct.pack("<BH", 0, msg_id) + topic.name.encode()))
            self._started = True
        msg_id, topic = self._topics[name]
        self._fh.write(_message(b"D", struct.pack("<H", msg_id) + topic.pack(values)))

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> UlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def csv_to_ulog(
    log_path: Path,
    ulog_path: Path,
    airframe: Airframe,
    *,
    legacy: bool = False,
    omit: str | None = None,
    invalid_airspeed_s: tuple[float, float] | None = None,
    wind_every_s: float = 0.0,
) -> Path:
    """The identification flight's log (tests/support/identification.py) as a PX4 ULog:
    vehicle_attitude (q, FRD body to NED), vehicle_local_position (NED height and
    velocity),
    airspeed_validated, wind and vehicle_thrust_setpoint whose ``xyz[0]`` is the
    airframe's PX4 mapping of the thrust demand. ``legacy`` writes what older PX4 logs
    have instead: vehicle_global_position (``vel_n, vel_e, vel_d``), airspeed,
    wind_estimate and actuator_controls_0 (``control[3]``).
    ``omit`` leaves one topic out; over ``invalid_airspeed_s`` (from, to) the airspeed is
    NaN, as PX4 logs an invalid airspeed. ``wind_every_s``: the wind only this often (PX4
    logs its estimate at 1 Hz), else at every row."""
    import numpy as np

    from gcs.core.frames import quat_wxyz_from_euler

    stamp = ("uint64_t", "timestamp")
    sample = ("uint64_t", "timestamp_sample")
    if legacy:
        airspeed = Topic(
            "airspeed",
            (stamp, ("float", "indicated_airspeed_m_s"), ("float", "true_airspeed_m_s"),
             ("float", "confidence")),
        )  # fmt: skip
        wind = Topic("wind_estimate", (stamp, ("float", "windspeed_north"),
                                       ("float", "windspeed_east")))  # fmt: skip
        thrust = Topic("actuator_controls_0", (stamp, ("float[8]", "control")))
    else:
        airspeed = Topic(
            "airspeed_validated",
            (stamp, ("float", "indicated_airspeed_m_s"), ("float", "calibrated_airspeed_m_s"),
             ("float", "true_airspeed_m_s")),
        )  # fmt: skip
        wind = Topic("wind", (stamp, sample, ("float", "windspeed_north"),
                              ("float", "windspeed_east")))  # fmt: skip
        thrust = Topic("vehicle_thrust_setpoint", (stamp, sample, ("float[3]", "xyz")))
    attitude = Topic("vehicle_attitude", (stamp, ("float[4]", "q")))
    position = Topic("vehicle_local_position", (stamp, ("float", "z"), ("float", "vx"),
                                                ("float", "vy"), ("float", "vz")))  # fmt: skip
    if legacy:
        position = Topic("vehicle_global_position", (stamp, ("float", "vel_n"),
                         ("float", "vel_e"), ("float", "vel_d")))  # fmt: skip
    topics = [t for t in (attitude, position, airspeed, wind, thrust) if t.name != omit]
    rows = np.genfromtxt(log_path, delimiter=",", names=True)
    boot_us = 30_000_000  # logging starts after boot: timestamps are not zero-based
    next_wind_us = 0
    with UlogWriter(ulog_path) as writer:
        for topic in topics:
            writer.add(topic)
        for r in rows:
            us = boot_us + round(float(r["t_s"]) * 1e6)
            tas = float(r["airspeed_m_s"])
            if invalid_airspeed_s and invalid_airspeed_s[0] <= r["t_s"] < invalid_airspeed_s[1]:
                tas = float("nan")
            throttle = airframe.thrust_map.throttle_from_thrust(float(r["thrust_cmd_n"]))
            q = quat_wxyz_from_euler(
                float(r["roll_rad"]), float(r["pitch_rad"]), float(r["yaw_rad"])
            )
            # Every field name is one topic's only, so one row of values serves them all.
            values: dict[str, float | Sequence[float]] = {
                "timestamp": us, "timestamp_sample": us, "q": [float(x) for x in q],
                "z": -float(r["z_m"]),
                "vx": float(r["vy_m_s"]), "vy": float(r["vx_m_s"]), "vz": -float(r["vz_m_s"]),
                "vel_n": float(r["vy_m_s"]), "vel_e": float(r["vx_m_s"]),
                "vel_d": -float(r["vz_m_s"]),
                "indicated_airspeed_m_s": tas, "calibrated_airspeed_m_s": tas,
                "true_airspeed_m_s": tas, "confidence": 1.0,
                "windspeed_north": float(r["wind_y_m_s"]),
                "windspeed_east": float(r["wind_x_m_s"]),
                "xyz": [throttle, 0.0, 0.0],
                "control": [0.0, 0.0, 0.0, throttle, 0.0, 0.0, 0.0, 0.0],
            }  # fmt: skip
            for topic in topics:
                if topic is wind and wind_every_s:
                    if us < next_wind_us:
                        continue
                    next_wind_us = us + round(wind_every_s * 1e6)
                writer.write(topic.name, values)
    return ulog_path
