"""Planning a whole mission: loiters joined tangentially by Bernstein legs (paper Sec. V).

:func:`plan_mission` turns a validated :class:`~gcs.mission.Mission` into a
:class:`MissionPlan`: the loiter circles with their tangent entry and exit points, every
leg solved by the leg QP and refined (time allocation from arc length, curvature rows
re-linearised around the last solution) until it meets ``kappa_max`` and the climb and
descent limits, and the
:class:`~gcs.planner.reference.MissionReference` the aircraft flies.

Flight order: items in order, then, for a looping mission, back to ``loop_to``. The loop's
cycle starts at its first loiter; a mission that does not loop ends in a loiter that
never ends (a fixed-wing cannot stop): its last loiter, or a circle of radius
``1 / kappa_max`` entered at its last waypoint.
"""

from __future__ import annotations

import functools
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from gcs.core.geodesy import GeodeticOrigin, enu_from_geodetic, geodetic_from_enu
from gcs.core.reference import FlatState
from gcs.core.units import G_M_S2
from gcs.mission import Loiter, LoiterExit, Mission, MissionError, Problem, validate

from .legs import (
    CLIMB_TOLERANCE_DEG,
    LegDiagnostics,
    LegSolver,
    chord_durations,
    refined_durations,
)
from .pieces import (
    SEGMENT_SAMPLES,
    TWO_PI,
    Circle,
    LegPiece,
    LoiterPiece,
    Piece,
    loiter_at,
    sharpest_segment_turn,
)
from .reference import MissionReference, PieceInfo, Scheduled

#: How far past its bound (a fraction of kappa_max) a leg's |kappa| may go before the
#: leg is reported over it: the curvature rows hold at the QP's samples only and the
#: curve between them overshoots by about 2 % (gcs.planner.legs, ROW_MARGIN).
KAPPA_TOLERANCE = 0.05

#: Re-linearisation passes at a fixed start when a leg is first planned.
DEFAULT_REFINE_ITERATIONS = 10


class PlanningError(ValueError):
    """A mission that validates but whose legs the QP cannot solve."""


@dataclass(frozen=True)
class PlannedPiece:
    """A piece of the plan with what it is and, for legs, how its solves went."""

    piece: Piece
    info: PieceInfo
    history: tuple[LegDiagnostics, ...] = ()

    @property
    def diagnostics(self) -> LegDiagnostics | None:
        return self.history[-1] if self.history else None


@dataclass(frozen=True)
class MissionPlan:
    """A planned mission: ``prefix`` flown once, then ``cycle`` repeated (if it loops)."""

    mission: Mission
    prefix: tuple[PlannedPiece, ...]
    cycle: tuple[PlannedPiece, ...]
    items_enu_m: np.ndarray
    solver: LegSolver = field(repr=False, compare=False)

    @property
    def speed_m_s(self) -> float:
        return self.mission.settings.cruise_airspeed_m_s

    @property
    def kappa_max(self) -> float:
        return self.mission.settings.kappa_max

    def reference(self) -> MissionReference:
        """The time line the aircraft flies, starting at t = 0 on the first piece."""
        entries = []
        t = 0.0
        for pp in self.prefix:
            entries.append(Scheduled(t, pp.piece.duration_s, pp.piece, pp.info))
            t += pp.piece.duration_s
        cycle = tuple((pp.piece, pp.info) for pp in self.cycle)
        return MissionReference(tuple(entries), cycle, self.speed_m_s)

    def legs(self) -> tuple[PlannedPiece, ...]:
        """One lap in flight order, each item once: what the report lists.

        For a loop that is the pieces before the cycle's loiter, that loiter as flown on
        every lap (entered from the last leg), then the rest of the cycle.
        """
        if not self.cycle:
            return self.prefix
        return (*self.prefix[:-1], self.cycle[-1], *self.cycle[:-1])

    def lap_duration_s(self) -> float:
        return float(sum(_finite_duration(pp) for pp in self.legs()))


def _finite_duration(pp: PlannedPiece) -> float:
    d = pp.piece.duration_s
    if math.isfinite(d):
        return d
    piece = pp.piece
    assert isinstance(piece, LoiterPiece)
    return TWO_PI / piece.circle.rate_rad_s  # one turn stands for a loiter without end


# --------------------------------------------------------------------------- structure
@dataclass(frozen=True)
class _Visit:
    """One pass over a loiter item in flight order."""

    item: int
    circle: Circle
    loiter: Loiter


