"""A campaign's pictures: RMSE and crash/loss rate on polar grids of wind direction and speed.

One figure per measure, one polar panel per turbulence level; the angle is the direction
the wind blows FROM (north up, clockwise, as a wind rose), the radius its speed. A cell is
the mean over the seeds flown in it: the position RMSE of the flights that completed
(grey where none did), the share of flights that crashed, lost control, diverged or
lost the vehicle (``loss.png``), and the share that did not complete for any reason,
errors included (``failed.png``). Calm air (0 m/s) has no direction and fills the
centre. A campaign of several missions, aircraft, field altitudes or controller forms
gets these figures for each, and ``worst.md`` lists the worst flights with the
`gcs fly` command of each.
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gcs.flight import Outcome

from .grid import FlightSpec
from .summary import LOSS_STATUSES, worst_cases

__all__ = ["worst_table", "write_campaign_plots"]

_GROUP_AXES = ("mission", "aircraft", "field_alt_m", "controller")
#: The rates drawn besides the RMSE, by file name: crashes and losses, and every flight
#: that did not complete (errors too: a flight that could not start is no crash, but it
#: is not a flight flown either).
_RATES = {
    "loss": "share lost: crashed, lost control, diverged or vehicle lost",
    "failed": "share not completed (any status but completed)",
}


def _edges(values: np.ndarray, lo: float | None = None) -> np.ndarray:
    if values.size == 1:
        half = max(abs(values[0]) * 0.25, 1.0)
        edges = np.array([values[0] - half, values[0] + half])
    else:
        mid = (values[1:] + values[:-1]) / 2
        edges = np.concatenate(
            [[values[0] - (mid[0] - values[0])], mid, [values[-1] + (values[-1] - mid[-1])]]
        )
    if lo is not None:
        edges = np.maximum(edges, lo)
    return edges


def _theta_edges(directions_deg: np.ndarray) -> np.ndarray:
    """Edges of the direction cells (radians), halfway between neighbours around the circle."""
    if directions_deg.size == 1:
        return np.radians([directions_deg[0] - 180.0, directions_deg[0] + 180.0])
    d = np.sort(directions_deg)
    nxt = np.append(d[1:], d[0] + 360.0)
    upper = (d + nxt) / 2
    lower = np.append(upper[-1] - 360.0, upper[:-1])
    return np.radians(np.append(lower, upper[-1]))


def _cells(
    rows: list[dict[str, Any]], value: str
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], float]:
    """Per turbulence level: (direction edges, speed edges, cell values [speed, dir])."""
    directions = np.array(
        sorted({float(r["wind_from_deg"]) for r in rows if float(r["wind_speed_m_s"]) > 0}) or [0.0]
    )
    speeds = np.array(sorted({float(r["wind_speed_m_s"]) for r in rows}))
    out = {}
    vmax = 0.0
    for turbulence in _levels(rows):
        sums: dict[tuple[int, int], list[float]] = defaultdict(list)
        for r in rows:
            if r["turbulence"] != turbulence:
                continue
            si = int(np.searchsorted(speeds, float(r["wind_speed_m_s"])))
            if r["status"] == Outcome.REFUSED.value:
                x = math.nan  # never in the air: neither a loss nor a failure
            elif value == "loss":
                x = 1.0 if Outcome(r["status"]) in LOSS_STATUSES else 0.0
            elif value == "failed":
                x = 0.0 if r["status"] == Outcome.COMPLETED.value else 1.0
            elif r["status"] == Outcome.COMPLETED.value and r.get("rmse_pos_m") is not None:
                x = float(r["rmse_pos_m"])
            else:
                x = math.nan
            if float(r["wind_speed_m_s"]) == 0.0:
                targets = range(directions.size)  # calm: every direction at once
            else:
                targets = range(
                    int(np.searchsorted(directions, float(r["wind_from_deg"]))),
                    int(np.searchsorted(directions, float(r["wind_from_deg"]))) + 1,
                )
            for di in targets:
                sums[(si, di)].append(x)
        grid = np.full((speeds.size, directions.size), np.nan)
        for (si, di), xs in sums.items():
            finite = [x for x in xs if math.isfinite(x)]
            grid[si, di] = float(np.mean(finite)) if finite else math.nan
        if np.isfinite(grid).any():
            vmax = max(vmax, float(np.nanmax(grid)))
        out[turbulence] = (_theta_edges(directions), _edges(speeds, lo=0.0), grid)
    return out, vmax


_LEVEL_ORDER = ("none", "light", "moderate", "severe")


def _slices(
    theta: np.ndarray, grid: np.ndarray, per_rad: float = 24.0
) -> tuple[np.ndarray, np.ndarray]:
    edges = [theta[:1]]
    columns = []
    for i in range(theta.size - 1):
        n = max(2, math.ceil((theta[i + 1] - theta[i]) * per_rad))
        edges.append(np.linspace(theta[i], theta[i + 1], n + 1)[1:])
        columns += [i] * n
    return np.concatenate(edges), grid[:, columns]


def _levels(rows: list[dict[str, Any]]) -> list[str]:
    present = {r["turbulence"] for r in rows}
    return [t for t in _LEVEL_ORDER if t in present] + sorted(present - set(_LEVEL_ORDER))


def _polar_figure(rows: list[dict[str, Any]], value: str, title: str, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells, vmax = _cells(rows, value)
    n = len(cells)
    fig, axes = plt.subplots(
        1, n, figsize=(4.8 * n + 1.2, 5.2), subplot_kw={"projection": "polar"}, squeeze=False
    )
    # Room between the discs (one's 90 deg label and the next one's 270 deg overlapped),
    # and above them for the two lines of the figure's title, clear of each disc's own.
    fig.subplots_adjust(wspace=0.45, top=0.75)
    rate = value in _RATES
    cmap = matplotlib.colormaps["Reds" if rate else "viridis"].with_extremes(bad="lightgrey")
    norm = matplotlib.colors.Normalize(0.0, 1.0 if rate else max(vmax, 1e-3))
    mesh = None
    for ax, (turbulence, (theta, radius, grid)) in zip(axes[0], cells.items(), strict=True):
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        # pcolormesh joins a cell's corners with straight lines: each direction cell is
        # cut into thin slices so that it is drawn as the wedge it is.
        fine_theta, fine_grid = _slices(theta, grid)
        mesh = ax.pcolormesh(
            fine_theta, radius, np.ma.masked_invalid(fine_grid), cmap=cmap, norm=norm,
            shading="flat",
        )  # fmt: skip
        ax.set_title(f"turbulence: {turbulence}", pad=14)
        ax.set_rlabel_position(112.5)
        ax.tick_params(axis="y", labelsize=8)
        ax.grid(True, alpha=0.4)
    label = _RATES.get(value, "position RMSE of completed flights (m)")
    if mesh is not None:
        fig.colorbar(mesh, ax=list(axes[0]), label=label, shrink=0.8, pad=0.08)
    fig.suptitle(
        f"{title}\nangle: wind from (deg, north up); radius: wind speed (m/s)", y=0.98, va="top"
    )
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _slug(values: Sequence[object]) -> str:
    text = "_".join(str(v) for v in values if v is not None)
    return re.sub(r"[^A-Za-z0-9.]+", "-", text).strip("-") or "all"


def write_campaign_plots(
    specs: Sequence[FlightSpec],
    rows: dict[str, dict[str, Any]],
    out_dir: Path,
) -> list[Path]:
    """The polar figures (PNG) and ``worst.md`` of a campaign, in ``out_dir``."""
    flown = [rows[s.flight_id] for s in specs if s.flight_id in rows]
    groups: dict[tuple[object, ...], list[dict[str, Any]]] = defaultdict(list)
    for r in flown:
        groups[tuple(r[a] for a in _GROUP_AXES)].append(r)
    paths: list[Path] = []
    several = len(groups) > 1
    for key, members in groups.items():
        if all(m["status"] == Outcome.REFUSED.value for m in members):
            continue  # nothing of it flew: the summary lists its refusal
        suffix = f"_{_slug(key)}" if several else ""
        what = ", ".join(f"{a} {v}" for a, v in zip(_GROUP_AXES, key, strict=True) if v is not None)
        n = len(members)
        paths.append(
            _polar_figure(members, "rmse", f"{what} ({n} flights)", out_dir / f"rmse{suffix}.png")
        )
        for value in _RATES:
            paths.append(
                _polar_figure(
                    members, value, f"{what} ({n} flights)", out_dir / f"{value}{suffix}.png"
                )
            )
    worst = out_dir / "worst.md"
    worst.write_text(worst_table(worst_cases(specs, rows, n=10)))
    paths.append(worst)
    return paths


def worst_table(cases: list[dict[str, Any]]) -> str:
    """The worst flights as a Markdown table, each with the command that flies it again."""
    lines = [
        "| # | status | RMSE (m) | wind (m/s @ from deg) | turbulence | seed | controller "
        "| aircraft | field (m) | reason | reproduce |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, c in enumerate(cases, 1):
        rmse = c.get("rmse_pos_m")
        rmse_text = f"{rmse:.2f}" if isinstance(rmse, float) and math.isfinite(rmse) else "-"
        reason = str(c.get("reason") or "").replace("|", "/")
        field = "mission's" if c.get("field_alt_m") is None else f"{c['field_alt_m']:g}"
        lines.append(
            f"| {i} | {c['status']} | {rmse_text} | {c['wind_speed_m_s']:g} @ "
            f"{c['wind_from_deg']:g} | {c['turbulence']} | {c['seed']} | {c['controller']} "
            f"| {c['aircraft']} | {field} | {reason[:120]} | `{c['fly_command']}` |"
        )
    return "\n".join(lines) + "\n"
