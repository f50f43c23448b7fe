"""How `gcs plan`, `gcs fly` and `gcs export` read their MISSION argument: a file or a
bundled example's name, items not flown warned about (or refused with ``--strict``)."""

from __future__ import annotations

import argparse
import dataclasses
import logging

from gcs.cli import UsageError
from gcs.core.resources import resolve_mission
from gcs.mission import Mission, MissionError, load_mission, validate_read

_log = logging.getLogger("gcs.cli")


def add_mission_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "mission",
        help="a .plan, .waypoints or project JSON mission file, or the name of a bundled "
        "example (`gcs examples` lists them)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="refuse a file with items this planner does not fly (take-off, land, RTL, "
        "speed changes, ...) instead of skipping them with a warning",
    )
    p.add_argument(
        "--plan-wind",
        type=float,
        metavar="M/S",
        help="plan the turns for this much steady wind (the mission's plan_wind_m_s): the "
        "bank limit then holds downwind, at cruise + wind over the ground, and a loiter "
        "too tight for it is refused with the radius that flies",
    )


def read_mission(args: argparse.Namespace, command: str) -> Mission:
    """The mission of ``args.mission``; UsageError (exit 2) for what cannot be flown."""
    try:
        mission = load_mission(resolve_mission(args.mission))
        plan_wind_m_s = getattr(args, "plan_wind", None)
        if plan_wind_m_s is not None:
            s = mission.settings
            windy = dataclasses.replace(s, plan_wind_m_s=plan_wind_m_s)
            if s.kappa_max == s.fitted_kappa_max():
                # The file's bound is the one fitted to its speeds (or none was named):
                # fitted again to the wind, as it would be had the file named the wind.
                windy = dataclasses.replace(windy, kappa_max=windy.fitted_kappa_max())
            mission = validate_read(dataclasses.replace(mission, settings=windy))
    except (MissionError, FileNotFoundError) as exc:
        raise UsageError(f"gcs {command}: {exc}") from None
    warnings = mission.kept.warnings()
    if warnings and getattr(args, "strict", False):
        raise UsageError(
            f"gcs {command}: --strict: {len(warnings)} item(s) not flown: " + "; ".join(warnings)
        )
    for line in warnings:
        _log.warning("%s", line)
    return mission
