"""Closed-loop runs of the controller on the point-mass vehicle: tests, tuning, docs.

:func:`fly` flies one reference and returns the logged arrays; :func:`compare_modes`
flies the same cases in time and path mode and summarises them (the table in
``docs/controller.md`` comes from it); :func:`step_time_us` times a controller step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from gcs.planner.sample import Reference
from gcs.vehicle.base import InitialCondition
from gcs.vehicle.pointmass import PointMassParams, PointMassVehicle

from .analytic import CircleReference, SCurveReference
from .controller import ControllerParams, FlatnessController


@dataclass(frozen=True)
class FlightLog:
    """Arrays sampled at every control step (N rows)."""

    t_s: np.ndarray
    p_enu_m: np.ndarray
    v_enu_m_s: np.ndarray
    airspeed_m_s: np.ndarray
    roll_rad: np.ndarray
    thrust_n: np.ndarray
    e_enu_m: np.ndarray
    s_m: np.ndarray
    t_ref_s: np.ndarray
    saturated: np.ndarray


def fly(
    reference: Reference,
    params: ControllerParams | None = None,
    *,
    duration_s: float = 60.0,
    dt_s: float = 0.02,
    wind_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    vehicle_params: PointMassParams | None = None,
    start_offset_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> FlightLog:
    """Fly ``reference`` for ``duration_s`` at a control rate of ``1 / dt_s``.

    The aircraft starts on the reference at ``t = 0`` (plus ``start_offset_enu_m``) with the
    reference's ground velocity, wings level.
    """
    vehicle = PointMassVehicle(vehicle_params, wind_enu_m_s=wind_enu_m_s)
    ctrl = FlatnessController(params)
    r0 = reference.sample(0.0)
    state = vehicle.reset(
        InitialCondition(
            p_enu_m=np.asarray(r0.p_enu_m) + np.asarray(start_offset_enu_m),
            v_enu_m_s=np.asarray(r0.v_enu_m_s),
        )
    )
    ctrl.reset(0.0, state, reference)
    n = round(duration_s / dt_s)
    rows: dict[str, list] = {k: [] for k in FlightLog.__dataclass_fields__}
    for _ in range(n):
        cmd = ctrl.update(state.t_s, state, reference)
        d = ctrl.diagnostics
        assert d is not None
        rows["t_s"].append(state.t_s)
        rows["p_enu_m"].append(state.p_enu_m)
        rows["v_enu_m_s"].append(state.v_enu_m_s)
        rows["airspeed_m_s"].append(state.airspeed_m_s)
        rows["roll_rad"].append(state.roll_rad)
        rows["thrust_n"].append(cmd.thrust_n)
        rows["e_enu_m"].append(d.e_enu_m)
        rows["s_m"].append(d.s_m)
        rows["t_ref_s"].append(d.t_ref_s)
        rows["saturated"].append(d.saturated)
        vehicle.send(cmd)
        state = vehicle.step(dt_s)
    return FlightLog(**{k: np.asarray(v) for k, v in rows.items()})


def path_distance_m(reference: Reference, log: FlightLog, *, window_s: float = 20.0) -> np.ndarray:
    """Distance from each logged position to the reference path (the nearest point).

    The path is sampled every 0.05 s of reference time within ``window_s`` of the
    reference time the controller tracked; refined by projection on the local segment.
    """
    out = np.empty(len(log.t_s))
    offs = np.arange(-window_s, window_s + 1e-9, 0.05)
    for i, (tr, p) in enumerate(zip(log.t_ref_s, log.p_enu_m, strict=True)):
        pts = reference.sample(tr + offs).p_enu_m
        d = np.linalg.norm(pts - p, axis=1)
        k = int(np.argmin(d))
        best = d[k]
        for j in (k - 1, k):
            if 0 <= j < len(pts) - 1:
                a, b = pts[j], pts[j + 1]
                ab = b - a
                u = float(np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0))
                best = min(best, float(np.linalg.norm(a + u * ab - p)))
        out[i] = best
    return out


@dataclass(frozen=True)
class ModeResult:
    """Summary of one closed-loop run (after ``settle_s``)."""

    case: str
    mode: str
    rmse_path_m: float
    max_path_m: float
    rmse_ref_point_m: float
    thrust_std_n: float
    thrust_range_n: tuple[float, float]
    airspeed_range_m_s: tuple[float, float]
    saturated_fraction: float


def summarise(
    case: str, mode: str, reference: Reference, log: FlightLog, settle_s: float = 10.0
) -> ModeResult:
    k = log.t_s >= settle_s
    dist = path_distance_m(reference, log)[k]
    e = np.linalg.norm(log.e_enu_m[k], axis=1)
    th = log.thrust_n[k]
    va = log.airspeed_m_s[k]
    return ModeResult(
        case=case,
        mode=mode,
        rmse_path_m=float(np.sqrt(np.mean(dist**2))),
        max_path_m=float(np.max(dist)),
        rmse_ref_point_m=float(np.sqrt(np.mean(e**2))),
        thrust_std_n=float(np.std(th)),
        thrust_range_n=(float(np.min(th)), float(np.max(th))),
        airspeed_range_m_s=(float(np.min(va)), float(np.max(va))),
        saturated_fraction=float(np.mean(log.saturated[k])),
    )


def standard_cases() -> dict[str, tuple[Reference, dict]]:
    """The cases of the docs' comparison: reference and :func:`fly` keyword arguments."""
    circle = CircleReference(center_enu_m=(0.0, 0.0, 100.0), radius_m=45.0, speed=14.0)
    s_curve = SCurveReference(start_enu_m=(0.0, -50.0, 100.0), course_rad=0.0)
    return {
        "circle r45": (circle, {}),
        "circle r45, wind 3 m/s": (circle, {"wind_enu_m_s": (3.0, 0.0, 0.0)}),
        "S-curve": (s_curve, {"duration_s": 40.0}),
        "S-curve, wind 3 m/s": (s_curve, {"duration_s": 40.0, "wind_enu_m_s": (-2.1, 2.1, 0.0)}),
        "circle, start 20 m behind": (
            circle,
            {"start_offset_enu_m": (14.1, -14.1, 0.0)},
        ),
    }