@dataclass
class _LegSpec:
    items: list[int]
    start_visit: _Visit | None = None
    end_visit: _Visit | None = None


def _circle(mission: Mission, enu: np.ndarray, i: int) -> Circle:
    item = mission.items[i]
    assert isinstance(item, Loiter)
    return Circle(
        centre_enu_m=enu[i].copy(),
        radius_m=float(item.radius_m),
        ccw=not item.clockwise,
        speed_m_s=mission.settings.cruise_airspeed_m_s,
    )


def flight_order(mission: Mission) -> tuple[list[int], int | None]:
    """Item indices in the order they are flown once, and where the cycle starts.

    A loop flies ``items[loop_to:]`` again and again; it is unrolled up to the first
    loiter of the cycle, so that every leg of the cycle appears once. The second value
    is the position (in the returned order) of the cycle's first loiter's first visit.
    """
    n = len(mission.items)
    order = list(range(n))
    loop_to = mission.settings.loop_to
    if loop_to is None or (loop_to >= n - 1 and isinstance(mission.items[-1], Loiter)):
        return order, None
    first_loiter = next(i for i in range(loop_to, n) if isinstance(mission.items[i], Loiter))
    order += list(range(loop_to, first_loiter + 1))
    return order, first_loiter


def mission_solver(mission: Mission) -> LegSolver:
    """The leg solver of a mission's settings: speed, curvature, degree, climb limits."""
    s = mission.settings
    return LegSolver(
        s.cruise_airspeed_m_s,
        s.kappa_max,
        s.degree,
        max_climb_deg=s.max_climb_deg,
        max_descent_deg=s.max_descent_deg,
    )


def plan_mission(
    mission: Mission,
    refine_iterations: int = DEFAULT_REFINE_ITERATIONS,
    solver: LegSolver | None = None,
    check_climb: bool = True,
    check_turns: bool = True,
) -> MissionPlan:
    """Validate and plan a mission (raises MissionError or PlanningError, never NaN).

    With ``check_climb`` a leg whose planned flight-path angle exceeds the mission's
    climb or descent limit is refused (MissionError naming the item at its steepest
    point): no reference the controller receives asks for more. With ``check_turns`` so
    is a leg that turns tighter than the bank limit can fly (:func:`turn_problem`).
    Previews pass False to show the leg, flagged, in the plan report instead.
    """
    mission = validate(mission)
    s = mission.settings
    V = s.cruise_airspeed_m_s
    solver = solver or mission_solver(mission)
    enu = mission.enu_positions()
    order, cycle_item = flight_order(mission)
    loops = cycle_item is not None

    # Split the flight order at loiter visits: legs between them.
    visits: list[_Visit] = []
    legs: list[_LegSpec] = []
    current = _LegSpec(items=[])
    sequence: list[tuple[str, int]] = []  # ("visit", k) | ("leg", k) in flight order
    for i in order:
        item = mission.items[i]
        if isinstance(item, Loiter):
            visit = _Visit(i, _circle(mission, enu, i), item)
            if current.items:
                current.end_visit = visit
                legs.append(current)
                sequence.append(("leg", len(legs) - 1))
            visits.append(visit)
            sequence.append(("visit", len(visits) - 1))
            current = _LegSpec(items=[], start_visit=visit)
        else:
            current.items.append(i)
    if current.items:  # trailing waypoints: the mission ends in a circle at the last one
        legs.append(current)
        sequence.append(("leg", len(legs) - 1))

    if len(legs) == 1 and not visits and len(legs[0].items) == 1:
        # A lone waypoint: circle it, as an autopilot does at a mission's last waypoint.
        circle = Circle(enu[0].copy(), 1.0 / s.kappa_max, ccw=False, speed_m_s=V)
        only = PlannedPiece(
            LoiterPiece(circle, math.pi / 2, math.inf), PieceInfo("loiter", 0, (0,))
        )
        return MissionPlan(mission, (only,), (), enu, solver)

    planned_legs = [_plan_leg(mission, enu, spec, solver, refine_iterations) for spec in legs]
    checks = [
        check
        for check, wanted in (
            (functools.partial(climb_problem, solver=solver), check_climb),
            (turn_problem, check_turns),
        )
        if wanted
    ]
    problems = [
        problem
        for spec, (piece, _) in zip(legs, planned_legs, strict=True)
        for check in checks
        if (problem := check(mission, spec, piece)) is not None
    ]
    if problems:
        raise MissionError(problems)

    # Loiter visits: entry from the leg before, exit towards the leg after.
    pieces: list[PlannedPiece] = []
    for pos, (kind, k) in enumerate(sequence):
        if kind == "leg":
            piece, history = planned_legs[k]
            items = tuple(legs[k].items)
            pieces.append(PlannedPiece(piece, PieceInfo("bernstein", pos, items), history))
            if legs[k].end_visit is None:
                pieces.append(_terminal_loiter(piece, pos + 1, s.kappa_max, V))
        else:
            before = sequence[pos - 1] if pos > 0 else None
            after = sequence[pos + 1] if pos + 1 < len(sequence) else None
            if after is None and loops:  # the loop closes here: leave as on the first lap
                first = next(
                    q
                    for q, (kd, kk) in enumerate(sequence)
                    if kd == "visit" and visits[kk].item == visits[k].item
                )
                after = sequence[first + 1]
            visit = visits[k]
            theta_in = theta_out = None
            if before is not None:
                theta_in = _angle_of(visit.circle, planned_legs[before[1]][0].end.p_enu_m)
            if after is not None:
                theta_out = _angle_of(visit.circle, planned_legs[after[1]][0].start.p_enu_m)
            final = after is None and not loops
            pieces.append(_loiter_piece(visit, theta_in, theta_out, pos, final))

    if loops:
        # The cycle's first loiter appears twice in the unrolled order: its first visit
        # ends the prefix, its visit from the last leg ends the cycle.
        first_visit = next(
            p
            for p, (kind, k) in enumerate(sequence)
            if kind == "visit" and visits[k].item == cycle_item
        )
        prefix = tuple(pieces[: first_visit + 1])
        cycle = list(pieces[first_visit + 1 :])
        # The report numbers legs per lap: the closing visit takes the first visit's number.
        last = cycle[-1]
        cycle[-1] = PlannedPiece(
            last.piece, _with_leg(last.info, prefix[-1].info.leg), last.history
        )
        plan_prefix, plan_cycle = prefix, tuple(cycle)
    else:
        plan_prefix, plan_cycle = tuple(pieces), ()
    return MissionPlan(mission, plan_prefix, plan_cycle, enu, solver)


