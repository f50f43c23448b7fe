"""Campaigns started by a long-running program (the server): each one a `gcs campaign`
process of its own, at low priority, in a folder under one root.

A campaign runs as ``python -m gcs campaign ... --out ROOT/ID/results`` with ``os.nice``
raised before it starts (and its workers lower still), so that the caller's own threads,
a live flight's control loop among them, keep their rate: nothing of the campaign runs in
the caller's process, which reads progress from the campaign's journal. Stopping sends
the process SIGINT: the flights in the air finish, the tables are written, and the
campaign can be resumed. One campaign runs at a time (they would only share the cores).

Each ``ROOT/ID/`` holds ``request.json`` (what was asked), ``mission.json`` (the mission
as flown), ``results/`` (the campaign's folder, see :mod:`gcs.campaign.store`) and
``driver.log`` (the process's stderr: its progress lines and any error).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from gcs.aircraft.airframe import AirframeError, builtin_names, load_airframe
from gcs.flight.outcome import Outcome
from gcs.mission import Mission, dumps_json

from .grid import (
    CAMPAIGN_VEHICLES,
    MAX_FLIGHTS,
    AirframeSource,
    CampaignGrid,
    GridSize,
    MissionSource,
    grid_size,
    parse_winds,
)
from .store import CampaignStore

__all__ = [
    "MAX_FLIGHTS",
    "CampaignBusyError",
    "CampaignOptionError",
    "CampaignOptions",
    "CampaignService",
    "CampaignStatus",
    "nice_command",
]

#: How much lower than the caller a campaign's driver runs (its workers add their own).
DRIVER_NICE = 10

CampaignState = Literal["running", "stopping", "done", "stopped", "failed"]


class CampaignBusyError(RuntimeError):
    """Another campaign is running."""


class CampaignOptionError(ValueError):
    """Options no campaign can fly: ``field`` names the option as the server's request
    spells it (``aircraft``, ``turbulence``, ...; ``body`` for the grid as a whole)."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(reason)
        self.field = field
        self.reason = reason


