"""`gcs export MISSION`: the mission, its planned path and flown tracks as GeoJSON or KML.

The planned path is planned here (one lap, as `gcs plan` does); a flown track comes
from a flight log (`gcs fly --log OUT.csv`, or a flight's ``flight.csv`` from the
server), which also holds the reference that flight flew.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from gcs.cli import UsageError
from gcs.cli.missionfile import add_mission_arguments, read_mission
from gcs.cli.outputs import check_outputs, make_parent, mission_input

FORMATS = ("geojson", "kml")

_log = logging.getLogger("gcs.cli")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_mission_arguments(p)
    p.add_argument("--format", choices=FORMATS, default="geojson", help="output format")
    p.add_argument(
        "--no-plan", action="store_true", help="leave out the planned path (no planning)"
    )
    p.add_argument(
        "--track",
        action="append",
        default=[],
        type=Path,
        metavar="LOG.csv",
        help="a flight log whose flown track (and reference) to add; repeatable",
    )
    p.add_argument(
        "-o", "--out", type=Path, default=None, metavar="FILE", help="write here (default: stdout)"
    )


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from gcs.flight.log import metadata_path, read_home, read_paths
    from gcs.mission.export import Path3D, geojson, kml
    from gcs.planner.plan import PlanningError, plan_mission
    from gcs.planner.report import samples_document

    if args.out is not None:
        # Before planning; and never over what is read (`-o m.plan` wrote GeoJSON over it).
        tracks = [("the --track log", log) for log in args.track]
        check_outputs("gcs export", [("-o", args.out)], inputs=mission_input(args.mission) + tracks)
    mission = read_mission(args, "export")
    paths: list[Path3D] = []
    if not args.no_plan:
        try:
            samples = samples_document(plan_mission(mission), dt_s=0.2)
        except PlanningError as exc:
            raise UsageError(f"gcs export: {exc}") from None
        paths.append(Path3D("planned path", "planned", np.asarray(samples["p"], dtype=float)))
    for log in args.track:
        try:
            reference, flown = read_paths(log)
        except (OSError, ValueError) as exc:
            raise UsageError(f"gcs export: --track {log}: not a flight log ({exc})") from None
        # A flight flown from another field or place is drawn where it flew, not moved
        # to the mission's home (it was, at the mission's field altitude).
        try:
            home = read_home(log)
            why = f"no {metadata_path(log).name} beside it" if home is None else ""
        except ValueError as exc:
            home, why = None, str(exc)
        if home is None:
            _log.warning(
                "gcs export: --track %s: no home recorded with the log (%s): drawn from "
                "the mission's home, which is right only if it was flown from there",
                log,
                why,
            )
        paths.append(Path3D(f"{log.stem} reference", "planned", reference, home))
        paths.append(Path3D(f"{log.stem} flown", "flown", flown, home))
    text = (geojson if args.format == "geojson" else kml)(mission, paths)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        make_parent(args.out)
        args.out.write_text(text)
    except OSError as exc:
        raise UsageError(f"gcs export: cannot write {args.out}: {exc.strerror}") from None
    return 0
