"""Compiled kernels (gcs.core.jit) give their Python source's results to the last bit,
and the one-point lookup numpy's.

Each kernel is called compiled and as the Python function it was compiled from
(``py_func``), on the same inputs, finite and not: the flights pinned in
tests/test_flight_pinned.py were flown by the interpreted controller, and a difference of
1e-12 in one step changes a seeded flight in turbulence.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.aircraft.aero import AircraftParams
from gcs.control import step
from gcs.control.controller import ControllerParams, FlatnessController
from gcs.core.resources import resolve_mission
from gcs.mission import load_mission
from gcs.planner import onepoint
from gcs.planner.pieces import _BINOMIALS, LegPiece
from gcs.planner.plan import plan_mission


def _flat(values: Any) -> list[float]:
    if isinstance(values, tuple):
        return [x for v in values for x in _flat(v)]
    return [float(values)]


def _same(a: Any, b: Any) -> bool:
    """Equal to the bit, NaN where the other is NaN."""
    fa, fb = _flat(a), _flat(b)
    return len(fa) == len(fb) and all(
        (math.isnan(x) and math.isnan(y)) or np.float64(x).tobytes() == np.float64(y).tobytes()
        for x, y in zip(fa, fb, strict=True)
    )


def _packed() -> np.ndarray:
    controller = FlatnessController(ControllerParams())
    controller._pack()
    return controller._packed


PACKED = _packed()
moderate = st.floats(-30.0, 30.0, allow_nan=False)
#: Mostly ordinary figures, now and then one a sensor or a bad plan could hand over.
anything = st.one_of(
    moderate, moderate, moderate, st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e300])
)


@settings(max_examples=300, deadline=None)
@given(
    st.booleans(),
    st.tuples(*[anything] * 6),
    st.tuples(*[moderate] * 10),
    st.tuples(*[moderate] * 6),
)
def test_the_controller_integration_kernel_is_its_python_source(
    path: bool,
    measured: tuple[float, ...],
    states: tuple[float, ...],
    times: tuple[float, ...],
) -> None:
    t_s, t_prev = abs(times[0]), abs(times[1])
    a0, a1, a2, j0, j1, j2, s, sd, sdd, s3 = states
    args = (
        t_s, t_prev, 0.1, path, a0, a1, a2, j0, j1, j2, s, abs(sd) + 1.0, sdd, s3,
        abs(times[2]) + 2.0, 14.0, 0.2, 1.5, 10.0, *measured,
    )  # fmt: skip
    assert _same(step.advance(*args), step.advance.py_func(*args))


@settings(max_examples=300, deadline=None)
@given(
    st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans()),
    st.tuples(*[anything] * 9),
    st.tuples(*[moderate] * 12),
    st.tuples(*[moderate] * 12),
    st.tuples(*[moderate] * 9),
    st.floats(5.0, 40.0),
)
def test_the_controller_tracking_kernel_is_its_python_source(
    flags: tuple[bool, bool, bool, bool],
    measured: tuple[float, ...],
    sample: tuple[float, ...],
    states: tuple[float, ...],
    more: tuple[float, ...],
    speed_m_s: float,
) -> None:
    path, observer, lead, priority = flags
    ap0, ap1, ap2, a0, a1, a2, h0, h1, h2, b0, b1, b2 = states
    s, sd, sdd, rz0, rz1, rz2, alpha, roll, dt = more
    # The last step's r_z: any direction (the flat map normalises and falls back).
    args = (
        PACKED, path, observer, lead, priority, abs(dt) / 100.0, speed_m_s, speed_m_s,
        ap0, ap1, ap2, a0, a1, a2, s, abs(sd) + 3.0, sdd, 2.8, math.radians(45.0), 2.5,
        *measured, h0, h1, h2, b0 / 10.0, b1 / 10.0, b2 / 10.0, *sample,
        rz0, rz1, rz2, alpha / 100.0, roll / 30.0,
    )  # fmt: skip
    # The Python source reads the parameters as Python floats, as the interpreter did.
    assert _same(step.track(*args), step.track.py_func(PACKED.tolist(), *args[1:]))


@settings(max_examples=300, deadline=None)
@given(st.floats(3.0, 100.0), st.floats(-20.0, 20.0), st.floats(-40.0, 0.0))
def test_the_aero_solve_kernel_is_its_python_source(
    airspeed_m_s: float, a_vx_m_s2: float, a_vz_m_s2: float
) -> None:
    ac = AircraftParams()
    q = ac.q_accel_m_s2(airspeed_m_s)
    args = (
        q, ac.CL0, ac.CL_alpha_per_rad, ac.CL_min, ac.CL_max, ac.CD0, ac.induced_drag_factor,
        ac.lift_offset_m_s2, ac.mass_kg, ac.thrust_max_n, ac.alpha_min_rad, ac.alpha_max_rad,
        a_vx_m_s2, a_vz_m_s2, 3,
    )  # fmt: skip
    assert _same(step._thrust_and_alpha(*args), step._thrust_and_alpha.py_func(*args))


def _legs() -> list[Any]:
    legs = []
    for name in ("paper_mission", "survey_loop", "figure_eight"):
        plan = plan_mission(load_mission(resolve_mission(name)))
        legs += [p.piece for p in plan.prefix + plan.cycle if isinstance(p.piece, LegPiece)]
    return legs


def _numpy_derivatives_one(poly: Any, seg: int, u: float) -> list[np.ndarray]:
    """The interpreted lookup the kernel replaced: numpy's products of the Bernstein
    basis at ``u`` with the derivatives' control points."""
    n = poly.degree
    powers = np.arange(n + 1)
    upow = u**powers
    vpow = (1.0 - u) ** powers
    out = []
    for r in range(4):
        m = n - r
        basis = _BINOMIALS[m] * upow[: m + 1] * vpow[m::-1]
        out.append(basis @ poly.dctrl[r][seg])
    return out


def test_a_legs_one_point_lookup_is_numpys_to_the_bit() -> None:
    """The one-point Bernstein sums follow the summation order of numpy's products here;
    if this fails, numpy sums otherwise on this machine and the pinned flights differ."""
    rng = np.random.default_rng(7)
    legs = _legs()
    assert legs
    for leg in legs:
        poly = leg.poly
        for _ in range(200):
            seg = int(rng.integers(poly.n_segments))
            u = float(rng.random())
            ours = poly.derivatives_one(seg, u)
            theirs = _numpy_derivatives_one(poly, seg, u)
            assert all(_same(tuple(a), tuple(b)) for a, b in zip(ours, theirs, strict=True))


def test_a_legs_lookup_kernel_is_its_python_source() -> None:
    for leg in _legs():
        for tau in np.linspace(-1.0, leg.duration_s + 1.0, 301):
            args = (
                leg.poly.kernel_data, leg._table.packed, leg.nodes_per_segment,
                float(leg.speed_m_s), float(tau),
            )  # fmt: skip
            compiled, interpreted = np.empty((4, 3)), np.empty((4, 3))
            onepoint.leg_evaluate(*args, compiled)
            onepoint.leg_evaluate.py_func(*args, interpreted)
            assert _same(tuple(compiled.ravel()), tuple(interpreted.ravel()))
