"""PX4 flight modes as MAVLink carries them (HEARTBEAT custom_mode, MAV_CMD_DO_SET_MODE).

PX4 packs its mode into the 32-bit ``custom_mode``: the main mode in bits 16-23 and the
sub mode (only AUTO has sub modes) in bits 24-31 (PX4 ``px4_custom_mode.h``). HEARTBEAT
sets ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`` in ``base_mode`` when ``custom_mode`` is valid,
and DO_SET_MODE takes ``param1 = base mode flags``, ``param2 = main``, ``param3 = sub``.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = [
    "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
    "MAV_MODE_FLAG_SAFETY_ARMED",
    "Px4Mode",
    "decode_custom_mode",
    "mode_name",
]

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128


class Px4Mode(StrEnum):
    """PX4 modes by the names QGroundControl shows (``AUTO.LOITER`` is "Hold")."""

    MANUAL = "MANUAL"
    ALTCTL = "ALTCTL"
    POSCTL = "POSCTL"
    ACRO = "ACRO"
    OFFBOARD = "OFFBOARD"
    STABILIZED = "STABILIZED"
    AUTO_READY = "AUTO.READY"
    AUTO_TAKEOFF = "AUTO.TAKEOFF"
    AUTO_LOITER = "AUTO.LOITER"
    AUTO_MISSION = "AUTO.MISSION"
    AUTO_RTL = "AUTO.RTL"
    AUTO_LAND = "AUTO.LAND"

    @property
    def main_mode(self) -> int:
        """PX4 ``PX4_CUSTOM_MAIN_MODE_*``."""
        return _ENCODING[self][0]

    @property
    def sub_mode(self) -> int:
        """PX4 ``PX4_CUSTOM_SUB_MODE_AUTO_*`` (0 outside AUTO)."""
        return _ENCODING[self][1]

    @property
    def custom_mode(self) -> int:
        """The HEARTBEAT ``custom_mode`` word."""
        return (self.main_mode << 16) | (self.sub_mode << 24)

    def do_set_mode_params(self) -> tuple[float, float, float]:
        """``(param1, param2, param3)`` of MAV_CMD_DO_SET_MODE for this mode."""
        return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(self.main_mode), float(self.sub_mode)

    @classmethod
    def parse(cls, name: str) -> Px4Mode:
        """A mode from its name, forgiving case and ``AUTO_LOITER`` / ``HOLD`` spellings."""
        key = name.strip().upper().replace("_", ".")
        key = _ALIASES.get(key, key)
        try:
            return cls(key)
        except ValueError:
            known = ", ".join(mode.value for mode in cls)
            raise ValueError(f"unknown PX4 mode {name!r}; known: {known}") from None


# (main, sub) from PX4 src/modules/commander/px4_custom_mode.h.
_ENCODING: dict[Px4Mode, tuple[int, int]] = {
    Px4Mode.MANUAL: (1, 0),
    Px4Mode.ALTCTL: (2, 0),
    Px4Mode.POSCTL: (3, 0),
    Px4Mode.AUTO_READY: (4, 1),
    Px4Mode.AUTO_TAKEOFF: (4, 2),
    Px4Mode.AUTO_LOITER: (4, 3),
    Px4Mode.AUTO_MISSION: (4, 4),
    Px4Mode.AUTO_RTL: (4, 5),
    Px4Mode.AUTO_LAND: (4, 6),
    Px4Mode.ACRO: (5, 0),
    Px4Mode.OFFBOARD: (6, 0),
    Px4Mode.STABILIZED: (7, 0),
}
_DECODING = {value: mode for mode, value in _ENCODING.items()}
_ALIASES = {
    "HOLD": "AUTO.LOITER",
    "LOITER": "AUTO.LOITER",
    "MISSION": "AUTO.MISSION",
    "RTL": "AUTO.RTL",
    "RETURN": "AUTO.RTL",
    "POSITION": "POSCTL",
    "ALTITUDE": "ALTCTL",
}


def decode_custom_mode(custom_mode: int) -> Px4Mode | None:
    """The PX4 mode in a HEARTBEAT ``custom_mode``, None when PX4 would not send it.

    A main mode without sub modes is decoded whatever the sub-mode byte holds, as
    QGroundControl does (PX4 leaves stale sub modes there in some versions).
    """
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    if main != 4:
        sub = 0
    return _DECODING.get((main, sub))


def mode_name(base_mode: int, custom_mode: int) -> str:
    """A display name for a HEARTBEAT's mode: the PX4 name or ``UNKNOWN(...)``."""
    if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return f"UNKNOWN(base_mode={base_mode})"
    mode = decode_custom_mode(custom_mode)
    if mode is None:
        return f"UNKNOWN(custom_mode=0x{custom_mode:08x})"
    return mode.value