def nice_command(args: Sequence[str], increment: int = DRIVER_NICE) -> list[str]:
    """``python -m gcs ARGS`` started ``increment`` below this process's priority."""
    boot = (
        "import contextlib, os, sys\n"
        f"with contextlib.suppress(OSError): os.nice({int(increment)})\n"
        "from gcs.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    return [sys.executable, "-c", boot, *args]


@dataclass(frozen=True)
class CampaignOptions:
    """A campaign's axes as the server takes them (each list one axis)."""

    wind_speeds_m_s: tuple[float, ...] = (0.0,)
    wind_from_deg: tuple[float, ...] = (0.0,)
    turbulence: tuple[str, ...] = ("none",)
    seeds: int = 1
    controllers: tuple[str, ...] = ("path",)
    aircraft: tuple[str, ...] = ("bixler3",)
    field_alts_m: tuple[float, ...] = ()
    vehicle: str = "jsbsim"
    laps: int | None = 1
    duration_s: float | None = None
    workers: int = 1

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> CampaignOptions:
        """The options ``dataclasses.asdict`` wrote (lists back to tuples)."""
        values: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in data.items()
        }
        return cls(**values)

    def argv(self) -> list[str]:
        """The `gcs campaign` options of these axes."""
        args = [
            "--wind-speed", ",".join(f"{v:g}" for v in self.wind_speeds_m_s),
            "--wind-from", ",".join(f"{v:g}" for v in self.wind_from_deg),
            "--turbulence", ",".join(self.turbulence),
            "--seeds", str(self.seeds),
            "--controller", ",".join(self.controllers),
            "--aircraft", ",".join(self.aircraft),
            "--vehicle", self.vehicle,
            "--workers", str(self.workers),
        ]  # fmt: skip
        if self.field_alts_m:
            args += ["--field-alt", ",".join(f"{v:g}" for v in self.field_alts_m)]
        if self.duration_s is not None:
            args += ["--duration", f"{self.duration_s:g}"]
        else:
            args += ["--laps", str(self.laps or 1)]
        return args

    def size(self) -> GridSize:
        """How many flights these options give (one mission), from the axes alone."""
        return grid_size(
            aircraft=len(set(self.aircraft)),
            field_alts=len(set(self.field_alts_m)) or 1,
            controllers=len(set(self.controllers)),
            wind_speeds_m_s=self.wind_speeds_m_s,
            wind_from_deg=self.wind_from_deg,
            turbulence=self.turbulence,
            seeds=self.seeds,
        )

    def grid(
        self, mission: Mission, mission_path: str, airframe_dirs: tuple[Path, ...] = ()
    ) -> CampaignGrid:
        """The grid these options give for ``mission`` (ValueError with the reason); an
        aircraft is a built-in or a profile saved in ``airframe_dirs``, by name."""
        if self.vehicle not in CAMPAIGN_VEHICLES:
            raise CampaignOptionError(
                "vehicle", f"vehicle {self.vehicle!r}: a campaign flies a simulator only"
            )
        if self.vehicle == "pointmass" and set(self.turbulence) != {"none"}:
            raise CampaignOptionError(
                "turbulence", "the point-mass vehicle has no turbulence model"
            )
        winds = parse_winds(
            None,
            ",".join(f"{v:g}" for v in self.wind_speeds_m_s),
            ",".join(f"{v:g}" for v in self.wind_from_deg),
        )
        return CampaignGrid(
            missions=(MissionSource.of(mission, mission_path),),
            winds=winds,
            turbulence=self.turbulence,
            seeds=self.seeds,
            aircraft=tuple(self._airframe(a, airframe_dirs) for a in self.aircraft),
            field_alts_m=tuple(self.field_alts_m) or (None,),
            controllers=self.controllers,
            vehicle=self.vehicle,
            laps=(self.laps or 1) if self.duration_s is None else None,
            duration_s=self.duration_s,
        )

    @staticmethod
    def _airframe(name: str, airframe_dirs: tuple[Path, ...]) -> AirframeSource:
        try:
            return AirframeSource.of(load_airframe(name, airframe_dirs), name)
        except AirframeError as exc:
            if exc.key != "name":
                raise CampaignOptionError("aircraft", f"aircraft {name!r}: {exc}") from None
            # Not "name: ...": the profile's key would read as a field of the request.
            # And a campaign is given names only (no TOML paths), found in these places.
            where = ", ".join(builtin_names())
            raise CampaignOptionError(
                "aircraft",
                f"no airframe named {name!r} (built-in: {where}; or a profile saved in "
                "the data directory)",
            ) from None


@dataclass(frozen=True)
class CampaignStatus:
    """One campaign as a caller sees it."""

    id: int
    name: str
    state: CampaignState
    created_at: float
    total: int
    done: int
    by_status: dict[str, int]
    flights_per_s: float
    eta_s: float | None
    error: str
    request: dict[str, Any]
    summary: dict[str, Any] | None = field(default=None, repr=False)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class _Run:
    process: subprocess.Popen[bytes]
    started: float
    done_at_start: int
    stopping: bool = False


