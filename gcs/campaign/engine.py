"""Running a campaign: the flights its folder lacks, on local processes or a Ray cluster.

:class:`Campaign` opens the folder (new, or resumed: only the flights not yet in its
journal are flown), hands the rest to an executor, appends each row as it comes back and
writes the results table, the summary and the plots at the end. Executors:

- :class:`LocalExecutor`: ``workers`` processes on this machine (started with ``spawn``,
  so a server's threads are not forked), each below the caller's priority (os.nice), so
  that a live flight's control loop here keeps its rate. Each flies one flight after
  another (the process and its imports are paid once, not per flight), with one BLAS and
  OpenMP thread (:data:`SINGLE_THREAD_ENV`: a flight's numpy and OSQP work is small, and
  their thread pools fighting for the cores cost more than they give), and each row is
  handed on as it comes back. A worker process that dies
  (JSBSim aborting the interpreter) breaks the pool: its flights are flown again in a new
  one, and a flight that takes two pools down is a row with status ``error``.
- :class:`RayExecutor`: one Ray task per flight on an existing cluster (``address``, or
  ``auto``), or on a local Ray started here. Ray is the optional ``cluster`` extra.

Flights are flown as fast as possible with a fixed nominal solve time, so the same grid
gives the same rows on either executor, figure for figure (only wall times differ).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import socket
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol
from urllib.parse import urlsplit

from gcs.flight import Outcome

from .grid import CampaignGrid, FlightSpec
from .store import CampaignStore
from .summary import summarise
from .worker import FIGURE_COLUMNS, fly, lower_priority

__all__ = [
    "Campaign",
    "CampaignResult",
    "Executor",
    "LocalExecutor",
    "Progress",
    "RayExecutor",
]

RowCallback = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class Progress:
    """Where a campaign is: ``done`` of ``total`` flights (those of earlier runs counted)."""

    done: int
    total: int
    flown_now: int  # in this run
    elapsed_s: float
    #: How many flights ended each way but ``completed``, by status, in status order:
    #: a diverged flight is told as diverged, never counted as a crash.
    unfinished: tuple[tuple[Outcome, int], ...] = ()

    @property
    def flights_per_s(self) -> float:
        return self.flown_now / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def eta_s(self) -> float | None:
        rate = self.flights_per_s
        return (self.total - self.done) / rate if rate > 0 else None

    def line(self) -> str:
        eta = self.eta_s
        eta_text = "--" if eta is None else _duration(eta)
        ends = ", ".join(f"{n} {status.value}" for status, n in self.unfinished)
        return (
            f"{self.done}/{self.total} flights, {self.flights_per_s:.2f} flights/s, "
            f"ETA {eta_text}, " + (f"not completed: {ends}" if ends else "all completed")
        )


def _duration(seconds: float) -> str:
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
    return f"{s // 60}:{s % 60:02d}"


class Executor(Protocol):
    """Flies specs and hands back each row as it comes; ``stop()`` ends it early."""

    def connect(self) -> None:
        """Reach what flies the flights, before any is asked for (ConnectionError with the
        reason if it cannot be reached); ``run`` connects itself if this was not called."""

    def run(self, specs: Sequence[FlightSpec], on_row: RowCallback) -> None: ...

    def stop(self) -> None: ...


#: The environment of a local worker process: one thread per numerical library. Read by
#: OpenBLAS and OpenMP when numpy loads, so it must be in the process's environment from
#: its start (set while the pool starts its processes, see :func:`_worker_environment`).
SINGLE_THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """:data:`SINGLE_THREAD_ENV` in this process's environment while worker processes
    start (a spawned process inherits it), then the environment as it was."""
    saved = {name: os.environ.get(name) for name in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _worker_init() -> None:
    lower_priority()


def _error_row(spec: FlightSpec, reason: str) -> dict[str, Any]:
    nan = float("nan")
    row: dict[str, Any] = {
        "flight_id": spec.flight_id,
        **spec.axes(),
        "fly_command": spec.fly_command(),
    }
    row.update({c: nan for c in FIGURE_COLUMNS})
    row.update(
        status=Outcome.ERROR.value,
        reason=reason,
        replans=0,
        replans_kept=0,
        replans_loiter=0,
        laps_completed=0,
        flight_time_s=0.0,
        wall_time_s=0.0,
        realtime_factor=0.0,
    )
    return row


class LocalExecutor:
    """``workers`` processes on this machine, each niced below the caller."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError("workers must be 1 or more")
        self.workers = workers
        self._stopped = False

    def connect(self) -> None:
        """Nothing to reach: the processes start with the run."""

    def stop(self) -> None:
        self._stopped = True

    def run(self, specs: Sequence[FlightSpec], on_row: RowCallback) -> None:
        todo = list(specs)
        while todo and not self._stopped:
            in_flight, todo = self._run_pool(todo, on_row, self.workers)
            # The pool broke: one of the flights in the air killed its process. Each is
            # flown again alone, so that only the one that does it again is an error row.
            for spec in in_flight:
                if self._stopped:
                    break
                again, _ = self._run_pool([spec], on_row, 1)
                if again:
                    on_row(_error_row(spec, "the worker process died while flying it"))

    def _run_pool(
        self, specs: list[FlightSpec], on_row: RowCallback, workers: int
    ) -> tuple[list[FlightSpec], list[FlightSpec]]:
        """Fly ``specs`` in one pool; if it breaks, the flights that were in the air when
        it did and those not yet started."""
        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(specs)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
        )
        pending: dict[Future[dict[str, Any]], FlightSpec] = {}
        queue: Iterator[FlightSpec] = iter(specs)
        broken = False
        try:
            # A few flights queued per worker, not the whole grid: a stop or a broken pool
            # then leaves little in the air. The pool starts its processes as these are
            # submitted (spawn starts one per submission up to ``workers``).
            with _worker_environment():
                for spec in queue:
                    pending[pool.submit(fly, spec)] = spec
                    if len(pending) >= 2 * workers:
                        break
            while pending and not self._stopped and not broken:
                done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                for future in done:
                    try:
                        row = future.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    pending.pop(future)
                    on_row(row)
                    nxt = None if broken else next(queue, None)
                    if nxt is not None:
                        pending[pool.submit(fly, nxt)] = nxt
        finally:
            pool.shutdown(wait=not broken and not self._stopped, cancel_futures=True)
        return (list(pending.values()), list(queue)) if broken else ([], [])


