"""The plan report's verdict on a leg: a reference that breaks the curvature bound is
not "solved", whatever the solver said, and its max |kappa| is the reference's own."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from gcs.mission import MissionError, dumps_json, load_mission
from gcs.planner.pieces import horizontal_curvature
from gcs.planner.plan import MissionPlan, PlannedPiece, plan_mission
from gcs.planner.report import OVER_KAPPA_STATUS, leg_windows, plan_report, sample_window
from tests.support.missions import enu_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def hairpin_plan() -> MissionPlan:
    """A leg that must turn back within 100 m between two waypoints 3 m apart sideways:
    the QP comes back with a cusp (|kappa| above 1 1/m)."""
    mission = enu_mission(
        [
            ("loiter", 0, 0, 50, 50, True, 1),
            ("wp", 200, 0, 50),
            ("wp", 100, 3, 50),
            ("loiter", 300, 100, 50, 50, True, 1),
            ("wp", 150, -150, 50),
        ],
        loop_to=0,
    )
    return plan_mission(mission, check_climb=False, check_turns=False)


def reference_max_kappa(plan: MissionPlan, number: int) -> float:
    """|kappa| of the reference over one report leg, sampled on a finer step."""
    ref = plan.reference()
    window = next(w for w in leg_windows(plan, ref) if w.number == number)
    _, smp = sample_window(ref, window.t0_s, window.t1_s, 0.005)
    return float(np.max(np.abs(horizontal_curvature(smp.v_enu_m_s, smp.a_enu_m_s2))))


def test_a_leg_over_the_curvature_bound_is_not_reported_solved() -> None:
    plan = hairpin_plan()
    report = plan_report(plan)
    bad = [leg for leg in report["legs"] if leg.get("exceeds_kappa_max")]
    assert [leg["index"] for leg in bad] == [1]
    leg = bad[0]
    assert leg["status"] == OVER_KAPPA_STATUS and leg["status"] != "solved"
    assert leg["solver_status"] == "solved"  # what the solver said is kept beside
    assert {"leg": 1, "kind": "kappa"} in report["violations"]
    # The figure is the reference's: far above kappa_max, as sampled independently.
    number = next(pp.info.leg for pp in plan.legs() if pp.info.items == (1, 2))
    real = reference_max_kappa(plan, number)
    assert real > 1.0
    assert leg["max_abs_kappa"] >= 0.98 * real
    assert report["max_abs_kappa"] == max(x["max_abs_kappa"] for x in report["legs"])


def test_the_reference_is_checked_even_where_the_solver_saw_no_violation() -> None:
    """The solver's check is on its own samples and linearisation; the report samples
    the reference itself, so a cusp the solver missed still makes the leg not flyable."""
    plan = hairpin_plan()

    def unaware(pp: PlannedPiece) -> PlannedPiece:
        if not pp.history:
            return pp
        last = dataclasses.replace(pp.history[-1], worst_violation=0.0, status="solved")
        return dataclasses.replace(pp, history=(*pp.history[:-1], last))

    blind = dataclasses.replace(
        plan,
        prefix=tuple(unaware(pp) for pp in plan.prefix),
        cycle=tuple(unaware(pp) for pp in plan.cycle),
    )
    leg = plan_report(blind)["legs"][1]
    assert leg["worst_violation"] == 0.0
    assert leg["exceeds_kappa_max"] and leg["status"] == OVER_KAPPA_STATUS


def test_legs_easing_into_tighter_loiters_stay_solved() -> None:
    """The paper mission's legs end at its 45 m loiters' 0.0222 1/m, above kappa_max
    0.02: within their eased bound, so solved and flyable."""
    plan = plan_mission(load_mission(EXAMPLES / "paper_mission.plan"))
    report = plan_report(plan)
    legs = [leg for leg in report["legs"] if leg["kind"] == "bernstein"]
    assert legs and all(leg["status"] == "solved" for leg in legs), legs
    assert not report["violations"]
    assert all(leg["kappa_bound"] > plan.kappa_max for leg in legs)
    assert report["max_abs_kappa"] > plan.kappa_max  # the loiters' 1/45 m, not 0


def test_a_leg_too_sharp_for_the_bank_limit_is_refused_for_flight() -> None:
    """The hairpin's cusp cannot be flown within the bank limit (flown, the aircraft
    banked to its cap and the flight still ended completed): planning it for flight is
    a MissionError naming the waypoint at the turn, and `gcs plan` (the preview) shows
    it flagged with exit 1, not 0."""
    mission = hairpin_plan().mission
    with pytest.raises(MissionError) as caught:
        plan_mission(mission)
    (problem,) = caught.value.problems
    assert problem.item in (1, 2) and problem.kind == "waypoint", problem
    assert "too close together" in problem.reason and "bank limit" in problem.reason
    # The paper mission's legs are well inside: planned for flight as before.
    plan_mission(load_mission(EXAMPLES / "paper_mission.plan"))


def test_gcs_plan_exits_1_for_a_plan_with_violations(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "hairpin.json"
    path.write_text(dumps_json(hairpin_plan().mission))
    assert main(["plan", str(path)]) == 1
    assert "VIOLATION" in capsys.readouterr().out
    assert main(["plan", str(EXAMPLES / "paper_mission.plan")]) == 0
