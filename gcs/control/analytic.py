"""Analytic reference trajectories: circles, climbing turns and an S-curve.

They implement :class:`gcs.core.reference.Reference` exactly (closed-form derivatives up
to jerk), so controller tests and benchmarks do not depend on the planner's numerics.
The planner's loiters and Bernstein legs are the production references.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.core.reference import ReferenceSample


def _stack(*cols: np.ndarray | float) -> np.ndarray:
    arrs = np.broadcast_arrays(*[np.asarray(c, dtype=float) for c in cols])
    return np.stack(arrs, axis=-1)


@dataclass(frozen=True)
class CircleReference:
    """A constant-speed circle, optionally climbing (a helix), arc-length parameterised.

    ``speed_m_s`` is the speed along the 3D path; ``climb_rate_m_s`` its vertical part.
    ``clockwise`` is as seen from above. ``phase_rad`` is the angle (from east,
    anticlockwise) of the aircraft seen from the centre at ``t_s = 0``.
    """

    center_enu_m: tuple[float, float, float] = (0.0, 0.0, 100.0)
    radius_m: float = 45.0
    speed: float = 14.0
    clockwise: bool = False
    phase_rad: float = 0.0
    climb_rate_m_s: float = 0.0

    @property
    def speed_m_s(self) -> float:
        return self.speed

    @property
    def omega_rad_s(self) -> float:
        """Signed angular rate about the centre (positive anticlockwise)."""
        vh = math.sqrt(max(self.speed**2 - self.climb_rate_m_s**2, 0.0))
        return (-1.0 if self.clockwise else 1.0) * vh / self.radius_m

    def sample(self, t_s: float | np.ndarray) -> ReferenceSample:
        w = self.omega_rad_s
        r = self.radius_m
        cx, cy, cz = self.center_enu_m
        vz = self.climb_rate_m_s
        if isinstance(t_s, float | int):
            # One time (the controller's call): plain floats are several times faster.
            th = self.phase_rad + w * t_s
            c, s = math.cos(th), math.sin(th)
            return ReferenceSample(
                t_s=t_s,
                p_enu_m=np.array((cx + r * c, cy + r * s, cz + vz * t_s)),
                v_enu_m_s=np.array((-r * w * s, r * w * c, vz)),
                a_enu_m_s2=np.array((-r * w * w * c, -r * w * w * s, 0.0)),
                j_enu_m_s3=np.array((r * w**3 * s, -r * w**3 * c, 0.0)),
            )
        t = np.asarray(t_s, dtype=float)
        theta = self.phase_rad + w * t
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        zero = np.zeros_like(t)
        return ReferenceSample(
            t_s=t_s,
            p_enu_m=_stack(cx + r * cos_t, cy + r * sin_t, cz + vz * t),
            v_enu_m_s=_stack(-r * w * sin_t, r * w * cos_t, vz + zero),
            a_enu_m_s2=_stack(-r * w * w * cos_t, -r * w * w * sin_t, zero),
            j_enu_m_s3=_stack(r * w**3 * sin_t, -r * w**3 * cos_t, zero),
        )


@dataclass(frozen=True)
class FigureEightReference:
    """A climbing and descending figure-eight whose speed varies (not arc-length).

    ``x = A sin(w t)``, ``y = B/2 sin(2 w t)``, ``z = z0 + C sin(w t)`` about a centre;
    used for the time-parameterised flatness round trip, where ``a_vx_dot != 0``.
    ``speed_m_s`` reports the mean speed only.
    """

    center_enu_m: tuple[float, float, float] = (0.0, 0.0, 100.0)
    a_m: float = 150.0
    b_m: float = 100.0
    c_m: float = 10.0
    omega_rad_s: float = 0.1

    @property
    def speed_m_s(self) -> float:
        ts = np.linspace(0.0, 2.0 * math.pi / self.omega_rad_s, 721)
        return float(np.mean(np.linalg.norm(self.sample(ts).v_enu_m_s, axis=-1)))

    def sample(self, t_s: float | np.ndarray) -> ReferenceSample:
        t = np.asarray(t_s, dtype=float)
        w = self.omega_rad_s
        A, B, C = self.a_m, self.b_m, self.c_m
        s1, c1 = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(2 * w * t), np.cos(2 * w * t)
        cx, cy, cz = self.center_enu_m
        return ReferenceSample(
            t_s=t_s,
            p_enu_m=_stack(cx + A * s1, cy + 0.5 * B * s2, cz + C * s1),
            v_enu_m_s=_stack(A * w * c1, B * w * c2, C * w * c1),
            a_enu_m_s2=_stack(-A * w**2 * s1, -2 * B * w**2 * s2, -C * w**2 * s1),
            j_enu_m_s3=_stack(-A * w**3 * c1, -4 * B * w**3 * c2, -C * w**3 * c1),
        )


@dataclass(frozen=True)
class SCurveReference:
    """Straight, an S (left then right, or the reverse), straight: level, constant speed.

    The curvature over the S is ``kappa(u) = k sin(2 pi u) sin(pi u)^2`` for
    ``u = (s - lead_in) / length`` in [0, 1]: zero with zero slope at both ends (so the
    jerk is continuous), peak ``kappa_peak_per_m``, and a zero integral (the heading comes
    back). Heading and derivatives are closed form; the position is integrated once at
    construction (4-point Gauss per metre) and interpolated with cubic Hermite splines
    through the exact tangents (error far below a micrometre).
    """

    start_enu_m: tuple[float, float, float] = (0.0, 0.0, 100.0)
    course_rad: float = 0.0
    speed: float = 14.0
    lead_in_m: float = 100.0
    length_m: float = 300.0
    kappa_peak_per_m: float = 0.02
    _grid: np.ndarray = field(init=False, repr=False, compare=False)

    # max of sin(2 pi u) sin(pi u)^2 on [0, 1], at u = 1/3
    _SHAPE_PEAK = math.sin(2 * math.pi / 3) * math.sin(math.pi / 3) ** 2

    def __post_init__(self) -> None:
        n = max(math.ceil(self.length_m), 1)
        edges = np.linspace(0.0, self.length_m, n + 1)
        xg, wg = np.polynomial.legendre.leggauss(4)
        h = np.diff(edges)
        mids = 0.5 * (edges[:-1] + edges[1:])
        nodes = mids[:, None] + 0.5 * h[:, None] * xg[None, :]
        psi = self._psi_local(nodes)
        inc = 0.5 * h[:, None] * wg[None, :]
        dx = np.sum(inc * np.cos(psi), axis=1)
        dy = np.sum(inc * np.sin(psi), axis=1)
        grid = np.zeros((n + 1, 3))
        grid[:, 0] = edges
        grid[1:, 1] = np.cumsum(dx)
        grid[1:, 2] = np.cumsum(dy)
        object.__setattr__(self, "_grid", grid)

    @property
    def speed_m_s(self) -> float:
        return self.speed

    @property
    def _k(self) -> float:
        return self.kappa_peak_per_m / self._SHAPE_PEAK

    @property
    def _psi0(self) -> float:
        """Initial direction as a math angle in the EN plane (from east, anticlockwise)."""
        return math.pi / 2 - self.course_rad

    def _psi_local(self, sl: np.ndarray) -> np.ndarray:
        """Heading change along the S at local arc length ``sl`` in [0, length]."""
        L = self.length_m
        u = np.clip(sl / L, 0.0, 1.0)
        return (
            L
            * self._k
            * (
                (1 - np.cos(2 * np.pi * u)) / (4 * np.pi)
                - (1 - np.cos(4 * np.pi * u)) / (16 * np.pi)
            )
        )

    def _kappa_local(self, sl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        L = self.length_m
        u = sl / L
        inside = (u >= 0.0) & (u <= 1.0)
        tp = 2 * np.pi * u
        k = self._k * (0.5 * np.sin(tp) - 0.25 * np.sin(2 * tp))
        dk = self._k * (2 * np.pi / L) * (0.5 * np.cos(tp) - 0.5 * np.cos(2 * tp))
        return np.where(inside, k, 0.0), np.where(inside, dk, 0.0)

    def _local_position(self, sl: np.ndarray) -> np.ndarray:
        """Position in the S's own frame (x along the initial direction), (..., 2)."""
        g = self._grid
        L = self.length_m
        before = sl < 0.0
        after = sl > L
        sc = np.clip(sl, 0.0, L)
        i = np.clip(np.searchsorted(g[:, 0], sc, side="right") - 1, 0, len(g) - 2)
        s0, s1 = g[i, 0], g[i + 1, 0]
        h = s1 - s0
        tau = (sc - s0) / h
        p0 = g[i, 1:]
        p1 = g[i + 1, 1:]
        psi0 = self._psi_local(s0)
        psi1 = self._psi_local(s1)
        m0 = np.stack([np.cos(psi0), np.sin(psi0)], axis=-1) * h[..., None]
        m1 = np.stack([np.cos(psi1), np.sin(psi1)], axis=-1) * h[..., None]
        t = tau[..., None]
        h00 = 2 * t**3 - 3 * t**2 + 1
        h10 = t**3 - 2 * t**2 + t
        h01 = -2 * t**3 + 3 * t**2
        h11 = t**3 - t**2
        p = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
        # Straight extensions: before the S along the initial direction, after it along the
        # final one (which equals the initial one, the S has zero net turn).
        end = g[-1, 1:]
        p = np.where(before[..., None], np.stack([sl, np.zeros_like(sl)], axis=-1), p)
        p = np.where(after[..., None], end + np.stack([sl - L, np.zeros_like(sl)], axis=-1), p)
        return p

    def sample(self, t_s: float | np.ndarray) -> ReferenceSample:
        t = np.asarray(t_s, dtype=float)
        V = self.speed
        sl = V * t - self.lead_in_m
        psi = self._psi0 + self._psi_local(sl)
        k, dk = self._kappa_local(sl)
        c0, s0 = math.cos(self._psi0), math.sin(self._psi0)
        q = self._local_position(sl)
        qx, qy = q[..., 0], q[..., 1]
        # the local frame's x axis is the initial direction; lead-in shifts the origin back
        px = self.start_enu_m[0] + (qx + self.lead_in_m) * c0 - qy * s0
        py = self.start_enu_m[1] + (qx + self.lead_in_m) * s0 + qy * c0
        pz = self.start_enu_m[2] + np.zeros_like(t)
        tx, ty = np.cos(psi), np.sin(psi)
        nx, ny = -ty, tx
        zero = np.zeros_like(t)
        return ReferenceSample(
            t_s=t_s,
            p_enu_m=_stack(px, py, pz),
            v_enu_m_s=_stack(V * tx, V * ty, zero),
            a_enu_m_s2=_stack(V * V * k * nx, V * V * k * ny, zero),
            j_enu_m_s3=_stack(V**3 * (dk * nx - k * k * tx), V**3 * (dk * ny - k * k * ty), zero),
        )
