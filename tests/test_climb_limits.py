"""Climb and descent limits: validation, the QP's climb rows, replans, joins (issue 11).

A fixed-wing climbs and descends at cruise within a few degrees (the defaults' reasons
are in gcs.mission.model). A mission that asks for more is refused with the item named;
within the straight line's slope, the planner's climb rows shape every leg (and every
replan) inside the limits, where minimum jerk alone would overshoot them.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from gcs.mission import MissionError, load_mission, validate
from gcs.planner.join import JoinRefusedError, join_refusal, joined
from gcs.planner.legs import CLIMB_TOLERANCE_DEG, LegSolver
from gcs.planner.pieces import LegPiece
from gcs.planner.plan import plan_mission
from gcs.planner.reference import MissionReference
from gcs.planner.replanner import Replanner
from gcs.planner.report import plan_report
from gcs.vehicle.pointmass import PointMassVehicle
from gcs.vehicle.sitl import MavlinkSitl
from tests.support.missions import enu_mission

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_mission.plan"
LIMIT_DEG = 8.0
RUN_M = 355.0  # from the first loiter's tangent point to the waypoint (r 60 m, 360 m away)


def climbing_mission(climb_deg: float):
    """Loiter at 50 m, a waypoint ``climb_deg`` up the straight line, a loiter there, back."""
    alt = 50.0 + RUN_M * math.tan(math.radians(climb_deg))
    return enu_mission(
        [
            ("loiter", 0, 0, 50, 60, True, 1),
            ("wp", 360, 0, alt),
            ("loiter", 720, 0, alt, 60, True, 1),
            ("wp", 360, -150, 50),
        ],
        loop_to=0,
        max_climb_deg=LIMIT_DEG,
        max_descent_deg=LIMIT_DEG,
    )


def flight_path_deg(reference: MissionReference, t0_s: float, t1_s: float) -> np.ndarray:
    t = np.arange(t0_s, t1_s, 0.05)
    v = reference.sample(t).v_enu_m_s
    return np.degrees(np.arctan2(v[:, 2], np.hypot(v[:, 0], v[:, 1])))


def test_a_15_deg_climb_against_an_8_deg_limit_is_refused_naming_the_item() -> None:
    mission = climbing_mission(15.0)
    with pytest.raises(MissionError) as err:
        validate(mission)
    # The waypoint climbing to it; the way back down to the first loiter is as steep.
    problem = err.value.problems[0]
    assert [p.item for p in err.value.problems] == [1, 3]
    assert (problem.item, problem.field, problem.kind) == (1, "altitude_m", "waypoint")
    assert "climbs 95.1 m over 355.0 m from item 0: 15.0 deg" in problem.reason
    assert "max_climb_deg 8 deg" in problem.reason and "needs 677 m" in problem.reason
    # The planner and a flight refuse it the same way: nothing is planned.
    with pytest.raises(MissionError):
        plan_mission(mission)


def test_descents_and_the_loops_leg_back_are_checked_too() -> None:
    mission = enu_mission(
        [("loiter", 0, 0, 120, 60, True, 1), ("wp", 360, 0, 120), ("wp", 200, 100, 70)],
        loop_to=0,
        max_descent_deg=6.0,
        max_climb_deg=6.0,
    )
    with pytest.raises(MissionError) as err:
        validate(mission)
    found = {(p.item, p.reason.split(":")[0]) for p in err.value.problems}
    assert (2, "descends 50.0 m over 188.7 m from item 1") in found
    # From item 2 (70 m) back to the loiter at 120 m: the last item is named.
    assert any(item == 2 and "the loop's leg back to item 0 climbs" in r for item, r in found)


def test_a_climb_within_the_straight_line_is_planned_within_the_limit() -> None:
    mission = climbing_mission(6.5)
    # Minimum jerk alone, from the level loiter to the level loiter, would ask for more.
    free = LegSolver(14.0, 0.02, 9, max_climb_deg=89.0, max_descent_deg=89.0)
    unlimited = plan_report(plan_mission(mission, solver=free, check_climb=False))
    assert unlimited["max_climb_deg"] > LIMIT_DEG + 1.0
    plan = plan_mission(mission)
    report = plan_report(plan)
    assert report["climb_limit_deg"] == LIMIT_DEG
    assert report["max_climb_deg"] <= LIMIT_DEG + CLIMB_TOLERANCE_DEG
    assert report["max_climb_deg"] > LIMIT_DEG - 1.0  # the rows do the shaping
    assert report["max_descent_deg"] <= LIMIT_DEG + CLIMB_TOLERANCE_DEG
    assert not report["violations"]
    # Densely along what the controller is given, not only at the rows' samples.
    ref = plan.reference()
    gamma = flight_path_deg(ref, 0.0, ref.concrete_end_s)
    assert np.max(np.abs(gamma)) <= LIMIT_DEG + CLIMB_TOLERANCE_DEG
    # And the waypoint and loiters are still where the mission put them.
    climb_leg = next(pp.piece for pp in plan.legs() if isinstance(pp.piece, LegPiece))
    assert isinstance(climb_leg, LegPiece)
    gaps = np.linalg.norm(climb_leg.points_enu_m - mission.enu_positions()[1], axis=1)
    assert gaps.min() < 1e-6


def test_replans_never_ask_for_more_than_the_limit() -> None:
    mission = climbing_mission(7.0)
    plan = plan_mission(mission)
    ref = plan.reference().extended(600.0)
    replanner = Replanner(plan.solver, t_opt_s=0.0)
    legs = [e for e in ref.entries if e.info.kind == "bernstein"][:2]
    replanned = 0
    for entry in legs:
        t = entry.t0_s
        while t < entry.t1_s - 1.0:
            t += 0.1
            result = replanner.replan(ref, t)
            assert result.diagnostics.action in ("replanned", "skipped", "kept")
            replanned += result.diagnostics.action == "replanned"
            ref = result.reference
    assert replanned > 100
    gamma = flight_path_deg(ref, 0.0, legs[-1].t1_s + 5.0)
    assert np.max(np.abs(gamma)) <= LIMIT_DEG + CLIMB_TOLERANCE_DEG


def test_a_leg_the_planner_cannot_hold_is_refused_naming_the_item() -> None:
    # A solver whose own limits are far looser plans the leg as minimum jerk alone; the
    # mission's limits still refuse it, naming the waypoint the leg climbs to. The
    # preview (check_climb=False) shows it flagged instead.
    mission = climbing_mission(6.5)
    free = LegSolver(14.0, 0.02, 9, max_climb_deg=89.0, max_descent_deg=89.0)
    with pytest.raises(MissionError) as err:
        plan_mission(mission, solver=free)
    assert (err.value.problems[0].item, err.value.problems[0].field) == (1, "altitude_m")
    assert "climbs at up to" in err.value.problems[0].reason
    report = plan_report(plan_mission(mission, solver=free, check_climb=False))
    assert {"leg": 1, "kind": "climb"} in report["violations"]
    flagged = next(leg for leg in report["legs"] if leg["index"] == 1)
    assert flagged["exceeds_climb_limit"] and flagged["items"] == [1]


# --- joining from where the aircraft is ------------------------------------------------------


def test_a_vehicle_far_from_the_mission_is_refused_with_the_distance() -> None:
    mission = load_mission(PAPER)
    plan = plan_mission(mission)
    ref = plan.reference()
    far = ref.sample(0.0).p_enu_m + np.array([30_000.0, 0.0, 0.0])
    reason = join_refusal(mission, ref, far)
    assert reason is not None and "30.0 km from the start of the mission" in reason
    assert "max_join_distance_m 20.0 km" in reason
    with pytest.raises(JoinRefusedError, match=r"30\.0 km"):
        joined(ref, plan.solver, far, np.array([14.0, 0.0, 0.0]), mission=mission)
    # A setting: with 50 km allowed the same vehicle may join.
    assert join_refusal(mission.with_settings(max_join_distance_m=50_000.0), ref, far) is None


@pytest.mark.parametrize(
    "offset_m, v_enu_m_s",
    [
        # PX4's Hold circle 100 m above home, heading north: the paper mission starts at
        # 50 m, 190 m away, 15 deg down the straight line.
        (None, (0.0, 14.0, 0.0)),
        ((-300.0, 0.0, -100.0), (14.0, 0.0, 0.0)),  # 100 m below, 300 m off: 18 deg up
        ((-300.0, 0.0, 100.0), (0.0, -14.0, 0.0)),  # and above
    ],
)
def test_a_join_steeper_than_the_straight_line_goes_by_a_detour(
    offset_m: tuple[float, float, float] | None, v_enu_m_s: tuple[float, float, float]
) -> None:
    mission = load_mission(PAPER)
    plan = plan_mission(mission)
    ref = plan.reference()
    start = ref.sample(0.0).p_enu_m
    p = np.array([0.0, 0.0, 100.0]) if offset_m is None else start + np.array(offset_m)
    assert join_refusal(mission, ref, p) is None
    joined_ref = joined(ref, plan.solver, p, np.array(v_enu_m_s), mission=mission)
    first = joined_ref.entries[0]
    assert isinstance(first.piece, LegPiece) and len(first.piece.points_enu_m) > 2
    gamma = flight_path_deg(joined_ref, 0.0, first.t1_s)
    assert np.max(gamma) <= mission.settings.max_climb_deg + CLIMB_TOLERANCE_DEG
    assert np.min(gamma) >= -mission.settings.max_descent_deg - CLIMB_TOLERANCE_DEG
    assert np.allclose(joined_ref.sample(first.t1_s).p_enu_m, start, atol=1e-3)


def test_a_join_planned_on_a_starved_thread_goes_by_the_same_detour() -> None:
    # A loaded machine: pure-Python threads hold the GIL, so the planning thread gets a
    # fraction of it and its planning takes many times its work by the clock. The deadline
    # is on planning work, so the join is the idle machine's (a deadline on the clock
    # stopped before the detours and refused this join).
    mission = load_mission(PAPER)
    plan = plan_mission(mission)
    ref = plan.reference()
    p = ref.sample(0.0).p_enu_m + np.array([-300.0, 0.0, -100.0])
    v = np.array([14.0, 0.0, 0.0])
    cpu0_s = time.thread_time()
    idle = joined(ref, plan.solver, p, v, mission=mission)
    # A deadline of four times the idle join's planning work: never reached by the work
    # itself, and far behind the clock of a thread sharing the GIL with 16 others (some
    # 17 times the work), however fast the machine is.
    deadline_s = 4.0 * (time.thread_time() - cpu0_s)
    stop = threading.Event()

    def hog() -> None:
        while not stop.is_set():
            pass

    hogs = [threading.Thread(target=hog, daemon=True) for _ in range(16)]
    # CPython's default switch interval: the server sets a shorter one process-wide (an
    # earlier test in this process may have made one), which starves the planner less.
    interval_s = sys.getswitchinterval()
    sys.setswitchinterval(0.005)
    for t in hogs:
        t.start()
    try:
        t0_s = time.perf_counter()
        loaded = joined(ref, plan.solver, p, v, mission=mission, deadline_s=deadline_s)
        wall_s = time.perf_counter() - t0_s
    finally:
        stop.set()
        for t in hogs:
            t.join()
        sys.setswitchinterval(interval_s)
    first, again = idle.entries[0].piece, loaded.entries[0].piece
    assert isinstance(first, LegPiece) and isinstance(again, LegPiece)
    assert np.array_equal(first.points_enu_m, again.points_enu_m), "another way was flown"
    assert first.duration_s == pytest.approx(again.duration_s, rel=1e-6)
    # (The test shows something only if the clock ran past the deadline.)
    assert wall_s > deadline_s, (
        f"the planning thread was not starved ({wall_s:.3f} s by the clock, "
        f"deadline {deadline_s:.3f} s of work)"
    )


def test_a_join_from_2_km_climbs_within_the_limits() -> None:
    mission = load_mission(PAPER)
    plan = plan_mission(mission)
    ref = plan.reference()
    start = ref.sample(0.0).p_enu_m
    p = start + np.array([-1500.0, -1300.0, -80.0])
    # The aircraft climbs hard when the ground station takes over: the leg starts
    # within the limits all the same.
    v = np.array([10.0, 8.0, 4.0])
    assert join_refusal(mission, ref, p) is None
    joined_ref = joined(ref, plan.solver, p, v, mission=mission)
    first = joined_ref.entries[0]
    gamma = flight_path_deg(joined_ref, 0.0, first.t1_s)
    assert np.max(gamma) <= mission.settings.max_climb_deg + CLIMB_TOLERANCE_DEG
    assert np.min(gamma) >= -mission.settings.max_descent_deg - CLIMB_TOLERANCE_DEG
    assert np.allclose(joined_ref.sample(first.t1_s).p_enu_m, start, atol=1e-3)


def test_gcs_fly_refuses_a_vehicle_6000_km_away(capsys: pytest.CaptureFixture[str]) -> None:
    # The simulated PX4 starts at its default home (Zurich); the paper mission is over
    # New York. Refused before control is taken: exit 2 and one line saying why.
    with MavlinkSitl(PointMassVehicle(), port=0) as sitl:
        vehicle = "mavlink:" + sitl.connection_string
        code = main(["fly", str(PAPER), "--vehicle", vehicle, "--yes"])
        modes = [mode for _, mode, _ in sitl.mode_log]
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "refused: the vehicle is 6," in err and "km from the start of the mission" in err
    assert "OFFBOARD" not in modes
