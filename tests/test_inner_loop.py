"""PX4-like inner loop without JSBSim: rate limits, coordination, anti-windup, scaling."""

from __future__ import annotations

import bisect
import math
import random
from dataclasses import replace

import pytest

from gcs.vehicle.inner_loop import (
    G_M_S2,
    BodyRateSetpoint,
    InnerLoop,
    InnerLoopParams,
    SurfaceCommand,
    ThrottleMap,
    body_rate_setpoint,
    coordinated_turn_body_rates,
)

V_TRIM = 14.0
DT = 1.0 / 120.0

# Thrust grows with throttle; at 20 m/s the windmilling prop brakes (negative thrust) at
# part throttle, as the JSBSim propeller does.
SYNTHETIC_MAP = ThrottleMap(
    airspeeds_m_s=(10.0, 20.0),
    throttles=(0.0, 0.25, 0.5, 0.75, 1.0),
    thrust_n=((0.0, 0.5, 1.5, 3.0, 5.0), (0.0, -0.8, 0.2, 1.6, 3.2)),
)


def _params(**kw: float) -> InnerLoopParams:
    return replace(InnerLoopParams(airspeed_trim_m_s=V_TRIM), **kw)


def _sp(params: InnerLoopParams, **kw: float) -> BodyRateSetpoint:
    args = dict(
        roll_cmd_rad=0.0,
        pitch_cmd_rad=0.0,
        roll_rate_ff_rad_s=0.0,
        pitch_rate_ff_rad_s=0.0,
        roll_rad=0.0,
        pitch_rad=0.0,
        airspeed_m_s=V_TRIM,
    )
    args.update(kw)
    return body_rate_setpoint(params=params, **args)


# -- attitude loop -----------------------------------------------------------------------


def test_level_attitude_on_target_asks_for_no_rates() -> None:
    assert _sp(_params()) == BodyRateSetpoint(0.0, 0.0, 0.0)


def test_attitude_errors_over_time_constant() -> None:
    par = _params(roll_time_constant_s=0.4, pitch_time_constant_s=0.5)
    sp = _sp(par, roll_cmd_rad=0.1, pitch_cmd_rad=0.05)
    # Commanded attitude differs from measured: the coordination of the commanded
    # attitude is not subtracted (no feed-forward given), so p and q are error / tau.
    assert sp.p_rad_s == pytest.approx(0.1 / 0.4)
    assert sp.q_rad_s == pytest.approx(0.05 / 0.5)
    assert sp.r_rad_s == pytest.approx(0.0)


@pytest.mark.parametrize(
    ("kw", "axis", "limit_name", "sign"),
    [
        ({"roll_cmd_rad": 2.0}, 0, "roll_rate_max_rad_s", 1.0),
        ({"roll_cmd_rad": -2.0}, 0, "roll_rate_max_rad_s", -1.0),
        ({"pitch_cmd_rad": 1.0}, 1, "pitch_rate_max_up_rad_s", 1.0),
        ({"pitch_cmd_rad": -1.0}, 1, "pitch_rate_max_down_rad_s", -1.0),
        ({"roll_rate_ff_rad_s": 5.0}, 0, "roll_rate_max_rad_s", 1.0),
        ({"pitch_rate_ff_rad_s": -5.0}, 1, "pitch_rate_max_down_rad_s", -1.0),
    ],
)
def test_rate_setpoints_are_limited(kw: dict, axis: int, limit_name: str, sign: float) -> None:
    par = _params(pitch_rate_max_up_rad_s=0.8, pitch_rate_max_down_rad_s=0.5)
    sp = _sp(par, **kw)
    assert sp[axis] == pytest.approx(sign * getattr(par, limit_name))


def test_yaw_rate_limit() -> None:
    par = _params(yaw_rate_max_rad_s=0.3)
    # Steep bank at low speed: coordination alone asks for more than the limit.
    sp = _sp(par, roll_cmd_rad=math.radians(60), roll_rad=math.radians(60), airspeed_m_s=9.0)
    assert sp.r_rad_s == pytest.approx(0.3)