def _with_leg(info: PieceInfo, leg: int) -> PieceInfo:
    return PieceInfo(info.kind, leg, info.items, info.lap, info.hold)


def _angle_of(circle: Circle, point_enu_m: np.ndarray) -> float:
    d = np.asarray(point_enu_m, dtype=float).reshape(3)[:2] - circle.centre_enu_m[:2]
    return float(math.atan2(d[1], d[0]))


def _loiter_piece(
    visit: _Visit, theta_in: float | None, theta_out: float | None, leg: int, final: bool
) -> PlannedPiece:
    """A loiter visit: from the entry tangent, its turns, then on to the exit tangent."""
    circle, item = visit.circle, visit.loiter
    omega = circle.rate_rad_s
    if theta_in is None:  # the mission starts here: start on the exit tangent point
        theta_in = theta_out if theta_out is not None else 0.0
    info = PieceInfo("loiter", leg, (visit.item,), hold=item.exit is LoiterExit.UNLIMITED)
    if final or theta_out is None:
        return PlannedPiece(LoiterPiece(circle, theta_in, math.inf), info)
    arc = circle.arc_to(theta_in, theta_out)
    if item.exit is LoiterExit.TURNS:
        angle = arc + TWO_PI * float(item.turns)
    elif item.exit is LoiterExit.TIME:
        extra = max(0.0, float(item.time_s) * omega - arc)
        angle = arc + TWO_PI * math.ceil(extra / TWO_PI - 1e-9)
    elif item.exit is LoiterExit.UNLIMITED:
        angle = arc + TWO_PI  # timed as one turn; the flight holds until told to go on
    else:  # ALTITUDE: the circle is flown level at its altitude, so leave at the tangent
        angle = arc
    return PlannedPiece(LoiterPiece(circle, theta_in, angle / omega), info)


def _terminal_loiter(leg: LegPiece, number: int, kappa_max: float, V: float) -> PlannedPiece:
    """The circle a mission without a final loiter ends in, entered at its last point."""
    end = leg.end
    piece = loiter_at(end.p_enu_m, end.v_enu_m_s, end.a_enu_m_s2, 1.0 / kappa_max, V)
    return PlannedPiece(piece, PieceInfo("loiter", number, ()))