class RayExecutor:
    """One Ray task per flight, one CPU each, on a cluster or a local Ray started here.

    ``address``: ``auto`` (the cluster this machine belongs to), ``ray://host:port`` or
    ``host:port``; None starts a local Ray with ``num_cpus`` (tests). Ray is imported here
    only: it is the optional ``cluster`` extra.
    """

    def __init__(self, address: str | None, num_cpus: int | None = None) -> None:
        self.address = address
        self.num_cpus = num_cpus
        self._stopped = False
        self._connected = False
        self._started = False

    def stop(self) -> None:
        self._stopped = True

    def connect(self) -> None:
        """Join the cluster (or start the local Ray), or say why not (ConnectionError).

        A ``HOST:PORT`` where nothing listens is told in seconds: Ray itself would keep
        trying for minutes. ``auto`` finds a cluster this machine runs, or says there is
        none.
        """
        if self._connected:
            return
        try:
            import ray
        except ImportError:
            raise RuntimeError(
                "Ray is not installed: pip install 'gcs[cluster]' for --ray"
            ) from None
        if not ray.is_initialized():
            if self.address is None:
                ray.init(
                    num_cpus=self.num_cpus,
                    include_dashboard=False,
                    log_to_driver=False,
                    configure_logging=False,
                )
            else:
                _probe(self.address)
                try:
                    ray.init(address=self.address, log_to_driver=False, configure_logging=False)
                except ConnectionError as exc:
                    if self.address == "auto":
                        raise ConnectionError(
                            "no Ray cluster runs on this machine (start one with `ray start "
                            "--head`, or give the cluster's HOST:PORT)"
                        ) from None
                    raise ConnectionError(f"no Ray cluster answers: {exc}") from None
            self._started = True
        self._connected = True

    def run(self, specs: Sequence[FlightSpec], on_row: RowCallback) -> None:
        import ray

        self.connect()
        try:
            remote = ray.remote(num_cpus=1, max_retries=1)(_ray_fly)
            by_ref = {remote.remote(spec): spec for spec in specs}
            waiting = list(by_ref)
            while waiting and not self._stopped:
                done, waiting = ray.wait(waiting, num_returns=1, timeout=0.5)
                for ref in done:
                    try:
                        row = ray.get(ref)
                    except Exception as exc:  # the task's worker died twice
                        row = _error_row(by_ref[ref], f"Ray task failed: {type(exc).__name__}")
                    on_row(row)
            for ref in waiting:
                ray.cancel(ref)
        finally:
            if self._started:
                ray.shutdown()
                self._started = self._connected = False


#: How long a cluster's address may take to accept a connection.
PROBE_TIMEOUT_S = 5.0
#: Ray Client's port when a ``ray://`` address names none.
RAY_CLIENT_PORT = 10001


