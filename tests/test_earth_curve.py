"""Missions tens of kilometres wide, over an Earth that curves away under the world frame.

The world frame is a plane tangent at home (DESIGN 2): 50 km out the ground is 196 m
below it. A leg between two points at one altitude is a chord under the curve (49 m
of sag in the middle of a 50 km leg), a loiter flown level in the plane leaves its
altitude on the side away from home, and an item 50 m above home there has an up of
-146 m. The planner keeps its legs on the curve, validation refuses a loiter the plane
cannot hold near its altitude, and the simulators' ground is home's altitude on the
curve, as JSBSim's always was.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from gcs.core.geodesy import geodetic_from_enu
from gcs.core.vehicle import InitialCondition
from gcs.mission import Home, Loiter, Mission, MissionError, Waypoint, dumps_json, validate
from gcs.planner.plan import plan_mission
from gcs.vehicle.ground import ground_problem
from gcs.vehicle.pointmass import PointMassVehicle

HOME = Home(40.592, -73.999, 3.0)


def _heights_above_home_m(mission: Mission) -> np.ndarray:
    """The planned reference's height above home (m) over one lap, every 0.5 s."""
    plan = plan_mission(mission)
    p = plan.reference().sample(np.arange(0.0, plan.lap_duration_s(), 0.5)).p_enu_m
    _, _, alt = geodetic_from_enu(mission.home, p[:, 0], p[:, 1], p[:, 2])
    return np.asarray(alt) - mission.home.altitude_amsl_m


def test_a_50_km_leg_stays_at_its_altitude_all_along() -> None:
    # Planned on the chord, the leg sank to 1.1 m above home in its middle.
    mission = Mission(
        "long",
        HOME,
        (Waypoint.at_enu(HOME, 0.0, 0.0, 50.0), Waypoint.at_enu(HOME, 50_000.0, 0.0, 50.0)),
    )
    heights_m = _heights_above_home_m(mission)
    assert heights_m.min() == pytest.approx(50.0, abs=0.5)
    assert heights_m.max() == pytest.approx(50.0, abs=0.5)


def test_a_long_climb_rises_evenly_over_the_curve() -> None:
    # 25 km from a loiter at 100 m to one at 400 m: on the curve the leg is the straight
    # climb between them, never below the lower end (the chord sagged 12 m under it).
    mission = Mission(
        "climb",
        HOME,
        (
            Loiter.at_enu(HOME, 0.0, 0.0, 100.0, 60.0),
            Waypoint.at_enu(HOME, 12_500.0, 300.0, 250.0),
            Loiter.at_enu(HOME, 25_000.0, 0.0, 400.0, 60.0),
        ),
    )
    heights_m = _heights_above_home_m(mission)
    assert heights_m.min() > 99.5
    assert heights_m.max() < 400.5


def _huge_loiter(e_m: float) -> Mission:
    return Mission(
        "huge",
        HOME,
        (
            Loiter.at_enu(HOME, e_m, 0.0, 50.0, 10_000.0),
            Waypoint.at_enu(HOME, e_m + 11_000.0, 1_000.0, 50.0),
            Waypoint.at_enu(HOME, e_m + 12_000.0, 5_000.0, 50.0),
        ),
    )


def test_a_huge_loiter_far_out_is_refused_with_its_figures() -> None:
    # Its circle, level in the plane tangent at home, passed 31 m under its altitude on
    # the side towards home and 47 m above it on the other: planned and flown silently.
    with pytest.raises(MissionError) as caught:
        validate(_huge_loiter(25_000.0))
    problem = caught.value.problems[0]
    assert (problem.item, problem.field) == (0, "radius_m")
    assert "10000.0 m circle 25.0 km from home" in problem.reason
    assert "31 m below its altitude and 47 m above it, more than 10 m" in problem.reason


def test_a_huge_loiter_at_home_is_planned() -> None:
    # Centred at home its rim is 7.9 m above its altitude: within PX4's 10 m.
    heights_m = _heights_above_home_m(_huge_loiter(0.0))
    assert heights_m.min() > 49.5
    assert heights_m.max() < 58.5


def _far_field() -> Mission:
    """A mission flown 30 km from home at 60 m: its items' up is about -11 m."""
    return Mission(
        "far",
        HOME,
        (
            Waypoint.at_enu(HOME, 30_000.0, 0.0, 60.0),
            Waypoint.at_enu(HOME, 30_400.0, 0.0, 60.0),
            Waypoint.at_enu(HOME, 30_800.0, 300.0, 60.0),
            Loiter.at_enu(HOME, 31_000.0, 700.0, 60.0, 50.0),
        ),
    )


def test_the_simulators_ground_is_read_from_heights_above_home() -> None:
    # It was read from the items' up: "item 0: 11 m below home, in the simulators'
    # ground" for an item 60 m above home.
    mission = _far_field()
    assert mission.enu_positions()[:, 2].max() < -9.0
    assert ground_problem(mission) is None


def test_the_point_mass_ground_curves_with_the_earth() -> None:
    vehicle = PointMassVehicle(home_latitude_deg=HOME.latitude_deg)
    drop_m = 50_000.0**2 / (2.0 * 6_371_000.0)  # 196 m
    cruise = np.array([0.0, 14.0, 0.0])
    state = vehicle.reset(
        InitialCondition(p_enu_m=np.array([50_000.0, 0.0, 50.0 - drop_m]), v_enu_m_s=cruise)
    )
    assert state.height_agl_m == pytest.approx(50.0, abs=1.0)
    # Under the curve, it is stopped on it, as on the ground at home.
    vehicle.reset(
        InitialCondition(p_enu_m=np.array([50_000.0, 0.0, -drop_m - 5.0]), v_enu_m_s=cruise)
    )
    state = vehicle.step(0.01)
    assert state.height_agl_m == pytest.approx(0.0, abs=0.5)


@pytest.mark.parametrize("vehicle", ["pointmass", pytest.param("jsbsim", marks=pytest.mark.jsbsim)])
def test_gcs_fly_flies_a_mission_30_km_out(
    vehicle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Refused before ("10 m below home"), though JSBSim's round Earth flew it.
    path = tmp_path / "far.json"
    path.write_text(dumps_json(_far_field()))
    code = main(["fly", str(path), "--vehicle", vehicle, "--duration", "20"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "status: completed" in out