def terminal_state(
    point_enu_m: np.ndarray, direction: np.ndarray, kappa_max: float, V: float
) -> FlatState:
    """Flat state entering a clockwise circle of radius 1/kappa_max at ``point``."""
    d = np.asarray(direction[:2], dtype=float)
    d = d / max(float(np.hypot(d[0], d[1])), 1e-9)
    radius = 1.0 / kappa_max
    right = np.array([d[1], -d[0], 0.0])  # clockwise: the centre is on the right
    tangent = np.array([d[0], d[1], 0.0])
    return FlatState(
        p_enu_m=np.asarray(point_enu_m, dtype=float).reshape(3),
        v_enu_m_s=V * tangent,
        a_enu_m_s2=(V * V / radius) * right,
        j_enu_m_s3=-(V**3 / radius**2) * tangent,
    )


def _plan_leg(
    mission: Mission, enu: np.ndarray, spec: _LegSpec, solver: LegSolver, refine_iterations: int
) -> tuple[LegPiece, tuple[LegDiagnostics, ...]]:
    s = mission.settings
    V = s.cruise_airspeed_m_s
    wps = enu[spec.items]
    if spec.start_visit is not None:
        c = spec.start_visit.circle
        theta = c.exit_angle_towards(wps[0])
        start = _first(c.state(theta))
        first_points = [start.p_enu_m]
    else:
        first_points = []
    if spec.end_visit is not None:
        c = spec.end_visit.circle
        theta = c.entry_angle_from(wps[-1])
        end = _first(c.state(theta))
        last_points = [end.p_enu_m]
    else:
        last_points = []
    points = np.vstack([*first_points, wps, *last_points])
    if spec.start_visit is None:  # the mission starts on this leg, level, at cruise
        d = points[1] - points[0]
        start = FlatState(points[0], V * d / np.linalg.norm(d), np.zeros(3), np.zeros(3))
    if spec.end_visit is None:
        end = terminal_state(points[-1], points[-1] - points[-2], s.kappa_max, V)
    return refine_leg(
        solver, points, start, end, refine_iterations, label=_label(spec), earth=mission.home
    )


def climb_problem(
    mission: Mission, spec: _LegSpec, piece: LegPiece, solver: LegSolver
) -> Problem | None:
    """The problem of a leg planned steeper than the mission's limits, naming an item.

    The item is the one at the end of the segment where the angle is steepest (the next
    loiter when that segment ends at its tangent point). A mission's legs start and end
    level (loiters, a level start, the final turn), so the limits apply all along.
    """
    s = mission.settings
    slopes, taus = solver.dense_slopes(piece, piece.poly.durations_s)
    gamma = np.degrees(np.arctan(slopes))
    excess = np.maximum(gamma - s.max_climb_deg, -s.max_descent_deg - gamma)
    k = int(np.argmax(excess))
    if excess[k] <= CLIMB_TOLERANCE_DEG:
        return None
    climbing = gamma[k] > 0.0
    # The leg's point that ends that segment, and the item it is (or the next one).
    T = piece.poly.durations_s
    seg = min(int(np.searchsorted(np.cumsum(T), taus[k], side="left")), len(T) - 1)
    ahead = [i for i in spec.items if _along(piece, mission.enu_positions()[i]) >= seg + 1]
    if ahead:
        item = ahead[0]
    elif spec.end_visit is not None:
        item = spec.end_visit.item
    else:
        item = spec.items[-1]
    verb, name, limit = (
        ("climbs", "max_climb_deg", s.max_climb_deg)
        if climbing
        else ("descends", "max_descent_deg", s.max_descent_deg)
    )
    return Problem(
        item,
        "altitude_m",
        f"the leg to it {verb} at up to {abs(gamma[k]):.1f} deg as planned, steeper than "
        f"{name} {limit:g} deg; move it farther or change its altitude",
        mission.items[item].kind,
    )