def _probe(address: str) -> None:
    """ConnectionError unless something accepts a connection at ``address``'s host and port
    (``ray://HOST`` at Ray Client's port; ``auto`` and a bare host are left to Ray)."""
    if address == "auto":
        return
    parts = urlsplit(address if "://" in address else f"//{address}")
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        raise ConnectionError("not HOST:PORT or ray://HOST:PORT") from None
    if port is None and parts.scheme == "ray":
        port = RAY_CLIENT_PORT
    if not host or port is None:
        return
    try:
        socket.create_connection((host, port), timeout=PROBE_TIMEOUT_S).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConnectionError(f"nothing answers at {host}:{port} ({reason})") from None


def _ray_fly(spec: FlightSpec) -> dict[str, Any]:
    lower_priority()  # once per worker process (it is idempotent)
    return fly(spec)


@dataclass(frozen=True)
class CampaignResult:
    """What a finished (or stopped) run leaves: its folder's files and the summary."""

    out_dir: Path
    results_path: Path
    summary_path: Path
    summary: dict[str, Any]
    plots: tuple[Path, ...]
    progress: Progress
    stopped: bool


class Campaign:
    """A grid flown into a folder; resumable (``resume=True`` flies only what is missing)."""

    def __init__(
        self,
        grid: CampaignGrid,
        out_dir: Path,
        executor: Executor,
        resume: bool = False,
        plots: bool = True,
    ) -> None:
        self.grid = grid
        self.specs = grid.flights()
        self.store = CampaignStore(out_dir)
        self.executor = executor
        self.resume = resume
        self.plots = plots
        self._rows: dict[str, dict[str, Any]] = {}
        self._listeners: list[Callable[[Progress], None]] = []
        self._t0 = 0.0
        self._flown_now = 0
        self._stopped = False
        self._opened = False

    def add_listener(self, callback: Callable[[Progress], None]) -> None:
        self._listeners.append(callback)

    def stop(self) -> None:
        """Stop after the flights in the air; the folder stays resumable."""
        self._stopped = True
        self.executor.stop()

    def open(self) -> int:
        """Open the folder (StoreError if it cannot hold the campaign); flights left to fly."""
        self._rows = self.store.open(self.grid, len(self.specs), self.resume)
        self._opened = True
        return sum(s.flight_id not in self._rows for s in self.specs)

    def progress(self) -> Progress:
        ends = Counter(Outcome(r["status"]) for r in self._rows.values())
        return Progress(
            done=sum(s.flight_id in self._rows for s in self.specs),
            total=len(self.specs),
            flown_now=self._flown_now,
            elapsed_s=time.perf_counter() - self._t0 if self._t0 else 0.0,
            unfinished=tuple(
                (o, ends[o]) for o in Outcome if o is not Outcome.COMPLETED and ends[o]
            ),
        )

    def _on_row(self, row: dict[str, Any]) -> None:
        row = self.store.append(row)
        self._rows[row["flight_id"]] = row
        self._flown_now += 1
        progress = self.progress()
        for cb in list(self._listeners):
            cb(progress)

    def run(self) -> CampaignResult:
        """Fly what is missing, then write the results, the summary and the plots.

        Interrupted (Ctrl-C, an error), it still writes the tables of what was flown.
        """
        if not self._opened:
            self.open()
        # Flown in the order of their ids (digests: a shuffle that is the same on every
        # run), not the grid's, so that a campaign stopped early has covered every part of
        # the grid thinly rather than its first rows densely.
        todo = sorted(
            (s for s in self.specs if s.flight_id not in self._rows), key=lambda s: s.flight_id
        )
        self._t0 = time.perf_counter()
        try:
            if todo and not self._stopped:
                self.executor.run(todo, self._on_row)
        finally:
            result = self._finish(time.perf_counter() - self._t0)
        return result

    def _finish(self, wall_s: float) -> CampaignResult:
        results = self.store.write_results(self.specs, self._rows)
        summary = summarise(self.specs, self._rows, wall_s)
        plots: tuple[Path, ...] = ()
        if self.plots and self._rows:
            from .plots import write_campaign_plots

            plots = tuple(write_campaign_plots(self.specs, self._rows, self.store.dir))
        summary["plots"] = [p.name for p in plots]
        path = self.store.write_summary(summary)
        progress = self.progress()
        return CampaignResult(
            out_dir=self.store.dir,
            results_path=results,
            summary_path=path,
            summary=summary,
            plots=plots,
            progress=progress,
            stopped=progress.done < progress.total,
        )