def compare_modes(
    params: ControllerParams | None = None, settle_s: float = 10.0
) -> list[ModeResult]:
    """Fly :func:`standard_cases` in time and in path mode."""
    base = params if params is not None else ControllerParams()
    out = []
    for case, (ref, kw) in standard_cases().items():
        for mode in ("time", "path"):
            log = fly(ref, replace(base, mode=mode), **kw)
            out.append(summarise(case, mode, ref, log, settle_s))
    return out


def step_time_us(
    params: ControllerParams | None = None, steps: int = 3000, reference: Reference | None = None
) -> float:
    """Median wall time of one ``update`` (including the reference sample), microseconds."""
    ref = reference if reference is not None else CircleReference()
    vehicle = PointMassVehicle()
    r0 = ref.sample(0.0)
    state = vehicle.reset(InitialCondition(np.asarray(r0.p_enu_m), np.asarray(r0.v_enu_m_s)))
    ctrl = FlatnessController(params)
    ctrl.reset(0.0, state, ref)
    times = np.empty(steps)
    for i in range(steps):
        t0 = time.perf_counter()
        cmd = ctrl.update(state.t_s, state, ref)
        times[i] = time.perf_counter() - t0
        vehicle.send(cmd)
        state = vehicle.step(0.02)
    return float(np.median(times) * 1e6)


def format_table(results: list[ModeResult]) -> str:
    """Markdown table of :func:`compare_modes` results."""
    lines = [
        "| case | mode | path RMSE (m) | path max (m) | thrust std (N) | thrust range (N) "
        "| airspeed range (m/s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r.case} | {r.mode} | {r.rmse_path_m:.2f} | {r.max_path_m:.2f} "
            f"| {r.thrust_std_n:.2f} | {r.thrust_range_n[0]:.2f}-{r.thrust_range_n[1]:.2f} "
            f"| {r.airspeed_range_m_s[0]:.1f}-{r.airspeed_range_m_s[1]:.1f} |"
        )
    return "\n".join(lines)