def turn_problem(mission: Mission, spec: _LegSpec, piece: LegPiece) -> Problem | None:
    """The problem of a leg planned to turn tighter than the bank limit allows at the
    turn speed (``kappa_bank``, paper Sec. IV-B), naming the item nearest its sharpest
    point; None if it does not.

    The QP bounds the curvature at its samples only, linearised: waypoints too close
    for the turn between them (10 m apart at right angles, a hairpin) come back as a leg
    with a cusp, |kappa| of 1 to 3000 1/m. The replans cannot mend it (the leg must
    pass the same points), and flown, the aircraft banks to its cap and is carried off
    the path while the flight reports it completed. Sampled evenly in each segment's
    own parameter, which crowds where a hairpin is (:func:`segment_turns`); a leg's
    eased ends (the loiters it joins, within the bank limit by validation) are inside
    the bound. ``KAPPA_TOLERANCE`` of kappa_max is the overshoot between the QP's rows.
    """
    s = mission.settings
    bound = max(s.kappa_bank, s.kappa_max) + KAPPA_TOLERANCE * s.kappa_max
    if piece.horizontal_curvature_bound() <= bound:
        return None  # bounded over the whole curve: no sample can be above it
    kappa, k = sharpest_segment_turn(piece)
    if kappa <= bound:
        return None
    per_segment = SEGMENT_SAMPLES
    seg, u = np.array([k // per_segment]), np.array([(k % per_segment) / (per_segment - 1)])
    at = piece.poly.derivatives(seg, u, orders=(0,))[0][0]
    enu = mission.enu_positions()
    candidates = list(spec.items) + [
        visit.item for visit in (spec.start_visit, spec.end_visit) if visit is not None
    ]
    item = min(candidates, key=lambda i: float(np.linalg.norm(enu[i][:2] - at[:2])))
    radius_m = 1.0 / kappa
    # Near a cusp the figure depends on where the samples fall: it is no design value.
    radius = "under 1 m" if radius_m < 1.0 else f"of {radius_m:.0f} m"
    return Problem(
        item,
        "latitude_deg",
        f"the leg turns here at a radius {radius} as planned, tighter than the "
        f"{s.min_loiter_radius_m:.0f} m the {s.bank_limit_deg:g} deg bank limit allows at "
        f"{s.turn_speed_m_s:g} m/s: its waypoints are too close together for the turn "
        "between them; space them farther apart or make the turn gentler",
        mission.items[item].kind,
    )


def _along(piece: LegPiece, point_enu_m: np.ndarray) -> int:
    """Index of the leg's point nearest to ``point_enu_m`` (its order along the leg)."""
    return int(np.argmin(np.linalg.norm(piece.points_enu_m - point_enu_m, axis=1)))


def _label(spec: _LegSpec) -> str:
    return f"leg through items {spec.items[0]}..{spec.items[-1]}"


def _first(state: FlatState) -> FlatState:
    return FlatState(state.p_enu_m[0], state.v_enu_m_s[0], state.a_enu_m_s2[0], state.j_enu_m_s3[0])


#: Longest segment between a leg's points at the Bixler's 14 m/s. A polynomial segment of
#: many seconds cannot unwind a loiter's turn quickly: left alone it carries the turn on
#: and swings wide (a 450 m segment leaving a 45 m loiter strayed 60-230 m off its chord).
MAX_SEGMENT_M = 200.0
#: The airspeed MAX_SEGMENT_M is for: a faster aircraft's segments are as many seconds
#: long (:func:`max_segment_m`).
MAX_SEGMENT_AIRSPEED_M_S = 14.0


def max_segment_m(speed_m_s: float) -> float:
    """Longest segment for an aircraft flying ``speed_m_s``: 200 m up to 14 m/s, then the
    same 14.3 s of flight. Split into 200 m, the legs of a mission scaled for a faster
    aircraft (:func:`gcs.planner.airframe.scaled_for`) were cut into ever shorter
    segments, about 3 s each at 60 m/s; from about 30 of them OSQP's solution came out
    "solved inaccurate" and then as a curve with kinks of radius under 1 m (the paper's
    mission scaled to 57-60 m/s, a Cessna's speed, was refused as "too sharp"). Its turns
    grow as the square of the speed, so the segments stay short beside them.
    """
    return MAX_SEGMENT_M * max(1.0, speed_m_s / MAX_SEGMENT_AIRSPEED_M_S)


#: Sag (m) of a straight chord under the Earth's curve below which its extra points
#: stay on the chord: a chord of 700 m sags 1 cm (L^2 / 8 R), so every leg of an
#: ordinary mission is planned as it always was.
MAX_CHORD_SAG_M = 0.01
#: The Earth's mean radius (m), to tell a chord's sag: only whether it matters.
_EARTH_RADIUS_M = 6_371_000.0


def split_long_segments(
    points_enu_m: np.ndarray,
    max_m: float = MAX_SEGMENT_M,
    earth: GeodeticOrigin | None = None,
) -> np.ndarray:
    """The same points with extra ones on the chord of every segment longer than ``max_m``.

    The extra points split a segment evenly, so each piece is between ``max_m / 2`` and
    ``max_m`` long; the leg passes through them like through waypoints.

    With ``earth`` (the origin of the ENU frame, the mission's home) the extra points of
    a long segment are lifted onto the Earth's curve: ENU is a plane, and the straight
    chord between two points at one altitude sags under it by ``L^2 / 8 R``, 49 m in the
    middle of a 50 km leg (a leg at 50 m above home flew at 1 m there). Each extra point
    gets the height above the ellipsoid interpolated between the segment's ends, as the
    climb check reads a leg (rise over run).
    """
    out = [points_enu_m[0]]
    for a, b in itertools.pairwise(points_enu_m):
        length_m = float(np.linalg.norm(b - a))
        pieces = int(np.ceil(length_m / max_m))
        extra = np.array([a + (b - a) * (k / pieces) for k in range(1, pieces)])
        sag_m = length_m**2 / (8.0 * _EARTH_RADIUS_M)
        if earth is not None and extra.size and sag_m > MAX_CHORD_SAG_M:
            extra = _on_the_curve(earth, a, b, extra)
        out.extend(extra)
        out.append(b)
    return np.array(out)


def _on_the_curve(
    earth: GeodeticOrigin, a: np.ndarray, b: np.ndarray, extra: np.ndarray
) -> np.ndarray:
    """``extra`` (points on the chord from ``a`` to ``b``) moved along their vertical to
    the height above the ellipsoid interpolated between ``a``'s and ``b``'s."""
    ends = np.vstack([a, b])
    _, _, h_ends = geodetic_from_enu(earth, ends[:, 0], ends[:, 1], ends[:, 2])
    lat, lon, _ = geodetic_from_enu(earth, extra[:, 0], extra[:, 1], extra[:, 2])
    d = b[:2] - a[:2]
    f = ((extra[:, :2] - a[:2]) @ d) / max(float(d @ d), 1e-12)
    h_ends = np.asarray(h_ends, dtype=float)
    e, n, u = enu_from_geodetic(earth, lat, lon, h_ends[0] + f * (h_ends[1] - h_ends[0]))
    return np.column_stack([e, n, u])


def refine_leg(
    solver: LegSolver,
    points: np.ndarray,
    start: FlatState,
    end: FlatState,
    iterations: int,
    label: str = "leg",
    deadline: float | None = None,
    earth: GeodeticOrigin | None = None,
) -> tuple[LegPiece, tuple[LegDiagnostics, ...]]:
    """Plan a leg from scratch, then re-linearise and re-time it at a fixed start.

    Iteration 0 is the minimum-jerk leg without curvature rows and chord-length times;
    each next one times segments by the last solution's arc lengths over cruise speed
    and linearises the curvature and climb rows around it, until the bounds hold and the
    timing settles, or ``iterations`` passes are done, or ``time.thread_time()`` (this
    thread's CPU time: the work done, whatever the machine's load) passes ``deadline``
    (the best pass so far is kept; the first is always made). ``earth``, the origin of
    the ENU frame, keeps long segments on the Earth's curve (:func:`split_long_segments`).
    """
    points = split_long_segments(points, max_segment_m(solver.speed_m_s), earth=earth)
    T = chord_durations(points, solver.speed_m_s)
    result = solver.solve(points, start, end, T, None)
    if not result.ok:
        raise PlanningError(f"{label}: the QP could not be solved ({result.diagnostics.status})")
    history = [result.diagnostics]
    best = result
    for _ in range(max(iterations, 0)):
        if deadline is not None and time.thread_time() > deadline:
            break
        prev = best.piece
        T_new = refined_durations(points, prev.segment_lengths_m, solver.speed_m_s)
        result = solver.solve(points, start, end, T_new, prev.poly.ctrl)
        history.append(result.diagnostics)
        if not result.ok:
            break
        settled = np.max(np.abs(T_new - prev.poly.durations_s) / T_new) < 0.01
        best = result
        d = result.diagnostics
        within = d.worst_violation <= 0.01 * solver.kappa_max
        if within and d.climb_excess_deg <= CLIMB_TOLERANCE_DEG and settled:
            break
    return best.piece, tuple(history)


def bank_angle_deg(kappa: np.ndarray, speed_m_s: float) -> np.ndarray:
    """Bank of a coordinated level turn at this curvature: atan(V^2 kappa / g)."""
    return np.degrees(np.arctan(speed_m_s**2 * np.abs(kappa) / G_M_S2))
