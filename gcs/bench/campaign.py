"""Campaign benchmark: flights per second on 1 and 2 local workers, and the per-core
real-time factor of a headless JSBSim flight.

The same grid twice, into fresh folders: the paper mission on the JSBSim aircraft, one lap
per flight (``--quick``: 30 s), in 1, 2, 3 and 4 m/s of wind from the north, east, south
and west (16 flights), as fast as possible with 10 Hz replanning, first on one worker process, then
on two. ``flights_per_s`` is flights over the campaign's wall time (worker start-up
included, as a user waits for it); ``realtime_factor_per_core`` is simulated seconds over
the flights' own wall time on one worker. Both runs must give the same rows, figure for
figure. The machine's load average is reported beside: other work on the cores shows in
every figure here.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

from gcs.campaign import Campaign, CampaignGrid, LocalExecutor, MissionSource, parse_winds
from gcs.campaign.store import read_results
from gcs.core.resources import resolve_mission
from gcs.mission import load_mission

_WALL_COLUMNS = ("wall_time_s", "realtime_factor")


def _grid(quick: bool) -> CampaignGrid:
    path = resolve_mission("paper_mission")
    return CampaignGrid(
        missions=(MissionSource.of(load_mission(path), "paper_mission"),),
        # 16 flights: each worker's start (about 1.5 s of imports) is then a tenth of
        # its share, as it is in a campaign of hundreds, not a quarter as with 8.
        winds=parse_winds(None, "1:4:1", "0:360:90"),
        laps=None if quick else 1,
        duration_s=30.0 if quick else None,
    )


def _run(grid: CampaignGrid, workers: int, folder: Path) -> dict[str, Any]:
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    result = Campaign(grid, folder, LocalExecutor(workers), plots=False).run()
    wall = time.perf_counter() - t0
    rows = read_results(result.results_path)
    flight_wall = sum(float(r["wall_time_s"]) for r in rows)
    simulated = sum(float(r["flight_time_s"]) for r in rows)
    return {
        "workers": workers,
        "flights": len(rows),
        "wall_s": wall,
        "flights_per_s": len(rows) / wall,
        "realtime_factor_per_core": simulated / flight_wall if flight_wall else 0.0,
        "load_before": load0,
        "load_after": os.getloadavg()[0],
        "statuses": sorted({r["status"] for r in rows}),
        "figures": {
            r["flight_id"]: {k: v for k, v in r.items() if k not in _WALL_COLUMNS} for r in rows
        },
    }


def run(out_dir: Path = Path("out/bench"), quick: bool = False) -> dict[str, Any]:
    grid = _grid(quick)
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        one = _run(grid, 1, Path(tmp) / "one")
        two = _run(grid, 2, Path(tmp) / "two")
    same = one.pop("figures") == two.pop("figures")
    return {
        "machine": f"{platform.machine()} {platform.python_version()}, {os.cpu_count()} cores",
        "rows": [one, two],
        "speedup_2_workers": two["flights_per_s"] / one["flights_per_s"],
        "realtime_factor_per_core": one["realtime_factor_per_core"],
        "same_rows": same,
    }


def format_table(result: dict[str, Any]) -> str:
    lines = [
        f"{'workers':>7} {'flights':>7} {'wall s':>7} {'flights/s':>9} "
        f"{'x real time/core':>16} {'load before/after':>17}"
    ]
    for r in result["rows"]:
        lines.append(
            f"{r['workers']:>7} {r['flights']:>7} {r['wall_s']:>7.1f} {r['flights_per_s']:>9.3f} "
            f"{r['realtime_factor_per_core']:>16.1f} "
            f"{r['load_before']:>8.1f}/{r['load_after']:<8.1f}"
        )
    lines.append(
        f"speed-up with 2 workers: x{result['speedup_2_workers']:.2f}; same rows on both: "
        f"{result['same_rows']}; {result['machine']}"
    )
    return "\n".join(lines) + "\n"
