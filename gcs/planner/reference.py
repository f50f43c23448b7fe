"""The mission reference: loiters and legs on one time line (paper Sec. V, DESIGN 4).

:class:`MissionReference` schedules pieces back to back and answers the flat output
(position, velocity, acceleration, jerk) at any time, so the controller never sees a
junction. A looping mission repeats its cycle of pieces for ever; replanning splices a
new leg in at a switch time and shifts what follows. References are values: splicing
returns a new reference, so a control thread can keep reading the old one while a
planner thread builds the next.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, replace

import numpy as np

from gcs.core.reference import ReferenceSample

from .pieces import Piece, horizontal_curvature


@dataclass(frozen=True)
class PieceInfo:
    """What a scheduled piece is in mission terms.

    ``leg`` indexes the plan's legs (its report); ``items`` are the mission items the
    piece belongs to (a loiter's item, a leg's waypoints); ``lap`` counts loop laps.
    ``hold`` marks an unlimited loiter (the operator moves on, not the clock).
    """

    kind: str
    leg: int
    items: tuple[int, ...]
    lap: int = 0
    hold: bool = False


@dataclass(frozen=True)
class Scheduled:
    """A piece on the time line: flown from ``t0_s`` for ``duration_s`` (may be inf)."""

    t0_s: float
    duration_s: float
    piece: Piece
    info: PieceInfo

    @property
    def t1_s(self) -> float:
        return self.t0_s + self.duration_s


class MissionReference:
    """Pieces on a time line, with an optional cycle repeated after the last one."""

    def __init__(
        self,
        entries: tuple[Scheduled, ...],
        cycle: tuple[tuple[Piece, PieceInfo], ...],
        speed_m_s: float,
    ) -> None:
        if not entries:
            raise ValueError("a reference needs at least one piece")
        self.entries = tuple(entries)
        self.cycle = tuple(cycle)
        self._speed = float(speed_m_s)
        self._t0 = [e.t0_s for e in self.entries]
        self._cycle_durations = [p.duration_s for p, _ in self.cycle]
        self._cycle_s = float(sum(self._cycle_durations))
        self._last_sample: ReferenceSample | None = None
        self._cycle_starts = [0.0]
        for d in self._cycle_durations[:-1]:
            self._cycle_starts.append(self._cycle_starts[-1] + d)
        # The times [lo, hi) over which entry_at finds the concrete piece it found last,
        # (lo, hi, entry): 100 Hz lookups stay on one piece for seconds. One tuple,
        # assigned in one step: the control and planner threads share it.
        self._span: tuple[float, float, Scheduled] = (math.inf, -math.inf, self.entries[0])
        # The last cycle copy made up, (t, entry): the loop asks for one time twice.
        self._cycle_memo: tuple[float, Scheduled] | None = None

    def _with_entries(self, entries: tuple[Scheduled, ...], t0_s: list[float]) -> MissionReference:
        """A reference of other ``entries`` (starting at ``t0_s``) and this one's cycle.

        What ``__init__`` derives from the cycle is this reference's, shared: none of it
        is ever changed once made.
        """
        ref = MissionReference.__new__(MissionReference)
        ref.entries = entries
        ref.cycle = self.cycle
        ref._speed = self._speed
        ref._t0 = t0_s
        ref._cycle_durations = self._cycle_durations
        ref._cycle_s = self._cycle_s
        ref._last_sample = None
        ref._cycle_starts = self._cycle_starts
        # entry_at's memory of its last piece (see __init__), empty: the entries differ.
        ref._span = (math.inf, -math.inf, entries[0])
        ref._cycle_memo = None
        return ref

    @property
    def speed_m_s(self) -> float:
        return self._speed

    @property
    def concrete_end_s(self) -> float:
        return self.entries[-1].t1_s

    @property
    def cycle_s(self) -> float:
        return self._cycle_s

    # ------------------------------------------------------------------ lookup
    def entry_at(self, t_s: float) -> Scheduled:
        """The scheduled piece flown at ``t_s`` (cycle copies are made up on the fly)."""
        t = float(t_s)
        if t < 0.0:  # max(t, 0.0) without the call (NaN and -0.0 stay, as there)
            t = 0.0
        span = self._span
        if span[0] <= t < span[1]:
            return span[2]
        last = self.entries[-1]
        if t < last.t1_s or not self.cycle:
            r = bisect.bisect_right(self._t0, t)
            entry = self.entries[max(r - 1, 0)]
            self._remember_span(r, entry, last.t1_s if self.cycle else math.inf)
            return entry
        memo = self._cycle_memo
        if memo is not None and memo[0] == t:
            return memo[1]
        laps, k, t_start = self._cycle_position(t)
        piece, info = self.cycle[k]
        entry = Scheduled(t_start, piece.duration_s, piece, replace(info, lap=info.lap + laps))
        self._cycle_memo = (t, entry)
        return entry

    def _remember_span(self, r: int, entry: Scheduled, concrete_end_s: float) -> None:
        """Keep the times that bisect to ``r`` as ``entry``'s span, up to the end of the
        concrete pieces: between two start times, unless they are out of order.

        ``bisect_right`` of any list is non-decreasing in the value looked up (its tests
        are thresholds), so two ends that bisect to ``r`` hold every time between them;
        a span is kept only when its ends do (they do whenever the start times are in
        order, which is always but for rounding of a degenerate splice).
        """
        t0 = self._t0
        lo = t0[r - 1] if r > 0 else -math.inf
        hi = t0[r] if r < len(t0) else math.inf
        if not hi <= concrete_end_s:  # (a NaN end: the span holds nothing)
            hi = concrete_end_s
        if lo > -math.inf and bisect.bisect_right(t0, lo) != r:
            return
        if hi < math.inf and bisect.bisect_right(t0, math.nextafter(hi, -math.inf)) != r:
            return
        self._span = (lo, hi, entry)

    def _cycle_position(self, t: float) -> tuple[int, int, float]:
        end = self.concrete_end_s
        laps = int((t - end) // self._cycle_s)
        r = t - end - laps * self._cycle_s
        k = min(bisect.bisect_right(self._cycle_starts, r) - 1, len(self.cycle) - 1)
        return laps + 1, k, end + laps * self._cycle_s + self._cycle_starts[k]

    def sample(self, t_s: float | np.ndarray) -> ReferenceSample:
        """Flat output at ``t_s``: arrays (3,) for a scalar time, (N, 3) for N times."""
        if type(t_s) is float or isinstance(t_s, int) or np.ndim(t_s) == 0:
            t = float(t_s)
            cached = self._last_sample
            if cached is not None and cached.t_s == t:  # the controller and the log ask twice
                return cached
            e = self.entry_at(t)
            tau = max(t, 0.0) - e.t0_s
            one = getattr(e.piece, "evaluate_one", None)
            if one is not None:
                p, v, a, j = one(tau)
            else:
                p, v, a, j = (x[0] for x in e.piece.evaluate(np.array([tau])))
            sample = ReferenceSample(t, p, v, a, j)
            self._last_sample = sample
            return sample
        times = np.asarray(t_s, dtype=float)
        out = np.empty((4, times.size, 3))
        for entry, idx in self.entries_at(times):
            taus = np.maximum(times[idx], 0.0) - entry.t0_s
            p, v, a, j = entry.piece.evaluate(taus)
            out[0, idx], out[1, idx], out[2, idx], out[3, idx] = p, v, a, j
        return ReferenceSample(times, out[0], out[1], out[2], out[3])

    def position(self, t_s: float) -> np.ndarray:
        """The point at one time, (3,): :meth:`sample`'s ``p_enu_m`` without the
        derivatives (the timetable's point a path-form flight reports beside the one it
        flies)."""
        t = float(t_s)
        cached = self._last_sample
        if cached is not None and cached.t_s == t:
            return cached.p_enu_m
        e = self.entry_at(t)
        one = getattr(e.piece, "position_one", None)
        if one is None:
            return self.sample(t).p_enu_m
        result: np.ndarray = one(max(t, 0.0) - e.t0_s)
        return result

    def entries_at(self, t_s: np.ndarray) -> list[tuple[Scheduled, np.ndarray]]:
        """The scheduled pieces flown at many times, with the indices of their times.

        Vectorised: one search over the time line instead of one lookup per time, which
        matters for previews sampling thousands of points.
        """
        t = np.maximum(np.asarray(t_s, dtype=float), 0.0)
        n = len(self.entries)
        t0 = np.asarray(self._t0)
        concrete = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, n - 1)
        code = concrete.copy()
        lap = np.zeros(t.size, dtype=np.int64)
        end = self.concrete_end_s
        if self.cycle:
            beyond = t >= end
            if np.any(beyond):
                rel = t[beyond] - end
                laps = np.floor(rel / self._cycle_s).astype(np.int64)
                r = rel - laps * self._cycle_s
                k = np.clip(
                    np.searchsorted(self._cycle_starts, r, side="right") - 1, 0, len(self.cycle) - 1
                )
                code[beyond] = n + k
                lap[beyond] = laps + 1
        key = code * (1 << 20) + lap
        out = []
        for value in np.unique(key):
            idx = np.nonzero(key == value)[0]
            c, laps = int(value >> 20), int(value & ((1 << 20) - 1))
            if c < n:
                out.append((self.entries[c], idx))
            else:
                k = c - n
                piece, info = self.cycle[k]
                t_start = end + (laps - 1) * self._cycle_s + self._cycle_starts[k]
                lap_info = replace(info, lap=info.lap + laps)
                out.append((Scheduled(t_start, piece.duration_s, piece, lap_info), idx))
        return out

    def curvature(self, t_s: np.ndarray) -> np.ndarray:
        s = self.sample(np.asarray(t_s, dtype=float))
        return horizontal_curvature(s.v_enu_m_s, s.a_enu_m_s2)

    # ------------------------------------------------------------------ editing
    def extended(self, until_s: float) -> MissionReference:
        """The same reference with cycle copies made concrete up to ``until_s``."""
        if not self.cycle or self.concrete_end_s > until_s:
            return self
        entries = list(self.entries)
        lap = max(e.info.lap for e in entries)
        t = self.concrete_end_s
        while t <= until_s:
            lap += 1
            for piece, info in self.cycle:
                entries.append(
                    Scheduled(t, piece.duration_s, piece, replace(info, lap=info.lap + lap))
                )
                t += piece.duration_s
        return MissionReference(tuple(entries), self.cycle, self._speed)

    def spliced(self, t_switch_s: float, piece: Piece) -> MissionReference:
        """Fly ``piece`` from ``t_switch_s`` instead of the rest of the current piece.

        The new piece ends where the old one did (same end state), so only the timing
        of what follows changes: it shifts by the difference in duration.
        """
        ref = self.extended(t_switch_s + 1.0)
        i = max(bisect.bisect_right(ref._t0, t_switch_s) - 1, 0)
        old = ref.entries[i]
        head = Scheduled(old.t0_s, t_switch_s - old.t0_s, old.piece, old.info)
        new = Scheduled(t_switch_s, piece.duration_s, piece, old.info)
        shift = new.t1_s - old.t1_s
        tail = tuple(
            Scheduled(e.t0_s + shift, e.duration_s, e.piece, e.info) for e in ref.entries[i + 1 :]
        )
        # A replan splices at 10 Hz into a time line that keeps every piece flown (some
        # hundreds a lap): the start times before the switch are the old ones, not
        # gathered again from every entry.
        kept_t0 = ref._t0[:i]
        if head.duration_s > 1e-9:
            entries = (*ref.entries[:i], head, new, *tail)
            kept_t0.append(head.t0_s)
        else:
            entries = (*ref.entries[:i], new, *tail)
        kept_t0.append(new.t0_s)
        kept_t0.extend([e.t0_s for e in tail])
        return ref._with_entries(entries, kept_t0)

    def replaced_from(self, t_switch_s: float, piece: Piece, info: PieceInfo) -> MissionReference:
        """Drop everything from ``t_switch_s`` and fly ``piece`` instead (a safe loiter)."""
        ref = self.extended(t_switch_s + 1.0)
        i = max(bisect.bisect_right(ref._t0, t_switch_s) - 1, 0)
        old = ref.entries[i]
        head = Scheduled(old.t0_s, t_switch_s - old.t0_s, old.piece, old.info)
        new = Scheduled(t_switch_s, piece.duration_s, piece, info)
        entries = (
            (*ref.entries[:i], head, new) if head.duration_s > 1e-9 else (*ref.entries[:i], new)
        )
        return MissionReference(entries, (), self._speed)
