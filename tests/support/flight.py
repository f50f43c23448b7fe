"""Reading a flight's tick log (docs/flight-log.md) for what a test asserts about it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from gcs.planner.join import JOIN_LEG


def read_ticks(log_path: Path) -> np.ndarray:
    """The tick log as a structured array, one row per control tick, named columns."""
    return np.genfromtxt(log_path, delimiter=",", names=True)


def path_errors_m(ticks: np.ndarray) -> np.ndarray:
    """Distance (m) from the aircraft to the path its reference point traced, at every
    tick on the mission: how far off the path it flew, whether ahead of its reference
    point or behind it (a flight clock that lags the aircraft's moves the point along
    the path, not off it)."""
    on_mission = ticks["leg"] != JOIN_LEG
    p = np.column_stack([ticks[c][on_mission] for c in ("x_m", "y_m", "z_m")])
    r = np.column_stack([ticks[c][on_mission] for c in ("ref_x_m", "ref_y_m", "ref_z_m")])
    distance, _ = cKDTree(r).query(p)
    return np.asarray(distance)


def legs_flown(ticks: np.ndarray) -> set[int]:
    """The mission legs (indices) the reference went through."""
    return {int(leg) for leg in ticks["leg"] if leg >= 0}
