"""The mission model: defaults, derived limits, ENU positions, flight order."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gcs.core.units import G_M_S2
from gcs.mission import (
    AltitudeFrame,
    Home,
    Loiter,
    LoiterExit,
    Mission,
    MissionSettings,
    Waypoint,
)

HOME = Home(40.5920, -73.9990, 3.0)


def test_enum_values_are_the_file_format_words() -> None:
    assert [frame.value for frame in AltitudeFrame] == ["relative", "amsl"]
    assert [exit_.value for exit_ in LoiterExit] == ["turns", "time", "unlimited", "altitude"]
    assert AltitudeFrame("amsl") is AltitudeFrame.AMSL
    assert LoiterExit.ALTITUDE == "altitude"  # StrEnum: compares as text


@pytest.mark.parametrize(
    ("item", "expected"),
    [
        (
            Waypoint(40.6, -74.0, 50.0),
            {
                "altitude_frame": AltitudeFrame.RELATIVE,
                "hold_s": 0.0,
                "acceptance_radius_m": 0.0,
            },
        ),
        (
            Loiter(40.6, -74.0, 50.0, 45.0),
            {
                "clockwise": True,
                "exit": LoiterExit.TURNS,
                "turns": 1.0,
                "time_s": 0.0,
                "altitude_frame": AltitudeFrame.RELATIVE,
                "heading_required": False,
            },
        ),
    ],
)
def test_item_defaults(item: Waypoint | Loiter, expected: dict[str, object]) -> None:
    for name, value in expected.items():
        assert getattr(item, name) == value


def test_kind_is_a_class_attribute_not_a_field() -> None:
    assert Waypoint.kind == "waypoint"
    assert Loiter.kind == "loiter"
    assert Waypoint(0.0, 0.0, 0.0).kind == "waypoint"
    assert "kind" not in {field.name for field in dataclasses.fields(Waypoint)}
    assert "kind" not in {field.name for field in dataclasses.fields(Loiter)}


def test_settings_defaults() -> None:
    settings = MissionSettings()
    assert settings == MissionSettings(
        cruise_airspeed_m_s=14.0,
        bank_limit_deg=35.0,
        kappa_max=0.02,
        degree=9,
        replan_rate_hz=10.0,
        loop_to=None,
        loop_repeat=-1,
    )


@pytest.mark.parametrize(
    ("airspeed_m_s", "bank_deg", "kappa_bank", "min_radius_m"),
    [
        # kappa = g tan(phi) / V^2 and r_min = 1 / kappa (DESIGN 3).
        (14.0, 35.0, 0.035034, 28.544),
        (14.0, 45.0, 0.050034, 19.986),
        (20.0, 30.0, 0.014155, 70.648),
    ],
)
def test_bank_limit_gives_curvature_and_smallest_radius(
    airspeed_m_s: float, bank_deg: float, kappa_bank: float, min_radius_m: float
) -> None:
    settings = MissionSettings(cruise_airspeed_m_s=airspeed_m_s, bank_limit_deg=bank_deg)
    assert settings.kappa_bank == pytest.approx(kappa_bank, abs=5e-7)
    assert settings.min_loiter_radius_m == pytest.approx(min_radius_m, abs=5e-4)
    assert settings.kappa_bank * settings.min_loiter_radius_m == pytest.approx(1.0)


def test_design_note_bank_angles_at_14_m_s() -> None:
    # DESIGN 3: at 14 m/s a 45 m loiter needs 23.9 deg of bank; kappa 0.02 is 21.8 deg.
    def bank_deg(curvature: float) -> float:
        return math.degrees(math.atan(curvature * 14.0**2 / G_M_S2))

    assert bank_deg(1 / 45.0) == pytest.approx(23.9, abs=0.05)
    assert bank_deg(0.02) == pytest.approx(21.8, abs=0.05)


def test_everything_is_frozen() -> None:
    mission = Mission("m", HOME, (Waypoint(40.6, -74.0, 50.0),))
    for value, name in (
        (mission, "name"),
        (mission.home, "latitude_deg"),
        (mission.items[0], "altitude_m"),
        (mission.settings, "degree"),
    ):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(value, name, 1)


def test_items_are_stored_as_a_tuple_however_given() -> None:
    items = [Waypoint(40.6, -74.0, 50.0), Loiter(40.61, -74.0, 50.0, 45.0)]
    from_list = Mission("m", HOME, items)  # type: ignore[arg-type]
    from_generator = Mission("m", HOME, (item for item in items))  # type: ignore[arg-type]
    assert isinstance(from_list.items, tuple)
    assert from_list == from_generator == Mission("m", HOME, tuple(items))


def test_with_items_and_with_settings_change_only_that() -> None:
    mission = Mission("m", HOME, (Waypoint(40.6, -74.0, 50.0),))
    loiter = Loiter(40.61, -74.0, 50.0, 45.0)
    changed = mission.with_items([*mission.items, loiter])
    assert changed.items == (*mission.items, loiter)
    assert (changed.name, changed.home, changed.settings) == (
        mission.name,
        mission.home,
        mission.settings,
    )
    looped = changed.with_settings(loop_to=1, loop_repeat=3)
    assert looped.settings == dataclasses.replace(MissionSettings(), loop_to=1, loop_repeat=3)
    assert dataclasses.replace(looped, name="other").name == "other"
    assert mission.items == (Waypoint(40.6, -74.0, 50.0),)  # the original is untouched


@pytest.mark.parametrize(
    ("item", "expected_enu_m"),
    [
        # 0.001 deg north at 40.59 N is 111.046 m (WGS-84 meridian radius).
        (Waypoint(40.5930, -73.9990, 50.0), (0.0, 111.046, 50.0)),
        # AMSL altitude: 53 m AMSL is 50 m above a home at 3 m AMSL.
        (Waypoint(40.5930, -73.9990, 53.0, AltitudeFrame.AMSL), (0.0, 111.046, 50.0)),
        # 0.001 deg east at 40.59 N is 84.65 m (radius of the parallel).
        (Loiter(40.5920, -73.9980, 60.0, 45.0), (84.652, 0.0, 60.0)),
        (Waypoint(40.5920, -73.9990, 0.0), (0.0, 0.0, 0.0)),
    ],
)
def test_enu_positions_convert_by_frame(
    item: Waypoint | Loiter, expected_enu_m: tuple[float, float, float]
) -> None:
    positions = Mission("m", HOME, (item,)).enu_positions()
    assert positions.shape == (1, 3)
    # The Earth's curvature lowers "up" by under a millimetre at 111 m.
    np.testing.assert_allclose(positions[0], expected_enu_m, atol=2e-3)


def test_enu_positions_shape_and_empty_mission() -> None:
    items = tuple(Waypoint(40.592 + 0.001 * k, -73.999, 50.0 + k) for k in range(5))
    positions = Mission("m", HOME, items).enu_positions()
    assert positions.shape == (5, 3)
    assert np.all(np.diff(positions[:, 1]) > 110.0)
    assert Mission("m", HOME, ()).enu_positions().shape == (0, 3)


@pytest.mark.parametrize("frame", list(AltitudeFrame))
def test_at_enu_places_items_in_metres_around_home(frame: AltitudeFrame) -> None:
    altitude_m = 60.0 if frame is AltitudeFrame.RELATIVE else 63.0
    waypoint = Waypoint.at_enu(HOME, 120.0, -340.0, altitude_m, frame, hold_s=2.0)
    loiter = Loiter.at_enu(HOME, -250.0, 80.0, altitude_m, 45.0, frame, clockwise=False)
    assert waypoint.hold_s == 2.0
    assert (loiter.radius_m, loiter.clockwise, loiter.altitude_frame) == (45.0, False, frame)
    positions = Mission("m", HOME, (waypoint, loiter)).enu_positions()
    np.testing.assert_allclose(positions[:, :2], [[120.0, -340.0], [-250.0, 80.0]], atol=1e-6)
    np.testing.assert_allclose(positions[:, 2], 60.0, atol=0.02)


@pytest.mark.parametrize(
    ("count", "loop_to", "expected"),
    [
        (1, None, []),
        (3, None, [(0, 1), (1, 2)]),
        (3, 0, [(0, 1), (1, 2), (2, 0)]),
        (4, 1, [(0, 1), (1, 2), (2, 3), (3, 1)]),
        # Looping back to the last item itself flies no leg.
        (3, 2, [(0, 1), (1, 2)]),
        # An invalid loop is left to validation, not guessed at.
        (3, 7, [(0, 1), (1, 2)]),
    ],
)
def test_flight_order(count: int, loop_to: int | None, expected: list[tuple[int, int]]) -> None:
    items = tuple(Waypoint(40.592 + 0.001 * k, -73.999, 50.0) for k in range(count))
    mission = Mission("m", HOME, items, MissionSettings(loop_to=loop_to))
    assert mission.flight_order() == expected


def test_altitude_amsl_by_frame() -> None:
    mission = Mission("m", HOME, ())
    assert mission.altitude_amsl_m(Waypoint(0.0, 0.0, 50.0)) == 53.0
    assert mission.altitude_amsl_m(Waypoint(0.0, 0.0, 50.0, AltitudeFrame.AMSL)) == 50.0
