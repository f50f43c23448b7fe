"""The outcome of a flight: its report, its log files and the metrics behind the report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .metrics import FlightMetrics


@dataclass(frozen=True)
class FlightResult:
    """``report`` is the `gcs fly --report` object; :func:`gcs.flight.plots.write_plots`
    draws the figures from ``metrics``."""

    report: dict
    log_path: Path | None
    replans_path: Path | None
    metrics: FlightMetrics = field(repr=False)
