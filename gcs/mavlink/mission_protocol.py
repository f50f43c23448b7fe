"""The MAVLink mission micro-service, both sides (mavlink.io "Mission Protocol").

Upload (GCS -> vehicle)::

    GCS  MISSION_COUNT(n)            ->
         <- MISSION_REQUEST_INT(0)        vehicle
    GCS  MISSION_ITEM_INT(0)         ->
         ...                              (n times)
         <- MISSION_ACK(ACCEPTED)         vehicle

Download (vehicle -> GCS)::

    GCS  MISSION_REQUEST_LIST        ->
         <- MISSION_COUNT(n)              vehicle
    GCS  MISSION_REQUEST_INT(i)      ->   (n times)
         <- MISSION_ITEM_INT(i)           vehicle
    GCS  MISSION_ACK(ACCEPTED)       ->

Timeouts and retries are the protocol's defaults: the ground station waiting for a reply
resends its last message after 1500 ms (250 ms when it waits for a mission item), at
most five times, then gives up with a clear error. The vehicle side re-requests a
missing item every 250 ms until 5 s pass without a message, and refuses what PX4's
mission manager refuses (:class:`MissionServer`). Both sides
answer the deprecated MISSION_REQUEST with a MISSION_ITEM (float coordinates) as the
specification asks.
Every wait has a deadline: a transfer ends in success or an exception, never a hang.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcs.mission import MavMissionItem

from .endpoint import MavlinkEndpoint, Message, Subscription, mavlink

__all__ = [
    "MissionClient",
    "MissionServer",
    "MissionTimeouts",
    "MissionTransferError",
    "item_from_message",
]

_log = logging.getLogger(__name__)

MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
ACCEPTED = mavlink.MAV_MISSION_ACCEPTED

# Frames whose x/y are latitude/longitude (degE7 in the _INT messages, degrees in the
# float ones) and whose x/y are local metres (times 1e4 in the _INT messages).
_GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
_LOCAL_FRAMES = frozenset({1, 4, 7, 8, 9, 12, 20, 21})


@dataclass(frozen=True)
class MissionTimeouts:
    """The protocol's timing (defaults from the MAVLink mission protocol)."""

    reply_s: float = 1.5
    item_s: float = 0.25
    retries: int = 5
    #: The vehicle side gives an upload up after this long without a message from the
    #: ground station, re-requesting every ``item_s`` meanwhile (PX4's MavlinkMissionManager).
    give_up_s: float = 5.0


class MissionTransferError(RuntimeError):
    """A mission transfer that did not complete: no reply, or the other side refused."""