@pytest.mark.parametrize("bank_deg", [-45.0, -20.0, 10.0, 30.0, 45.0])
def test_turn_coordination_matches_steady_turn(bank_deg: float) -> None:
    par = _params()
    phi = math.radians(bank_deg)
    theta = math.radians(3.0)
    turn = coordinated_turn_body_rates(phi, theta, V_TRIM, par)
    psi_dot = G_M_S2 * math.tan(phi) * math.cos(theta) / V_TRIM
    assert turn.p_rad_s == pytest.approx(-math.sin(theta) * psi_dot)
    assert turn.q_rad_s == pytest.approx(math.sin(phi) * math.cos(theta) * psi_dot)
    assert turn.r_rad_s == pytest.approx(math.cos(phi) * math.cos(theta) * psi_dot)
    # Holding a bank with no feed-forward asks for exactly the coordinated-turn rates.
    sp = _sp(par, roll_cmd_rad=phi, pitch_cmd_rad=theta, roll_rad=phi, pitch_rad=theta)
    assert tuple(sp) == pytest.approx(tuple(turn))


def test_flatness_feed_forward_in_steady_turn_is_not_counted_twice() -> None:
    """omega_vy = psi_dot sin(phi) in a steady turn is the coordination already applied."""
    par = _params()
    phi = math.radians(30.0)
    turn = coordinated_turn_body_rates(phi, 0.0, V_TRIM, par)
    hold = _sp(par, roll_cmd_rad=phi, roll_rad=phi)
    with_ff = _sp(
        par,
        roll_cmd_rad=phi,
        roll_rad=phi,
        roll_rate_ff_rad_s=turn.p_rad_s + 1e-12,
        pitch_rate_ff_rad_s=turn.q_rad_s,
    )
    assert tuple(with_ff) == pytest.approx(tuple(hold), abs=1e-9)


def test_feed_forward_beyond_the_turn_is_added() -> None:
    par = _params()
    sp = _sp(par, roll_rate_ff_rad_s=0.3, pitch_rate_ff_rad_s=-0.1)
    assert sp.p_rad_s == pytest.approx(0.3)
    assert sp.q_rad_s == pytest.approx(-0.1)


def test_coordination_airspeed_is_clamped() -> None:
    par = _params(airspeed_min_m_s=9.0)
    phi = math.radians(20.0)
    at_min = coordinated_turn_body_rates(phi, 0.0, 9.0, par)
    assert coordinated_turn_body_rates(phi, 0.0, 0.5, par) == at_min


# -- rate loop ---------------------------------------------------------------------------


def _loop(**kw: float) -> InnerLoop:
    return InnerLoop(_params(**kw), SYNTHETIC_MAP)


def _update(loop: InnerLoop, **kw: float) -> SurfaceCommand:
    args = dict(
        roll_cmd_rad=0.0,
        pitch_cmd_rad=0.0,
        roll_rate_ff_rad_s=0.0,
        pitch_rate_ff_rad_s=0.0,
        thrust_cmd_n=1.5,
        roll_rad=0.0,
        pitch_rad=0.0,
        p_rad_s=0.0,
        q_rad_s=0.0,
        r_rad_s=0.0,
        airspeed_m_s=V_TRIM,
        dt_s=DT,
    )
    args.update(kw)
    return loop.update(**args)


def test_outputs_are_trims_at_zero_error() -> None:
    loop = _loop(trim_aileron=0.02, trim_elevator=-0.05, trim_rudder=0.01)
    out = _update(loop)
    assert (out.aileron, out.elevator, out.rudder) == pytest.approx((0.02, -0.05, 0.01))


def test_output_signs_are_positive_moments() -> None:
    loop = _loop()
    out = _update(loop, roll_cmd_rad=0.2, pitch_cmd_rad=0.1)
    assert out.aileron > 0.0  # roll right
    assert out.elevator > 0.0  # nose up
    out = _update(_loop(), r_rad_s=-0.2)  # yawing left with no demand: rudder right
    assert out.rudder > 0.0


def test_airspeed_scaling_pi_squared_ff_linear() -> None:
    """PI terms scale with (V_trim / V)^2, the rate feed-forward with V_trim / V."""
    pi_only = dict(roll_rate_ff=0.0, roll_rate_i=0.0, roll_rate_p=0.1)
    ff_only = dict(roll_rate_ff=0.3, roll_rate_i=0.0, roll_rate_p=0.0)
    # A measured rate error (p = -0.5) for the P term; a feed-forward via a commanded rate.
    p_trim = _update(_loop(**pi_only), p_rad_s=-0.5).aileron
    p_slow = _update(_loop(**pi_only), p_rad_s=-0.5, airspeed_m_s=V_TRIM / 1.4).aileron
    assert p_slow == pytest.approx(1.4**2 * p_trim)
    f_trim = _update(_loop(**ff_only), roll_rate_ff_rad_s=0.5).aileron
    f_fast = _update(_loop(**ff_only), roll_rate_ff_rad_s=0.5, airspeed_m_s=V_TRIM * 1.25).aileron
    assert f_fast == pytest.approx(f_trim / 1.25)


