"""Operator interventions as edits of a reference: pause, rejoin, hold and go on.

Each edit is checked without flying: the new reference is continuous where it is spliced
in (the controller feeds forward velocity and acceleration, so a jump there is a jolt),
it goes where the mission goes, and the reference it was made from is left as it was.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gcs.mission import load_mission
from gcs.planner.interventions import (
    REJOIN_SKIP_S,
    extend_hold,
    held_loiter,
    pause_loiter,
    rejoin,
    release_hold,
)
from gcs.planner.pieces import LegPiece, LoiterPiece
from gcs.planner.plan import MissionPlan, plan_mission
from gcs.planner.reference import MissionReference, Scheduled
from tests.support.missions import enu_mission, unlimited_loiter_mission

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_mission.plan"


@pytest.fixture(scope="module")
def paper_plan() -> MissionPlan:
    return plan_mission(load_mission(PAPER))


@pytest.fixture(scope="module")
def unlimited_plan() -> MissionPlan:
    """A loop whose second loiter is NAV_LOITER_UNLIM (planned as one turn)."""
    return plan_mission(unlimited_loiter_mission())


def first_entry(ref: MissionReference, kind: str, until_s: float = 1000.0) -> Scheduled:
    return next(e for e in ref.extended(until_s).entries if e.info.kind == kind)


def assert_continuous(
    before: MissionReference, after: MissionReference, t_s: float, order: int, atol: float = 1e-6
) -> None:
    """Equal flat outputs at ``t_s`` up to derivative ``order`` (0 position .. 3 jerk)."""
    a, b = before.sample(t_s), after.sample(t_s)
    pairs = [
        (a.p_enu_m, b.p_enu_m),
        (a.v_enu_m_s, b.v_enu_m_s),
        (a.a_enu_m_s2, b.a_enu_m_s2),
        (a.j_enu_m_s3, b.j_enu_m_s3),
    ]
    for k, (x, y) in enumerate(pairs[: order + 1]):
        np.testing.assert_allclose(y, x, atol=atol, err_msg=f"derivative {k} at {t_s}")


def entry_index(ref: MissionReference, t_s: float) -> int:
    return next(i for i, e in enumerate(ref.entries) if e.t0_s <= t_s < e.t1_s)


# --------------------------------------------------------------------------- pause
def test_pause_loiter_circles_from_where_the_reference_is(paper_plan):
    ref = paper_plan.reference()
    leg = first_entry(ref, "bernstein")
    t = leg.t0_s + 9.8
    paused = pause_loiter(ref, t, paper_plan.kappa_max)

    # The circle is level: the leg's vertical speed there (under a millimetre per
    # second, the earth's curvature under the ENU frame) is not carried over.
    assert_continuous(ref, paused, t, order=1, atol=1e-3)
    np.testing.assert_allclose(paused.sample(t).p_enu_m, ref.sample(t).p_enu_m, atol=1e-9)
    entry = paused.entry_at(t)
    assert isinstance(entry.piece, LoiterPiece) and entry.info.leg == -1
    assert math.isinf(entry.duration_s) and paused.cycle == ()  # the mission is dropped
    # Before the pause, the reference is what it was.
    assert_continuous(ref, paused, t - 1.0, order=3)
    # After it, a circle of radius 1 / kappa_max at the reference's height.
    s = paused.sample(np.linspace(t, t + 200.0, 50))
    centre = entry.piece.circle.centre_enu_m
    radius = np.linalg.norm(s.p_enu_m[:, :2] - centre[:2], axis=1)
    np.testing.assert_allclose(radius, 1.0 / paper_plan.kappa_max, rtol=1e-9)
    np.testing.assert_allclose(s.p_enu_m[:, 2], ref.sample(t).p_enu_m[2], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(s.v_enu_m_s, axis=1), paper_plan.speed_m_s, rtol=1e-9)


# --------------------------------------------------------------------------- rejoin
def test_rejoin_flies_the_interrupted_legs_remaining_waypoints(paper_plan):
    ref = paper_plan.reference()
    leg_entry = first_entry(ref, "bernstein")
    leg = leg_entry.piece
    assert isinstance(leg, LegPiece)
    t_pause = leg_entry.t0_s + 8.0
    paused = pause_loiter(ref, t_pause, paper_plan.kappa_max)
    t = t_pause + 20.0  # some way round the pause loiter
    back = rejoin(ref, t_pause, paused, t, paper_plan.solver, paper_plan.lap_duration_s())
    assert back is not None

    # Continuous with the pause loiter where it starts, jerk included (the leg's start
    # state is the loiter's flat state), and the loiter flown before is kept.
    assert_continuous(paused, back, t, order=3)
    assert_continuous(paused, back, t - 5.0, order=3)
    entry = back.entry_at(t)
    new = entry.piece
    assert isinstance(new, LegPiece) and entry.t0_s == t
    assert (entry.info.leg, entry.info.lap) == (leg_entry.info.leg, leg_entry.info.lap)
    # It ends as the interrupted leg ends, through the waypoints not yet passed (nor
    # so close ahead that the first segment would be too short to plan).
    np.testing.assert_allclose(new.end.p_enu_m, leg.end.p_enu_m)
    np.testing.assert_allclose(new.end.v_enu_m_s, leg.end.v_enu_m_s)
    tau_pause = t_pause - leg_entry.t0_s
    passed = leg.junction_tau_s[1:] <= tau_pause + REJOIN_SKIP_S
    assert passed.any() and not passed.all()  # the pause fell inside the leg
    for point, was_passed in zip(leg.points_enu_m[1:], passed, strict=True):
        d = np.min(np.linalg.norm(new.points_enu_m - point, axis=1))
        assert (d > 1.0) if was_passed else (d < 1e-9)
    np.testing.assert_allclose(new.points_enu_m[0], paused.sample(t).p_enu_m)
    # What followed the leg goes on unchanged, shifted to the rejoin's end.
    after = back.entries[entry_index(back, t) + 1]
    full = ref.extended(t + 1000.0)
    followed = full.entries[entry_index(full, leg_entry.t0_s) + 1]
    assert after.piece is followed.piece and after.info == followed.info
    assert after.t0_s == pytest.approx(entry.t1_s)
    assert back.cycle == ref.cycle
    # References are values: the one rejoined from is untouched.
    assert paused.entry_at(t + 1.0).info.leg == -1


def test_rejoin_from_a_pause_on_a_loiter_takes_the_next_leg_whole(paper_plan):
    ref = paper_plan.reference()
    loiter = ref.entries[0]
    assert loiter.info.kind == "loiter"
    t_pause = loiter.t0_s + 5.0
    paused = pause_loiter(ref, t_pause, paper_plan.kappa_max)
    t = t_pause + 15.0
    back = rejoin(ref, t_pause, paused, t, paper_plan.solver, paper_plan.lap_duration_s())
    assert back is not None
    assert_continuous(paused, back, t, order=3)
    next_leg = first_entry(ref, "bernstein")
    new = back.entry_at(t).piece
    assert isinstance(new, LegPiece) and isinstance(next_leg.piece, LegPiece)
    assert back.entry_at(t).info == next_leg.info
    for point in next_leg.piece.points_enu_m[1:]:
        assert np.min(np.linalg.norm(new.points_enu_m - point, axis=1)) < 1e-9


def test_rejoin_with_no_leg_left_keeps_the_pause():
    plan = plan_mission(
        enu_mission(
            [
                ("wp", 0, 0, 50),
                ("wp", 300, 0, 50),
                ("wp", 300, 300, 50),
                ("loiter", 600, 0, 50, 60, True, 1),
            ]
        )
    )
    ref = plan.reference()
    final = ref.entries[-1]
    assert math.isinf(final.duration_s) and ref.cycle == ()
    t_pause = final.t0_s + 10.0
    paused = pause_loiter(ref, t_pause, plan.kappa_max)
    assert rejoin(ref, t_pause, paused, t_pause + 10.0, plan.solver, plan.lap_duration_s()) is None


# --------------------------------------------------------------------------- held loiters
def test_extend_hold_adds_a_turn_only_near_the_end(unlimited_plan):
    ref = unlimited_plan.reference()
    held = next(e for e in ref.extended(500.0).entries if e.info.hold)
    assert isinstance(held.piece, LoiterPiece)
    turn = 2 * math.pi / held.piece.circle.rate_rad_s
    assert held_loiter(ref, held.t0_s + 1.0) == held
    assert held_loiter(ref, held.t0_s - 1.0) is None
    assert extend_hold(ref, held.t1_s - 2.0) is None  # not yet
    assert extend_hold(ref, held.t0_s - 1.0) is None  # not on the held loiter

    t = held.t1_s - 0.5
    longer = extend_hold(ref, t)
    assert longer is not None
    assert_continuous(ref, longer, t, order=3)
    entry = longer.entry_at(t)
    assert entry.info == held.info and entry.t1_s == pytest.approx(held.t1_s + turn)
    # The exit is the same point, one turn later; the next leg follows it unchanged.
    np.testing.assert_allclose(
        longer.sample(entry.t1_s - 1e-6).p_enu_m, ref.sample(held.t1_s - 1e-6).p_enu_m, atol=1e-4
    )
    nxt = longer.entry_at(entry.t1_s + 1e-6)
    assert nxt.piece is ref.entry_at(held.t1_s + 1e-6).piece
    assert nxt.t0_s == pytest.approx(held.t1_s + turn)
    assert ref.entry_at(t).t1_s == held.t1_s  # the input is untouched


@pytest.mark.parametrize("after_extension_s", [0.2, 14.0])
def test_release_hold_leaves_at_the_next_pass_of_the_exit(unlimited_plan, after_extension_s):
    ref = unlimited_plan.reference()
    held = next(e for e in ref.extended(500.0).entries if e.info.hold)
    assert isinstance(held.piece, LoiterPiece)
    turn = 2 * math.pi / held.piece.circle.rate_rad_s
    exit_p = ref.sample(held.t1_s - 1e-6).p_enu_m
    # Held for three more turns; released soon after the last one was added (more than
    # a turn to go: the extra one is dropped) or later in the turn.
    t = held.t1_s - 0.5
    for _ in range(3):
        extended = extend_hold(ref, t)
        assert extended is not None
        ref, t_ext = extended, t
        t = ref.entry_at(t).t1_s - 0.5
    t_go = t_ext + after_extension_s
    assert held_loiter(ref, t_go) is not None
    released = release_hold(ref, t_go)
    assert released is not None
    assert_continuous(ref, released, t_go, order=3)
    entry = released.entry_at(t_go)
    assert 0.0 < entry.t1_s - t_go < turn
    np.testing.assert_allclose(released.sample(entry.t1_s - 1e-6).p_enu_m, exit_p, atol=1e-4)
    assert released.entry_at(entry.t1_s + 1e-6).info.kind == "bernstein"
    assert release_hold(released, entry.t1_s + 1.0) is None  # on the leg after it