def mission_result_name(result: int) -> str:
    """``MAV_MISSION_*`` name of a MISSION_ACK type."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry else f"MAV_MISSION_RESULT({result})"


def _xy_scale(frame: int) -> float:
    if frame in _GLOBAL_FRAMES:
        return 1e7
    if frame in _LOCAL_FRAMES:
        return 1e4
    return 1.0  # MAV_FRAME_MISSION: x, y are plain params 5 and 6


def item_from_message(msg: Message) -> MavMissionItem:
    """A :class:`MavMissionItem` from a MISSION_ITEM_INT or a (float) MISSION_ITEM."""
    if msg.get_type() == "MISSION_ITEM_INT":
        x, y = int(msg.x), int(msg.y)
    else:
        scale = _xy_scale(msg.frame)
        x, y = round(msg.x * scale), round(msg.y * scale)
    return MavMissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x_lat_e7=x,
        y_lon_e7=y,
        z_alt_m=float(msg.z),
    )


def _item_message(
    endpoint: MavlinkEndpoint,
    item: MavMissionItem,
    target: tuple[int, int],
    as_int: bool,
    mission_type: int = MISSION_TYPE_MISSION,
    current: int | None = None,
) -> Message:
    flag = item.current if current is None else current
    if as_int:
        return endpoint.mav.mission_item_int_encode(
            target[0], target[1], item.seq, item.frame, item.command, flag,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x_lat_e7, item.y_lon_e7, item.z_alt_m, mission_type,
        )  # fmt: skip
    scale = _xy_scale(item.frame)
    return endpoint.mav.mission_item_encode(
        target[0], target[1], item.seq, item.frame, item.command, flag,
        item.autocontinue, item.param1, item.param2, item.param3, item.param4,
        item.x_lat_e7 / scale, item.y_lon_e7 / scale, item.z_alt_m, mission_type,
    )  # fmt: skip


def _item_numbered(seq: int) -> Callable[[Message], bool]:
    """Accepts the mission item ``seq`` (either message kind) and nothing else."""

    def accept(msg: Message) -> bool:
        return msg.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM") and int(msg.seq) == seq

    return accept


def _mission_type(msg: Message) -> int:
    return int(getattr(msg, "mission_type", MISSION_TYPE_MISSION))


class MissionClient:
    """The ground-station side: upload, download and clear the vehicle's mission.

    ``target`` returns the vehicle's ``(system, component)``; one transfer runs at a
    time (a second caller waits for the first).
    """

    def __init__(
        self,
        endpoint: MavlinkEndpoint,
        target: Callable[[], tuple[int, int]],
        timeouts: MissionTimeouts | None = None,
    ) -> None:
        self._endpoint = endpoint
        self._target = target
        self.timeouts = timeouts or MissionTimeouts()
        self._lock = threading.Lock()
        #: Messages sent again because no reply came, in the last transfer.
        self.last_resends = 0

    def upload(self, items: Sequence[MavMissionItem]) -> None:
        """Replace the vehicle's mission with ``items`` (``seq`` must be 0, 1, 2, ...)."""
        for index, item in enumerate(items):
            if item.seq != index:
                raise ValueError(f"mission item {index} has seq {item.seq}; expected {index}")
        with self._lock:
            self._upload(list(items))

    def _upload(self, items: list[MavMissionItem]) -> None:
        ep, t = self._endpoint, self.timeouts
        target = self._target()
        count = len(items)
        types = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
        with ep.subscription(types, source=target) as sub:
            last_sent = ep.mav.mission_count_encode(
                target[0], target[1], count, MISSION_TYPE_MISSION
            )
            stage = "MISSION_COUNT"
            highest_sent = -1
            retries = 0
            self.last_resends = 0
            ep.send(last_sent)
            deadline = time.monotonic() + t.reply_s
            while True:
                msg = sub.get_until(deadline)
                if msg is None:
                    retries += 1
                    if retries > t.retries:
                        raise MissionTransferError(
                            f"mission upload failed: no reply from the vehicle to {stage} "
                            f"after {t.retries} retries ({t.reply_s:g} s each); "
                            f"{highest_sent + 1} of {count} items were sent"
                        )
                    self.last_resends += 1
                    ep.send(last_sent)
                    deadline = time.monotonic() + t.reply_s
                    continue
                if _mission_type(msg) != MISSION_TYPE_MISSION:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    if msg.type == ACCEPTED:
                        if highest_sent == count - 1:
                            return
                        # An ACCEPTED before we sent everything answers some earlier
                        # transfer; this one is still going.
                        continue
                    where = f"item {highest_sent}" if highest_sent >= 0 else "the item count"
                    raise MissionTransferError(
                        f"mission upload refused by the vehicle at {where}: "
                        f"{mission_result_name(msg.type)}"
                    )
                seq = int(msg.seq)
                if not 0 <= seq < count:
                    raise MissionTransferError(
                        f"mission upload: the vehicle asked for item {seq} of {count}"
                    )
                last_sent = _item_message(
                    ep, items[seq], target, as_int=msg.get_type() == "MISSION_REQUEST_INT"
                )
                stage = f"MISSION_ITEM_INT {seq}"
                if seq > highest_sent:
                    highest_sent = seq
                    retries = 0  # progress: each step gets its own retries
                ep.send(last_sent)
                deadline = time.monotonic() + t.reply_s

    def download(self) -> list[MavMissionItem]:
        """The vehicle's mission items, in order."""
        with self._lock:
            return self._download()

    def _download(self) -> list[MavMissionItem]:
        ep, t = self._endpoint, self.timeouts
        target = self._target()
        types = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK")
        self.last_resends = 0
        with ep.subscription(types, source=target) as sub:
            request = ep.mav.mission_request_list_encode(target[0], target[1], MISSION_TYPE_MISSION)
            count_msg = self._exchange(
                sub,
                request,
                t.reply_s,
                lambda m: m.get_type() == "MISSION_COUNT",
                "MISSION_REQUEST_LIST",
            )
            count = int(count_msg.count)
            items: list[MavMissionItem] = []
            for seq in range(count):
                request = ep.mav.mission_request_int_encode(
                    target[0], target[1], seq, MISSION_TYPE_MISSION
                )
                item_msg = self._exchange(
                    sub,
                    request,
                    t.item_s,
                    _item_numbered(seq),
                    f"MISSION_REQUEST_INT {seq} (of {count})",
                )
                items.append(item_from_message(item_msg))
            # The vehicle needs no answer to this ack; if it is lost the vehicle times out.
            ep.send(ep.mav.mission_ack_encode(target[0], target[1], ACCEPTED, MISSION_TYPE_MISSION))
            return items

    def clear(self) -> None:
        """Delete the vehicle's mission (MISSION_CLEAR_ALL)."""
        ep, t = self._endpoint, self.timeouts
        with self._lock:
            target = self._target()
            with ep.subscription(("MISSION_ACK",), source=target) as sub:
                request = ep.mav.mission_clear_all_encode(
                    target[0], target[1], MISSION_TYPE_MISSION
                )
                self.last_resends = 0
                self._exchange(
                    sub,
                    request,
                    t.reply_s,
                    lambda m: m.get_type() == "MISSION_ACK",
                    "MISSION_CLEAR_ALL",
                )

    def _exchange(
        self,
        sub: Subscription,
        request: Message,
        timeout_s: float,
        accept: Callable[[Message], bool],
        stage: str,
    ) -> Message:
        """Send ``request`` until a message ``accept`` takes arrives; raise on refusal."""
        ep, t = self._endpoint, self.timeouts
        for attempt in range(t.retries + 1):
            if attempt:
                self.last_resends += 1
            ep.send(request)
            deadline = time.monotonic() + timeout_s
            while (msg := sub.get_until(deadline)) is not None:
                if _mission_type(msg) != MISSION_TYPE_MISSION:
                    continue
                if msg.get_type() == "MISSION_ACK" and msg.type != ACCEPTED:
                    raise MissionTransferError(
                        f"mission transfer refused by the vehicle at {stage}: "
                        f"{mission_result_name(msg.type)}"
                    )
                if accept(msg):
                    return msg
        raise MissionTransferError(
            f"mission transfer failed: no reply from the vehicle to {stage} after "
            f"{t.retries} retries ({timeout_s:g} s each)"
        )