def test_airspeed_scaling_is_clamped() -> None:
    loop = _loop(airspeed_min_m_s=9.0, airspeed_max_m_s=25.0)
    assert loop.airspeed_scaling(3.0) == pytest.approx(V_TRIM / 9.0)
    assert loop.airspeed_scaling(40.0) == pytest.approx(V_TRIM / 25.0)
    assert loop.airspeed_scaling(float("nan")) == pytest.approx(1.0)


def test_integrator_is_clamped() -> None:
    loop = _loop(roll_rate_p=0.0, roll_rate_ff=0.0, roll_rate_i=5.0, roll_rate_i_max=0.15)
    for _ in range(600):
        out = _update(loop, p_rad_s=-0.2)  # small error, output far from saturation
    assert loop.integrators[0] == pytest.approx(0.15)
    assert out.aileron == pytest.approx(0.15)


def test_integrator_freezes_while_output_saturates() -> None:
    # Feed-forward alone saturates the aileron; the rate error keeps pushing the same way.
    loop = _loop(roll_rate_p=0.0, roll_rate_ff=2.0, roll_rate_i=1.0, roll_rate_i_max=0.5)
    for _ in range(240):
        out = _update(loop, roll_rate_ff_rad_s=1.0, p_rad_s=0.2)
    assert out.aileron == 1.0
    assert loop.integrators[0] == 0.0
    # An error the other way unwinds it at once, even while still saturated.
    _update(loop, roll_rate_ff_rad_s=1.0, p_rad_s=1.5)
    assert loop.integrators[0] < 0.0


def test_outputs_stay_in_range_for_wild_inputs() -> None:
    loop = _loop()
    for roll, p in ((3.0, -20.0), (-3.0, 20.0)):
        out = _update(loop, roll_cmd_rad=roll, pitch_cmd_rad=-roll, p_rad_s=p, q_rad_s=p, r_rad_s=p)
        for u in (out.aileron, out.elevator, out.rudder):
            assert -1.0 <= u <= 1.0
        assert 0.0 <= out.throttle <= 1.0


def test_reset_clears_integrators() -> None:
    loop = _loop()
    for _ in range(50):
        _update(loop, p_rad_s=0.3, q_rad_s=-0.3, r_rad_s=0.1)
    assert any(i != 0.0 for i in loop.integrators)
    loop.reset()
    assert loop.integrators == (0.0, 0.0, 0.0)


def test_params_are_frozen_and_validated() -> None:
    par = InnerLoopParams()
    with pytest.raises(AttributeError):
        par.roll_time_constant_s = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        InnerLoopParams(roll_time_constant_s=0.0)
    with pytest.raises(ValueError):
        InnerLoopParams(airspeed_min_m_s=15.0, airspeed_trim_m_s=14.0)
    with pytest.raises(ValueError):
        InnerLoopParams(pitch_rate_i_max=-0.1)


# -- thrust to throttle ------------------------------------------------------------------


@pytest.mark.parametrize("throttle", [0.3, 0.5, 0.62, 0.9, 1.0])
def test_throttle_map_inverts_the_forward_map(throttle: float) -> None:
    for v in (10.0, 20.0):
        thrust = SYNTHETIC_MAP.thrust_for(throttle, v)
        assert SYNTHETIC_MAP.throttle_for(thrust, v) == pytest.approx(throttle)
    # Between rows the inverse blends the rows' inverses, not the rows: close, not exact
    # (the JSBSim table's rows are 2 m/s apart, this one's 10 m/s).
    thrust = SYNTHETIC_MAP.thrust_for(throttle, 13.0)
    assert SYNTHETIC_MAP.throttle_for(thrust, 13.0) == pytest.approx(throttle, abs=0.06)


def test_throttle_map_exact_on_grid() -> None:
    assert SYNTHETIC_MAP.throttle_for(1.5, 10.0) == pytest.approx(0.5)
    assert SYNTHETIC_MAP.throttle_for(1.6, 20.0) == pytest.approx(0.75)
    assert SYNTHETIC_MAP.thrust_for(0.75, 15.0) == pytest.approx((3.0 + 1.6) / 2)


@pytest.mark.parametrize(
    ("thrust", "v", "expected"),
    [
        (-5.0, 10.0, 0.0),  # below the least thrust: its throttle
        (50.0, 10.0, 1.0),  # above full thrust: full throttle
        (-5.0, 20.0, 0.25),  # windmilling: most braking at part throttle, not at zero
        (-0.3, 20.0, 0.375),  # on the rising branch above the braking minimum
        (1.5, 5.0, 0.5),  # airspeed below the table: first row
        (1.6, 30.0, 0.75),  # above: last row
        (float("nan"), 10.0, 0.0),
    ],
)
def test_throttle_map_clamps(thrust: float, v: float, expected: float) -> None:
    assert SYNTHETIC_MAP.throttle_for(thrust, v) == pytest.approx(expected)


