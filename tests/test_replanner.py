"""The replanner: continuous switches, fixed QP structure, fallbacks (paper Sec. IV-B)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs.mission import load_mission
from gcs.planner.legs import LegSolver
from gcs.planner.plan import plan_mission
from gcs.planner.reference import MissionReference, Scheduled
from gcs.planner.replanner import Replanner

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_mission.plan"


@pytest.fixture
def plan():
    return plan_mission(load_mission(PAPER))


def first_leg_entry(ref: MissionReference) -> Scheduled:
    return next(e for e in ref.entries if e.info.kind == "bernstein")


def test_switch_is_continuous_up_to_jerk(plan):
    ref = plan.reference().extended(300.0)
    e = first_leg_entry(ref)
    replanner = Replanner(plan.solver, t_opt_s=0.02)
    t = e.t0_s + 3.3
    result = replanner.replan(ref, t)
    d = result.diagnostics
    assert d.action == "replanned" and d.status == "solved"
    assert d.t_switch_s == pytest.approx(t + 0.02)
    old = ref.sample(d.t_switch_s)
    new = result.reference.sample(d.t_switch_s)
    for a, b in zip(
        (old.p_enu_m, old.v_enu_m_s, old.a_enu_m_s2, old.j_enu_m_s3),
        (new.p_enu_m, new.v_enu_m_s, new.a_enu_m_s2, new.j_enu_m_s3),
        strict=True,
    ):
        assert np.linalg.norm(a - b) < 1e-5
    # Before the switch nothing changed.
    t_before = np.linspace(0.0, d.t_switch_s - 1e-3, 200)
    assert np.allclose(ref.sample(t_before).p_enu_m, result.reference.sample(t_before).p_enu_m)


def test_replans_reuse_one_qp_per_structure(plan):
    ref = plan.reference().extended(300.0)
    e = first_leg_entry(ref)
    replanner = Replanner(plan.solver, t_opt_s=0.0)
    t = e.t0_s
    seen: dict[int, tuple[int, int]] = {}
    qps = {}
    while t < e.t1_s - 1.0:
        t += 0.1
        result = replanner.replan(ref, t)
        ref = result.reference
        assert result.diagnostics.action in {"replanned", "skipped"}
        for m, qp in plan.solver._problems.items():
            qps.setdefault(m, qp)
            assert qps[m] is qp  # set up once, updated in place afterwards
            pattern = (qp._A.nnz, qp._P.nnz)
            assert seen.setdefault(m, pattern) == pattern
    # The leg through 4 waypoints dropped them one by one: structures 5..1 segments.
    # One problem per segment count (the paper's legs are level: no climb rows).
    assert {(n, False) for n in (1, 2, 3, 4, 5)} <= set(plan.solver._problems)


def test_a_replan_that_starts_on_a_waypoint_linearises_around_a_moving_curve(plan):
    # Within a second of a waypoint the new plan starts on the waypoint itself; what is
    # left of the last solution is then the whole next segment (not a point that does
    # not move, whose curvature is unbounded).
    ref = plan.reference().extended(300.0)
    e = first_leg_entry(ref)
    leg = e.piece
    J = leg.junction_tau_s
    for k in range(1, len(J)):
        # The junction time as the replanner has it, and a rounding below it (arc length
        # and time tables need not agree to the last bit).
        for tau in (float(J[k - 1]), float(np.nextafter(J[k - 1], 0.0))):
            lin = Replanner._linearisation_ctrl(leg, tau, k)
            assert np.allclose(lin[0], leg.poly.ctrl[k - 1])
            qp = plan.solver.problem(lin.shape[0])
            v, _ = qp.velocity_acceleration_xy(lin, np.diff(J[k - 1 :]))
            assert np.min(np.linalg.norm(v, axis=1)) > 0.5 * plan.speed_m_s
    # And replanning from just before a waypoint keeps the bound.
    k = 2
    result = Replanner(plan.solver, t_opt_s=0.0).replan(ref, e.t0_s + float(J[k - 1]) - 0.5)
    d = result.diagnostics
    assert d.action == "replanned" and d.remaining_waypoints == len(J) - k - 1
    assert d.max_abs_kappa <= 1.05 * plan.kappa_max


def test_replan_on_a_loiter_changes_nothing(plan):
    ref = plan.reference()
    result = Replanner(plan.solver).replan(ref, 1.0)
    assert result.diagnostics.action == "skipped"
    assert result.reference is ref or result.reference.entries == ref.entries


class FailingSolver(LegSolver):
    def solve(self, *args, **kwargs):
        result = super().solve(*args, **kwargs)
        return type(result)(result.piece, result.diagnostics, ok=False)


class ExplodingSolver(LegSolver):
    def solve(self, *args, **kwargs):
        raise RuntimeError("injected planner failure")


@pytest.mark.parametrize("solver_type", [FailingSolver, ExplodingSolver])
def test_failed_solve_keeps_the_last_plan(plan, solver_type):
    ref = plan.reference().extended(300.0)
    e = first_leg_entry(ref)
    s = plan.mission.settings
    replanner = Replanner(solver_type(s.cruise_airspeed_m_s, s.kappa_max, s.degree))
    result = replanner.replan(ref, e.t0_s + 2.0)
    assert result.diagnostics.action == "kept"
    t = np.linspace(0, 200, 400)
    assert np.allclose(result.reference.sample(t).p_enu_m, ref.sample(t).p_enu_m)


def test_unusable_reference_falls_back_to_a_loiter(plan):
    ref = plan.reference().extended(300.0)
    e = first_leg_entry(ref)

    class Broken:
        duration_s = e.duration_s
        length_m = e.piece.length_m

        def evaluate(self, tau):
            nan = np.full((np.size(tau), 3), np.nan)
            return nan, nan, nan, nan

    broken_entries = tuple(
        Scheduled(x.t0_s, x.duration_s, Broken(), x.info) if x is e else x for x in ref.entries
    )
    broken = MissionReference(broken_entries, ref.cycle, ref.speed_m_s)
    result = Replanner(plan.solver).replan(broken, e.t0_s + 5.0)
    assert result.diagnostics.action == "loiter"
    later = result.reference.sample(np.linspace(e.t0_s + 6.0, e.t0_s + 100.0, 50))
    assert np.all(np.isfinite(later.p_enu_m)) and np.all(np.isfinite(later.j_enu_m_s3))
    speed = np.linalg.norm(later.v_enu_m_s, axis=1)
    assert np.allclose(speed, plan.speed_m_s)


def test_replanning_never_raises_or_returns_nan(plan):
    ref = plan.reference()
    replanner = Replanner(plan.solver, t_opt_s=0.01)
    rng = np.random.default_rng(0)
    for t in np.sort(rng.uniform(0.0, 3 * plan.lap_duration_s(), 60)):
        result = replanner.replan(ref, float(t))
        ref = result.reference
        s = ref.sample(float(t) + 0.5)
        assert all(np.all(np.isfinite(x)) for x in (s.p_enu_m, s.v_enu_m_s, s.a_enu_m_s2))


class CurvatureRowsFail(LegSolver):
    """OSQP fails whenever the curvature rows are in the problem (as it did beside the
    corner mission's sharp corners), and solves without them."""

    def problem(self, n_segments, slope_rows=True):
        qp = super().problem(n_segments, slope_rows)

        class Failing:
            def __getattr__(self, name):
                return getattr(qp, name)

            def solve(self, points, start, end, durations, linearisation):
                res = qp.solve(points, start, end, durations, linearisation)
                if linearisation is not None and linearisation.curvature:
                    return replace(res, status="maximum iterations reached", ok=False)
                return res

        return Failing()


def test_a_replan_that_fails_with_its_curvature_rows_keeps_the_last_plan(plan):
    """Paper Sec. IV-B: continuous replanning keeps the last feasible solution. Solved
    again without the rows, the piece would have no bound on its curvature (the corner
    mission's replans spliced in cusps of up to 1400 1/m that way)."""
    ref = plan.reference().extended(300.0)
    e = first_leg_entry(ref)
    s = plan.mission.settings
    solver = CurvatureRowsFail(s.cruise_airspeed_m_s, s.kappa_max, s.degree)
    result = Replanner(solver).replan(ref, e.t0_s + 2.0)
    d = result.diagnostics
    assert d.action == "kept" and d.fallback == "none" and result.piece is None
    assert "solve failed" in d.reason
    t = np.linspace(0, 200, 400)
    assert np.allclose(result.reference.sample(t).p_enu_m, ref.sample(t).p_enu_m)
    # Planning a mission still retries without the rows (it refines and checks densely).
    leg = e.piece
    start = ref.sample(e.t0_s).flat_state()
    lin = leg.poly.ctrl
    planned = solver.solve(leg.points_enu_m, start, leg.end, leg.poly.durations_s, lin)
    assert planned.ok and planned.diagnostics.fallback != "none"


def _survey_leg_plan():
    """One leg through 80 waypoints of a back-and-forth survey (lanes 200 m apart,
    waypoints 150 m apart along them): 80 segments and more."""
    from gcs.mission import Home, Mission, Waypoint

    home = Home(40.592, -73.999, 3.0)
    points = []
    for lane in range(4):
        xs = range(20) if lane % 2 == 0 else range(19, -1, -1)
        points += [(150.0 * x, 400.0 * lane + (0.0 if x % 2 else 30.0)) for x in xs]
    items = tuple(Waypoint.at_enu(home, e, n, 60.0) for e, n in points)
    return plan_mission(Mission("survey", home, items))


def test_a_replan_of_a_long_leg_solves_its_horizon_and_keeps_the_rest():
    # The whole rest of the leg was solved again at every replan, a solve growing with
    # the leg: 97 ms each on a 500-waypoint leg, more than the 10 Hz period.
    from gcs.planner.replanner import HORIZON_SEGMENTS

    plan = _survey_leg_plan()
    ref = plan.reference()
    leg = ref.entries[0].piece
    assert leg.poly.n_segments > 3 * HORIZON_SEGMENTS
    replanner = Replanner(plan.solver, t_opt_s=0.02)
    result = replanner.replan(ref, 2.0)
    d = result.diagnostics
    assert d.action == "replanned" and d.status == "solved"
    piece = result.piece
    # What was solved is the horizon, which is what the flight checks for sharp turns.
    assert result.solved is not None and result.solved.poly.n_segments == HORIZON_SEGMENTS
    # Beyond the horizon: the last plan's own segments, untouched, to the same end.
    assert np.array_equal(piece.poly.ctrl[HORIZON_SEGMENTS:], leg.poly.ctrl[HORIZON_SEGMENTS:])
    assert np.array_equal(piece.points_enu_m[-5:], leg.points_enu_m[-5:])
    assert piece.length_m == pytest.approx(leg.length_m - 14.0 * 2.02, abs=5.0)
    # Joined C2 in the flown (arc-length) reference at the horizon's end, and so on.
    t_join = d.t_switch_s + piece.junction_tau_s[HORIZON_SEGMENTS]
    before = result.reference.sample(np.array([t_join - 1e-4]))
    after = result.reference.sample(np.array([t_join + 1e-4]))
    for a, b, tol in (
        (before.p_enu_m, after.p_enu_m, 0.01),
        (before.v_enu_m_s, after.v_enu_m_s, 0.01),
        (before.a_enu_m_s2, after.a_enu_m_s2, 0.01),
    ):
        assert np.linalg.norm(a - b) < tol
    # And a whole flight of replans along it stays continuous and finite.
    for k in range(40):
        result = replanner.replan(result.reference, 2.1 + 0.1 * k)
        assert result.diagnostics.action in ("replanned", "skipped")
    t = np.arange(0.0, 200.0, 0.05)
    s = result.reference.sample(t)
    assert np.all(np.isfinite(s.p_enu_m)) and np.all(np.isfinite(s.a_enu_m_s2))
    assert np.max(np.linalg.norm(np.diff(s.p_enu_m, axis=0), axis=1)) < 14.0 * 0.05 * 1.01