#: The mission types PX4 stores (MAV_MISSION_TYPE), and how many items each holds
#: (PX4's dataman sizes: the mission's is ``max_items``).
MISSION_TYPE_FENCE = mavlink.MAV_MISSION_TYPE_FENCE
MISSION_TYPE_RALLY = mavlink.MAV_MISSION_TYPE_RALLY
MISSION_TYPE_ALL = mavlink.MAV_MISSION_TYPE_ALL
_FENCE_MAX_ITEMS = 64
_RALLY_MAX_ITEMS = 32
#: MISSION_CURRENT.total when there is no mission (PX4: UINT16_MAX).
NO_MISSION_TOTAL = 0xFFFF
#: PX4's mission manager answers messages addressed to the mission planner too.
_COMP_MISSIONPLANNER = mavlink.MAV_COMP_ID_MISSIONPLANNER

_IDLE, _RECEIVING, _SENDING = "idle", "receiving", "sending"


class MissionServer:
    """The vehicle side, as PX4's MavlinkMissionManager runs it: stores the mission, the
    geofence and the rally points (mission types 0, 1, 2), serves them back.

    One transfer at a time, with one partner (system, component), as on PX4:

    - an upload (MISSION_COUNT) or a download (MISSION_REQUEST_LIST) starts a transfer;
      anything else from anyone while it runs is refused with MAV_MISSION_ERROR (a
      second MISSION_COUNT from the partner once items came: "WPM: REJ. CMD: Busy"), or
      ignored with a STATUSTEXT (MISSION_CLEAR_ALL, another download);
    - items come in order; one out of sequence is ignored, the expected one asked
      again every ``item_s``; the partner's MISSION_ACK(OPERATION_CANCELLED) ends it;
    - a download needs MISSION_REQUEST_LIST first (a MISSION_REQUEST_INT outside one
      is ignored); items are asked in order (the next or the last one again), anything
      else ends it with MAV_MISSION_ERROR; the partner's MISSION_ACK ends it;
    - ``give_up_s`` without a message from the partner: "Operation timeout"
      (STATUSTEXT, no MISSION_ACK), the stored items unchanged;
    - a MISSION_ITEM repeated after the last one was acknowledged is acknowledged again
      (our ACK was lost), any other item outside a transfer is MAV_MISSION_ERROR;
    - the items served back carry ``current`` on the mission's current item only.

    Feed it every message with :meth:`handle` (receive thread) and call :meth:`poll`
    every few tens of milliseconds (any thread) so it can time out and re-request.
    ``on_change(items)`` runs after every accepted change of the mission (not of the
    fence or rally points). With ``request_int=False`` it asks for items with the
    deprecated MISSION_REQUEST until the ground station speaks MISSION_ITEM_INT (PX4
    switches the same way, both ways, on what it hears). ``statustext(severity, text)``
    says why a message was refused, as PX4 does.
    """

    def __init__(
        self,
        endpoint: MavlinkEndpoint,
        timeouts: MissionTimeouts | None = None,
        on_change: Callable[[list[MavMissionItem]], None] | None = None,
        max_items: int = 500,
        request_int: bool = True,
        statustext: Callable[[int, str], None] | None = None,
    ) -> None:
        self._ep = endpoint
        self.timeouts = timeouts or MissionTimeouts()
        self._on_change = on_change
        self._statustext = statustext
        self._max_items = {
            MISSION_TYPE_MISSION: max_items,
            MISSION_TYPE_FENCE: _FENCE_MAX_ITEMS,
            MISSION_TYPE_RALLY: _RALLY_MAX_ITEMS,
        }
        self._lock = threading.Lock()
        self._stored: dict[int, list[MavMissionItem]] = {t: [] for t in self._max_items}
        self._current = 0  # the mission's current item
        # The transfer: state, partner (kept after it ends, as PX4 keeps it), type,
        # count, the next item expected (upload) or asked for (download), items so far.
        self._state = _IDLE
        self._partner: tuple[int, int] | None = None
        self._type = MISSION_TYPE_MISSION
        self._count = 0
        self._seq = 0
        self._buffer: list[MavMissionItem] = []
        self._asked_at = 0.0
        self._heard_at = 0.0
        # PX4 asks with MISSION_REQUEST_INT; False behaves like older autopilots.
        self._ask_int = request_int
        # The last upload completed: its last item repeated means our ACK was lost.
        self._completed = False

    # -- what the simulator reads ---------------------------------------------------------

    @property
    def items(self) -> list[MavMissionItem]:
        """The stored mission."""
        return self.items_of(MISSION_TYPE_MISSION)

    def items_of(self, mission_type: int) -> list[MavMissionItem]:
        """The stored items of a mission type (mission, fence, rally points)."""
        with self._lock:
            return list(self._stored[mission_type])

    @property
    def current(self) -> int:
        """The mission's current item (0 without a mission)."""
        with self._lock:
            return self._current

    def set_items(
        self, items: Sequence[MavMissionItem], mission_type: int = MISSION_TYPE_MISSION
    ) -> None:
        """Store items directly (as if uploaded)."""
        with self._lock:
            changed = self._store(mission_type, list(items))
        if changed is not None and self._on_change:
            self._on_change(changed)

    def set_current(self, seq: int, *, from_message: bool = True) -> bool:
        """Make ``seq`` the mission's current item; False (with PX4's STATUSTEXT) when
        there is no such item, or, for MISSION_SET_CURRENT (``from_message``), while a
        transfer runs (PX4's mission manager ignores it then; DO_SET_MISSION_CURRENT
        goes to its navigator, which does not)."""
        with self._lock:
            if from_message and self._state != _IDLE:
                self._text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN WP CURR CMD: Busy")
                return False
            if not 0 <= seq < len(self._stored[MISSION_TYPE_MISSION]):
                if from_message:
                    self._text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")
                return False
            self._current = seq
            return True

    @property
    def receiving(self) -> bool:
        """An upload is in progress."""
        with self._lock:
            return self._state == _RECEIVING

    @property
    def busy(self) -> bool:
        """An upload or a download is in progress."""
        with self._lock:
            return self._state != _IDLE

    # -- receiving ------------------------------------------------------------------------

    def handle(self, msg: Message) -> None:
        """Process one received message (ignores everything that is not for us)."""
        kind = msg.get_type()
        if kind not in _SERVER_TYPES:
            return
        # PX4's CHECK_SYSID_COMPID_MISSION: this system exactly; this component, the
        # mission planner's or all.
        if int(getattr(msg, "target_system", -1)) != self._ep.system_id:
            return
        if int(getattr(msg, "target_component", 0)) not in (
            0,
            self._ep.component_id,
            _COMP_MISSIONPLANNER,
        ):
            return
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = _mission_type(msg)
        known = mission_type in self._max_items or (
            kind == "MISSION_CLEAR_ALL" and mission_type == MISSION_TYPE_ALL
        )
        if not known:
            self._ack(sender, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        changed: list[MavMissionItem] | None = None
        with self._lock:
            if kind == "MISSION_COUNT":
                changed = self._on_count(sender, int(msg.count), mission_type)
            elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                self._ask_int = kind == "MISSION_ITEM_INT"
                changed = self._on_item(sender, msg, mission_type)
            elif kind == "MISSION_REQUEST_LIST":
                self._on_request_list(sender, mission_type)
            elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                self._ask_int = kind == "MISSION_REQUEST_INT"
                self._on_request(sender, int(msg.seq), mission_type)
            elif kind == "MISSION_CLEAR_ALL":
                changed = self._on_clear(sender, mission_type)
            elif kind == "MISSION_ACK":
                self._on_ack(sender, int(msg.type), mission_type)
        if changed is not None and self._on_change:
            self._on_change(changed)

    def poll(self) -> None:
        """Re-request a missing item every ``item_s``; give a transfer up after
        ``give_up_s`` without a message from the partner (PX4's rules)."""
        with self._lock:
            if self._state == _IDLE:
                return
            now = time.monotonic()
            if self._state == _RECEIVING and now - self._asked_at >= self.timeouts.item_s:
                self._ask(self._seq)
            elif now - self._heard_at > self.timeouts.give_up_s:
                _log.info("mission %s timed out at item %d", self._state, self._seq)
                self._text(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")
                self._state = _IDLE

    # -- upload -------------------------------------------------------------------------

    def _on_count(
        self, sender: tuple[int, int], count: int, mission_type: int
    ) -> list[MavMissionItem] | None:
        if self._state == _SENDING:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN MISSION_COUNT: Busy")
            self._ack(sender, mavlink.MAV_MISSION_ERROR, self._type)
            return None
        if self._state == _RECEIVING:
            self._heard_at = time.monotonic()
            if sender != self._partner:
                # Another ground station while one uploads: refused, that one goes on.
                self._ack(sender, mavlink.MAV_MISSION_ERROR, self._type)
            elif self._seq == 0:
                self._ask(0)  # our first request crossed a repeated count: ask again
            else:
                self._text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
                self._ack(sender, mavlink.MAV_MISSION_ERROR, self._type)
            return None
        self._heard_at = time.monotonic()
        self._partner = sender
        self._type = mission_type
        self._completed = False
        if count > self._max_items[mission_type]:
            self._ack(sender, mavlink.MAV_MISSION_NO_SPACE, mission_type)
            return None
        if count == 0:
            changed = self._store(mission_type, [])
            self._ack(sender, ACCEPTED, mission_type)
            return changed
        self._state = _RECEIVING
        self._count = count
        self._seq = 0
        self._buffer = []
        self._ask(0)
        return None

    def _on_item(
        self, sender: tuple[int, int], msg: Message, mission_type: int
    ) -> list[MavMissionItem] | None:
        seq = int(msg.seq)
        if sender != self._partner:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "REJ. MIS ITEM: partner id mismatch")
            return None
        if mission_type != self._type:
            self._ack(sender, mavlink.MAV_MISSION_ERROR, self._type)
            return None
        if self._state == _IDLE:
            if self._completed and seq == self._seq - 1:
                self._ack(sender, ACCEPTED, self._type)  # it missed our ACK: resent the last
            else:
                self._text(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")
                self._ack(sender, mavlink.MAV_MISSION_ERROR, self._type)
            return None
        if self._state == _SENDING:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: Busy")
            self._ack(sender, mavlink.MAV_MISSION_ERROR, self._type)
            return None
        self._heard_at = time.monotonic()
        if seq != self._seq:
            return None  # a repeat or a gap: ignored; the expected one is asked again
        self._buffer.append(item_from_message(msg))
        self._seq = seq + 1
        if self._seq < self._count:
            self._ask(self._seq)
            return None
        self._state = _IDLE
        self._completed = True
        changed = self._store(self._type, self._buffer)
        self._buffer = []
        self._ack(sender, ACCEPTED, self._type)
        return changed

    def _store(self, mission_type: int, items: list[MavMissionItem]) -> list[MavMissionItem] | None:
        """Keep ``items`` of a type; the mission's items when the mission changed."""
        if mission_type == MISSION_TYPE_ALL:
            for kind in self._stored:
                self._store(kind, [])
            self._current = 0
            return []
        if mission_type != MISSION_TYPE_MISSION:
            self._stored[mission_type] = items
            return None
        if [repr(i) for i in items] == [repr(i) for i in self._stored[mission_type]] and items:
            return None  # the same mission again: PX4 keeps it, and its current item
        self._stored[mission_type] = items
        # The current item is the one the upload marks current (the last so marked).
        flagged = [i for i, item in enumerate(items) if item.current]
        self._current = flagged[-1] if flagged else 0
        return list(items)

    def _ask(self, seq: int) -> None:
        assert self._partner is not None
        self._asked_at = time.monotonic()
        sys_id, comp_id = self._partner
        mav = self._ep.mav
        if self._ask_int:
            msg = mav.mission_request_int_encode(sys_id, comp_id, seq, self._type)
        else:
            msg = mav.mission_request_encode(sys_id, comp_id, seq, self._type)
        self._ep.send(msg)

    # -- download -----------------------------------------------------------------------

    def _on_request_list(self, sender: tuple[int, int], mission_type: int) -> None:
        if self._state == _SENDING and self._seq >= self._count:
            self._state = _IDLE  # everything was sent, the closing ACK never came
        restart = self._state == _SENDING and sender == self._partner and mission_type == self._type
        if self._state != _IDLE and not restart:
            self._text(
                mavlink.MAV_SEVERITY_INFO, "Mission download request ignored, already active"
            )
            return
        self._state = _SENDING
        self._heard_at = time.monotonic()
        self._partner = sender
        self._type = mission_type
        self._count = len(self._stored[mission_type])
        self._seq = 0
        self._completed = False
        self._ep.send(
            self._ep.mav.mission_count_encode(sender[0], sender[1], self._count, mission_type)
        )

    def _on_request(self, sender: tuple[int, int], seq: int, mission_type: int) -> None:
        if sender != self._partner:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: partner id mismatch")
            return
        if self._state == _IDLE:
            return  # no download running: PX4 ignores it (some OSDs send these)
        if self._state == _RECEIVING:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
            return
        if mission_type != self._type:
            return
        self._heard_at = time.monotonic()
        if seq == self._seq and seq < self._count:
            self._seq += 1
        elif seq != self._seq - 1:  # neither the next item nor the last one again
            seq = -1
        if not 0 <= seq < len(self._stored[self._type]):
            self._state = _IDLE
            self._ack(sender, mavlink.MAV_MISSION_ERROR, self._type)
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")
            return
        item = self._stored[self._type][seq]
        current = int(seq == self._current)  # PX4 marks its current item, nothing else
        self._ep.send(_item_message(self._ep, item, sender, self._ask_int, self._type, current))

    def _on_ack(self, sender: tuple[int, int], result: int, mission_type: int) -> None:
        if sender != self._partner:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "REJ. WP CMD: partner id mismatch")
            return
        if self._state == _SENDING and mission_type == self._type:
            self._state = _IDLE  # the download's end (whatever the result)
        elif self._state == _RECEIVING:
            if result == mavlink.MAV_MISSION_UNSUPPORTED:
                self._ask_int = not self._ask_int  # it cannot read this request: the other
                self._ask(self._seq)
            elif result == mavlink.MAV_MISSION_OPERATION_CANCELLED:
                self._state = _IDLE  # the ground station gave the upload up
                _log.info("mission upload cancelled by the ground station")

    def _on_clear(self, sender: tuple[int, int], mission_type: int) -> list[MavMissionItem] | None:
        if self._state != _IDLE:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
            return None
        self._heard_at = time.monotonic()
        changed = self._store(mission_type, [])
        self._ack(sender, ACCEPTED, mission_type)
        return changed

    def _ack(self, partner: tuple[int, int], result: int, mission_type: int) -> None:
        self._ep.send(self._ep.mav.mission_ack_encode(partner[0], partner[1], result, mission_type))

    def _text(self, severity: int, text: str) -> None:
        _log.info("mission: %s", text)
        if self._statustext is not None:
            self._statustext(severity, text)


_SERVER_TYPES = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM_INT",
        "MISSION_ITEM",
        "MISSION_REQUEST_LIST",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST",
        "MISSION_CLEAR_ALL",
        "MISSION_ACK",
    }
)