def _reference_throttle_for(table: ThrottleMap, thrust_n: float, airspeed_m_s: float) -> float:
    """The inverse as the interpreter computed it before the lookup was compiled: each
    row's inverse unpadded, cells found with Python's bisect."""

    def interp(x: float, xs: list[float], ys: list[float]) -> float:
        if not x > xs[0]:
            return ys[0]
        if x >= xs[-1]:
            return ys[bisect.bisect_left(xs, xs[-1])]
        j = bisect.bisect_right(xs, x)
        return ys[j - 1] + (x - xs[j - 1]) / (xs[j] - xs[j - 1]) * (ys[j] - ys[j - 1])

    def row_inverse(row: tuple[float, ...]) -> tuple[list[float], list[float]]:
        k = min(range(len(row)), key=row.__getitem__)
        thrust: list[float] = []
        for t in row[k:]:
            thrust.append(t if not thrust or t > thrust[-1] else thrust[-1])
        if len(thrust) < 2:
            return [thrust[0], thrust[0]], [table.throttles[-1], table.throttles[-1]]
        return thrust, list(table.throttles[k:])

    v = table.airspeeds_m_s
    x = min(max(airspeed_m_s, v[0]), v[-1]) if math.isfinite(airspeed_m_s) else v[0]
    i = min(max(bisect.bisect_right(v, x) - 1, 0), len(v) - 2)
    w = (x - v[i]) / (v[i + 1] - v[i])
    a = interp(thrust_n, *row_inverse(table.thrust_n[i]))
    b = interp(thrust_n, *row_inverse(table.thrust_n[i + 1]))
    return a + w * (b - a)


def test_throttle_map_inverse_is_the_bisect_lookup_to_the_bit() -> None:
    """The compiled lookup on padded rows finds the cells Python's bisect found: flat
    stretches, a row that never rises, grid points, ends and NaN included."""
    tables = [
        SYNTHETIC_MAP,
        ThrottleMap(
            airspeeds_m_s=(5.0, 10.0, 30.0),
            throttles=(0.0, 0.5, 1.0),
            thrust_n=((3.0, 2.0, 1.0), (0.0, 1.0, 1.0), (-1.0, -1.0, -1.0)),
        ),
    ]
    rng = random.Random(3)
    for table in tables:
        on_grid = [t for row in table.thrust_n for t in row]
        for _ in range(3000):
            thrust = rng.choice(on_grid) if rng.random() < 0.3 else rng.uniform(-3.0, 7.0)
            v = rng.choice(table.airspeeds_m_s) if rng.random() < 0.3 else rng.uniform(0.0, 35.0)
            want = _reference_throttle_for(table, thrust, v)
            assert table.throttle_for(thrust, v) == want, (thrust, v)
        for thrust, v in ((math.nan, 10.0), (1.0, math.nan), (math.inf, 12.0), (-math.inf, 12.0)):
            assert math.isclose(
                table.throttle_for(thrust, v), _reference_throttle_for(table, thrust, v)
            )


@pytest.mark.parametrize(
    "kw",
    [
        {"airspeeds_m_s": (10.0,), "thrust_n": ((0.0, 1.0),)},
        {"airspeeds_m_s": (20.0, 10.0)},
        {"throttles": (1.0, 0.0)},
        {"thrust_n": ((0.0, 1.0), (0.0, 1.0, 2.0))},
        {"thrust_n": ((0.0, float("inf")), (0.0, 1.0))},
    ],
)
def test_throttle_map_rejects_bad_tables(kw: dict) -> None:
    base = dict(airspeeds_m_s=(10.0, 20.0), throttles=(0.0, 1.0), thrust_n=((0.0, 1.0), (0.0, 1.0)))
    base.update(kw)
    with pytest.raises(ValueError):
        ThrottleMap(**base)


def test_update_throttle_follows_thrust_and_airspeed() -> None:
    loop = _loop()
    assert _update(loop, thrust_cmd_n=3.0, airspeed_m_s=10.0).throttle == pytest.approx(0.75)
    # Same thrust, faster: more throttle (thrust falls with advance ratio).
    assert _update(loop, thrust_cmd_n=3.0, airspeed_m_s=20.0).throttle > 0.75
