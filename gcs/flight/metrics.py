"""Flight figures as the paper reports them (Sec. V): RMSE, roll range, solve times."""

from __future__ import annotations

import math
from collections.abc import Sequence
from math import hypot, sqrt

import numpy as np

from gcs.core.reference import ReferenceSample
from gcs.core.vehicle import AttitudeCommand, VehicleState
from gcs.planner.join import JOIN_LEG
from gcs.planner.pieces import LegPiece, horizontal_curvature
from gcs.planner.plan import MissionPlan
from gcs.planner.reference import Scheduled
from gcs.planner.replanner import ReplanDiagnostics


class FlightMetrics:
    """Accumulates per tick; :meth:`report` gives the `gcs fly --report` object."""

    def __init__(self, plan: MissionPlan) -> None:
        s = plan.mission.settings
        self.kappa_max = s.kappa_max
        self.speed_m_s = s.cruise_airspeed_m_s
        self.easement_m = plan.solver.easement_m
        self.items_enu_m = plan.items_enu_m
        self.n = 0
        self.sq_pos = 0.0
        self.sq_vel = 0.0
        self.sq_pos_clock = 0.0
        self.n_clock = 0
        self.join_s = 0.0
        self._eased_piece: LegPiece | None = None
        self._eased: tuple[bool, bool] = (False, False)
        self.roll_min = math.inf
        self.roll_max = -math.inf
        # Ticks banked past the mission's bank limit: what a turn planned too tight for
        # the wind (or gusts) costs, which the roll range's one extreme does not tell.
        self.bank_limit_rad = math.radians(s.bank_limit_deg)
        self.n_over_bank = 0
        self.airspeed_min = math.inf
        self.kappa_interior = 0.0
        self.kappa_all = 0.0
        self.thrust_sq = 0.0
        self.thrust_sum = 0.0
        self.replan_ms: list[float] = []
        self.replan_actions: dict[str, int] = {}
        self.replan_kappa: list[tuple[float, int, float, float]] = []  # t, leg, max|k|, viol
        self.series: dict[str, list[float]] = {
            k: []
            for k in (
                "t", "ex", "ey", "ez", "roll_cmd", "roll", "pitch_cmd", "pitch",
                "airspeed", "thrust", "x", "y", "z", "rx", "ry", "rz",
            )
        }  # fmt: skip
        self._decimate = 5  # keep 20 Hz series for the plots

    def add(
        self,
        t: float,
        t_ref: float,
        state: VehicleState,
        cmd: AttitudeCommand,
        ref: ReferenceSample,
        v_ref_enu_m_s: Sequence[float],
        entry: Scheduled,
        clock_p_enu_m: np.ndarray | None,
    ) -> float:
        """One tick: ``ref`` is the reference point flown, ``clock_p_enu_m`` the
        timetable's point (None: not on this tick). Returns the tracking error
        ``|x - x_r|`` (m), which the flight's judge reads.

        They differ in path mode, where the aircraft keeps its airspeed and the point
        ``x_r(s(t))`` moves with it at ``v_ref = x_s s_dot``; the timetable ``x_r(t)`` is
        reported beside. In time mode ``clock_p_enu_m`` is ``ref.p_enu_m`` itself.
        """
        # Plain floats: numpy's per-call overhead on 3-vectors was most of this at 100 Hz.
        x, y, z = state.p_enu_m.tolist()
        p_ref = ref.p_enu_m
        rx, ry, rz = p_ref.tolist()
        ex, ey, ez = x - rx, y - ry, z - rz
        # math.dist of the two points is hypot of these differences, to the last bit.
        error_m = hypot(ex, ey, ez)
        info = entry.info
        if info.leg == JOIN_LEG:  # getting onto the mission is not tracking it
            self.join_s = t
            return error_m
        vx, vy, vz = state.v_enu_m_s.tolist()
        wx, wy, wz = v_ref_enu_m_s
        dvx, dvy, dvz = vx - wx, vy - wy, vz - wz
        self.n += 1
        self.sq_pos += ex * ex + ey * ey + ez * ez
        self.sq_vel += dvx * dvx + dvy * dvy + dvz * dvz
        if clock_p_enu_m is not None:
            if clock_p_enu_m is p_ref:  # time mode: the point flown is the timetable's
                cx, cy, cz = ex, ey, ez
            else:
                cx, cy, cz = clock_p_enu_m.tolist()
                cx, cy, cz = x - cx, y - cy, z - cz
            self.n_clock += 1
            self.sq_pos_clock += cx * cx + cy * cy + cz * cz
        roll = state.roll_rad
        if roll < self.roll_min:
            self.roll_min = roll
        if roll > self.roll_max:
            self.roll_max = roll
        if roll > self.bank_limit_rad or roll < -self.bank_limit_rad:
            self.n_over_bank += 1
        if state.airspeed_m_s < self.airspeed_min:
            self.airspeed_min = state.airspeed_m_s
        thrust = cmd.thrust_n
        self.thrust_sum += thrust
        self.thrust_sq += thrust * thrust
        if info.kind == "bernstein" and isinstance(entry.piece, LegPiece):
            # horizontal_curvature of the one sample, in floats (1/m, CCW positive).
            hx, hy, _ = ref.v_enu_m_s.tolist()
            gx, gy, _ = ref.a_enu_m_s2.tolist()
            s2 = hx * hx + hy * hy
            if s2 < 1e-12:
                s2 = 1e-12
            kappa = abs((hx * gy - hy * gx) / (s2 * sqrt(s2)))
            # As max(kept, kappa): the new value only where it compares above (NaN never);
            # whether the leg's ends are eased matters only then.
            if kappa > self.kappa_all:
                self.kappa_all = kappa
            if kappa > self.kappa_interior and not self._in_easement(t_ref, entry):
                self.kappa_interior = kappa
        if self.n % self._decimate == 1:
            sr = self.series
            sr["t"].append(float(t))
            sr["ex"].append(float(ex))
            sr["ey"].append(float(ey))
            sr["ez"].append(float(ez))
            sr["roll_cmd"].append(float(cmd.roll_rad))
            sr["roll"].append(float(roll))
            sr["pitch_cmd"].append(float(cmd.pitch_rad))
            sr["pitch"].append(float(state.pitch_rad))
            sr["airspeed"].append(float(state.airspeed_m_s))
            sr["thrust"].append(float(thrust))
            sr["x"].append(float(x))
            sr["y"].append(float(y))
            sr["z"].append(float(z))
            sr["rx"].append(float(rx))
            sr["ry"].append(float(ry))
            sr["rz"].append(float(rz))
        return error_m

    def _in_easement(self, t: float, entry: Scheduled) -> bool:
        """Within the join where the leg must match a loiter tighter than kappa_max."""
        piece: LegPiece = entry.piece  # type: ignore[assignment]
        if self._eased_piece is not piece:  # once per piece, not at every tick
            start, end = (
                abs(float(horizontal_curvature(st.v_enu_m_s, st.a_enu_m_s2))) * 1.02
                > self.kappa_max
                for st in (piece.start, piece.end)
            )
            self._eased = (start, end)
            self._eased_piece = piece
        eased_start, eased_end = self._eased
        if not (eased_start or eased_end):  # most legs: neither end is eased
            return False
        tau = t - entry.t0_s
        return (eased_start and tau * self.speed_m_s < self.easement_m) or (
            eased_end and (piece.duration_s - tau) * self.speed_m_s < self.easement_m
        )

    def add_replan(self, d: ReplanDiagnostics, wall_ms: float) -> None:
        self.replan_actions[d.action] = self.replan_actions.get(d.action, 0) + 1
        if d.action in ("replanned", "kept", "loiter"):
            self.replan_ms.append(wall_ms)
        if d.action == "replanned":
            self.replan_kappa.append((d.t_s, d.leg, d.max_abs_kappa, d.worst_violation))

    def report(self, **extra: object) -> dict:
        """The flight's figures; one the flight did not produce (no tick flown, no replan
        timed) is None, never a made-up 0."""
        n = max(self.n, 1)
        flew = self.n > 0
        ms = np.array(self.replan_ms) if self.replan_ms else None
        mean_thrust = self.thrust_sum / n
        wall = float(extra.pop("wall_s", 0.0))  # type: ignore[arg-type]
        t_end = float(extra.pop("t_end_s", 0.0))  # type: ignore[arg-type]

        def if_flown(value: float) -> float | None:
            return value if flew else None

        return {
            "rmse_pos_m": if_flown(math.sqrt(self.sq_pos / n)),
            "rmse_vel_m_s": if_flown(math.sqrt(self.sq_vel / n)),
            "rmse_pos_timetable_m": (
                math.sqrt(self.sq_pos_clock / self.n_clock) if self.n_clock else None
            ),
            "roll_min_rad": if_flown(self.roll_min),
            "roll_max_rad": if_flown(self.roll_max),
            "over_bank_fraction": if_flown(self.n_over_bank / n),
            "airspeed_min_m_s": if_flown(self.airspeed_min),
            "max_abs_kappa_ref": if_flown(self.kappa_interior),
            "max_abs_kappa_ref_with_joins": if_flown(self.kappa_all),
            "kappa_max": self.kappa_max,
            "thrust_mean_n": if_flown(mean_thrust),
            "thrust_std_n": if_flown(math.sqrt(max(self.thrust_sq / n - mean_thrust**2, 0.0))),
            "t_opt_mean_ms": float(ms.mean()) if ms is not None else None,
            "t_opt_p95_ms": float(np.percentile(ms, 95)) if ms is not None else None,
            "replans": dict(self.replan_actions),
            "flight_time_s": t_end,
            "join_s": self.join_s,
            "wall_time_s": wall,
            "realtime_factor": t_end / wall if wall > 0 else 0.0,
            **extra,
        }