class CampaignService:
    """Campaigns in folders under ``root``: start, watch, stop, resume, read results.

    ``data_dir``: the data directory whose saved airframe profiles a campaign may fly by
    name (its ``airframes/``); the processes this starts are given it (``GCS_DATA``), so
    that they, and a flight's `gcs fly` command flown again, find the same profiles.
    """

    def __init__(self, root: Path, data_dir: Path | None = None) -> None:
        self.root = Path(root)
        self.data_dir = Path(data_dir) if data_dir is not None else None
        self._lock = threading.Lock()
        self._runs: dict[int, _Run] = {}

    def child_env(self) -> dict[str, str] | None:
        """The environment of the processes this starts (None: this process's own)."""
        if self.data_dir is None:
            return None
        return {**os.environ, "GCS_DATA": str(self.data_dir)}

    @property
    def airframe_dirs(self) -> tuple[Path, ...]:
        return (self.data_dir / "airframes",) if self.data_dir is not None else ()

    # ------------------------------------------------------------------ paths
    def folder(self, campaign_id: int) -> Path:
        return self.root / str(int(campaign_id))

    def results_dir(self, campaign_id: int) -> Path:
        return self.folder(campaign_id) / "results"

    def store(self, campaign_id: int) -> CampaignStore:
        return CampaignStore(self.results_dir(campaign_id))

    def ids(self) -> list[int]:
        if not self.root.is_dir():
            return []
        return sorted(int(p.name) for p in self.root.iterdir() if p.name.isdigit() and p.is_dir())

    def exists(self, campaign_id: int) -> bool:
        return (self.folder(campaign_id) / "request.json").is_file()

    # ------------------------------------------------------------------ control
    def start(self, mission: Mission, options: CampaignOptions, name: str = "") -> CampaignStatus:
        """Start a campaign of ``mission`` (ValueError for options it cannot fly,
        CampaignBusyError while another runs)."""
        # Counted from the axes before any list is made: short lists can multiply to
        # 10^8 flights, which would fill the memory before a check of the list's length.
        try:
            options.size().check(MAX_FLIGHTS)
        except ValueError as exc:
            raise CampaignOptionError("body", str(exc)) from None
        grid = options.grid(mission, "mission.json", self.airframe_dirs)
        total = len(grid.flights())
        with self._lock:
            self._reap()
            if any(not r.stopping for r in self._runs.values()):
                raise CampaignBusyError("another campaign is running")
            self.root.mkdir(parents=True, exist_ok=True)
            campaign_id = max(self.ids(), default=0) + 1
            folder = self.folder(campaign_id)
            folder.mkdir()
            mission_path = folder / "mission.json"
            mission_path.write_text(dumps_json(mission))
            request = {
                "name": name or mission.name,
                "mission_name": mission.name,
                "created_at": time.time(),
                "total": total,
                "options": dataclasses.asdict(options),
            }
            (folder / "request.json").write_text(json.dumps(request, indent=1) + "\n")
            self._launch(campaign_id, resume=False)
        return self.status(campaign_id)

    def resume(self, campaign_id: int) -> CampaignStatus:
        """Go on with a stopped campaign (KeyError: no such campaign; CampaignBusyError
        while it, or another, is still running or stopping)."""
        if not self.exists(campaign_id):
            raise KeyError(campaign_id)
        with self._lock:
            self._reap()
            run = self._runs.get(campaign_id)
            if run is not None:
                # Refused as a second start is: there is nothing to resume yet. (The
                # status is read after the lock is let go: status() takes it too.)
                if run.stopping:
                    raise CampaignBusyError(
                        f"campaign {campaign_id} is still stopping: resume it once it has stopped"
                    )
                raise CampaignBusyError(f"campaign {campaign_id} is already running")
            if self._runs:
                raise CampaignBusyError("another campaign is running")
            self._launch(campaign_id, resume=self.store(campaign_id).meta_path.exists())
        return self.status(campaign_id)

    def _launch(self, campaign_id: int, resume: bool) -> None:
        folder = self.folder(campaign_id)
        request = json.loads((folder / "request.json").read_text())
        options = CampaignOptions.from_json(request["options"])
        args = ["campaign", str(folder / "mission.json"), "--out", str(folder / "results")]
        args += options.argv()
        if resume:
            args.append("--resume")
        done = len(self.store(campaign_id).rows()) if resume else 0
        log = (folder / "driver.log").open("ab")
        try:
            process = subprocess.Popen(
                nice_command(args),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=log,
                start_new_session=True,  # its workers are stopped with it
                env=self.child_env(),
            )
        finally:
            log.close()
        self._runs[campaign_id] = _Run(process, time.monotonic(), done)

    def stop(self, campaign_id: int) -> CampaignStatus:
        """Stop after the flights in the air (the campaign stays resumable)."""
        if not self.exists(campaign_id):
            raise KeyError(campaign_id)
        with self._lock:
            run = self._runs.get(campaign_id)
            if run is not None and run.process.poll() is None:
                run.stopping = True
                with contextlib.suppress(ProcessLookupError):
                    run.process.send_signal(signal.SIGINT)
        return self.status(campaign_id)

    def close(self, timeout_s: float = 15.0) -> None:
        """Stop every campaign (the caller is shutting down); kill what does not stop."""
        with self._lock:
            runs = list(self._runs.values())
        for run in runs:
            if run.process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    run.process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for run in runs:
            try:
                run.process.wait(max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(run.process.pid, signal.SIGKILL)
                run.process.wait(10)

    def _reap(self) -> None:
        for campaign_id, run in list(self._runs.items()):
            code = run.process.poll()
            if code is not None:
                folder = self.folder(campaign_id)
                with contextlib.suppress(OSError):
                    (folder / "exit_code").write_text(f"{code}\n")
                del self._runs[campaign_id]

    # ------------------------------------------------------------------ reading
    def status(self, campaign_id: int, with_summary: bool = True) -> CampaignStatus:
        if not self.exists(campaign_id):
            raise KeyError(campaign_id)
        folder = self.folder(campaign_id)
        request = json.loads((folder / "request.json").read_text())
        rows = self.store(campaign_id).rows()
        by_status: dict[str, int] = {}
        for row in rows.values():
            by_status[row["status"]] = by_status.get(row["status"], 0) + 1
        total = int(request["total"])
        with self._lock:
            self._reap()
            run = self._runs.get(campaign_id)
        rate, eta = 0.0, None
        error = ""
        state: CampaignState
        if run is not None:
            state = "stopping" if run.stopping else "running"
            elapsed = time.monotonic() - run.started
            flown = len(rows) - run.done_at_start
            rate = flown / elapsed if elapsed > 0 else 0.0
            eta = (total - len(rows)) / rate if rate > 0 else None
        else:
            code_path = folder / "exit_code"
            code = int(code_path.read_text()) if code_path.exists() else None
            if len(rows) >= total and (folder / "results" / "summary.json").exists():
                state = "done"
            elif code == 2:
                state, error = "failed", _last_line(folder / "driver.log")
            else:
                state = "stopped"
                if code not in (None, 0, 1, 130):
                    error = _last_line(folder / "driver.log") or f"exit code {code}"
        summary = None
        summary_path = folder / "results" / "summary.json"
        if with_summary and summary_path.exists() and state != "running":
            summary = json.loads(summary_path.read_text())
        return CampaignStatus(
            id=campaign_id,
            name=str(request.get("name", "")),
            state=state,
            created_at=float(request["created_at"]),
            total=total,
            done=len(rows),
            by_status=by_status,
            flights_per_s=rate,
            eta_s=eta,
            error=error,
            request=request["options"],
            summary=summary,
        )

    def all(self) -> list[CampaignStatus]:
        return [self.status(i, with_summary=False) for i in self.ids() if self.exists(i)]

    def rows(self, campaign_id: int) -> list[dict[str, Any]]:
        """The flights flown so far, in the order they came back."""
        if not self.exists(campaign_id):
            raise KeyError(campaign_id)
        return list(self.store(campaign_id).rows().values())

    def plot_path(self, campaign_id: int, name: str) -> Path | None:
        """A plot of a campaign by file name (only the PNGs it wrote)."""
        if not self.exists(campaign_id):
            raise KeyError(campaign_id)
        folder = self.results_dir(campaign_id)
        path = folder / name
        if "/" in name or not name.endswith(".png") or not path.is_file():
            return None
        return path

    def fly_command(self, campaign_id: int, flight_id: str) -> list[str]:
        """The `gcs fly` arguments that fly one of its flights again (KeyError: none;
        ValueError: it was refused, so there is no flight to fly again)."""
        row = self.store(campaign_id).rows().get(flight_id)
        if row is None or not row.get("fly_command"):
            raise KeyError(flight_id)
        if row.get("status") == Outcome.REFUSED.value:
            raise ValueError(f"was refused, not flown: {row.get('reason', '')}")
        words = shlex.split(row["fly_command"])
        return words[1:]  # without the leading "gcs"


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    return lines[-1].strip()[:500] if lines else ""
